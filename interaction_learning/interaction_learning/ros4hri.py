"""ROS4HRI (REP 155) bodies as the models' joints, without ROS.

A ROS4HRI body detector (hri_body_detect, hri_fullbody) publishes the ids of the tracked bodies
on ``/humans/bodies/tracked`` (hri_msgs/IdsList) and the 3-D skeleton only as tf frames: the
detector broadcasts ``body_<id>`` (the hip midpoint, x forward, z up) and a
robot_state_publisher per body turns ``/humans/bodies/<id>/joint_states`` and the
human_description URDF (``human-tpl.xacro``, Apache-2.0, ros4hri/human_description) into the
link frames ``<link>_<id>``. Each link frame's origin is the joint it is named after (the
shoulder link starts at the shoulder, the wrist link at the wrist); there are no hand frames, so
the wrist stands for the hand.

:data:`LINK_JOINTS` is the table from those link frames onto the joint names the project's
recordings use (NuiSI/Nuitrack, k4abt, KTH OptiTrack segments, the canonical BVH skeleton):
:func:`links_for` gives, for a model's partner joints, the link frame that carries each, or a
ValueError naming the joints ROS4HRI has no frame for (NuiSI's mid-spine ``torso``, KTH's
``ab``, ``chest`` and clavicles).

:data:`HUMAN_DESCRIPTION` holds the URDF's proportions (``size_unit = height / 7.5``) for the
detector stand-in's fixed frames; :func:`arm_joint_angles` estimates the URDF's arm joint angles
from joint positions (the stand-in's ``joint_states``).
"""
from __future__ import annotations

import math
import re

import numpy as np

__all__ = ["LINKS", "LINK_JOINTS", "links_for", "frame_of", "body_frame_of", "parse_ids",
           "HUMAN_DESCRIPTION", "URDF_JOINTS", "segment_lengths", "standing_legs", "arm_joint_angles",
           "TRACKED_BODIES", "TRACKED_PERSONS", "body_topic", "person_topic", "ID_PATTERN"]

TRACKED_BODIES = "humans/bodies/tracked"
TRACKED_PERSONS = "humans/persons/tracked"

# Link frame (without the _<id> suffix; "body" is body_<id>) -> the joint names of the project's
# recordings it carries. The wrist link carries the hand (ROS4HRI has no hand frame).
LINK_JOINTS = {
    "body": ("waist", "PELVIS", "hip", "Hips"),
    "torso": ("neck", "NECK", "Neck"),
    "head": ("head", "HEAD", "Head"),
    "l_shoulder": ("left_shoulder", "SHOULDER_LEFT", "LUArm", "LeftArm"),
    "l_elbow": ("left_elbow", "ELBOW_LEFT", "LFArm", "LeftForeArm"),
    "l_wrist": ("left_hand", "HAND_LEFT", "WRIST_LEFT", "LHand", "LeftHand"),
    "r_shoulder": ("right_shoulder", "SHOULDER_RIGHT", "RUArm", "RightArm"),
    "r_elbow": ("right_elbow", "ELBOW_RIGHT", "RFArm", "RightForeArm"),
    "r_wrist": ("right_hand", "HAND_RIGHT", "WRIST_RIGHT", "RHand", "RightHand"),
    "l_hip": ("HIP_LEFT", "LeftUpLeg"),
    "l_knee": ("KNEE_LEFT", "LeftLeg"),
    "l_ankle": ("ANKLE_LEFT", "LeftFoot"),
    "r_hip": ("HIP_RIGHT", "RightUpLeg"),
    "r_knee": ("KNEE_RIGHT", "RightLeg"),
    "r_ankle": ("ANKLE_RIGHT", "RightFoot"),
}
LINKS = tuple(LINK_JOINTS)
_JOINT_LINK = {j: link for link, joints in LINK_JOINTS.items() for j in joints}
# recording joints whose names are ROS4HRI link names with another meaning: NuiSI's "torso" is
# the mid-spine, ROS4HRI's torso frame the shoulder line (NuiSI's "neck")
NO_FRAME = {"torso": "NuiSI's mid-spine"}
# ROS4HRI draws 5 lowercase letters; accept any id that makes a valid tf frame name.
ID_PATTERN = re.compile(r"[A-Za-z0-9_]{1,64}")


def links_for(joint_names) -> tuple:
    """The link frame carrying each of ``joint_names`` (a model's partner joints), or a
    ValueError naming the joints ROS4HRI has no frame for. ROS4HRI link names map to
    themselves, but for :data:`NO_FRAME` ("torso" is NuiSI's mid-spine here: the ingest without
    a model names its joints by :data:`LINKS` directly)."""
    out, missing = [], []
    for j in joint_names:
        link = _JOINT_LINK.get(j) or (j if j in LINK_JOINTS and j not in NO_FRAME else None)
        (out if link else missing).append(link or j)
    if missing:
        raise ValueError(f"ROS4HRI bodies have no frame for the model's partner joints "
                         f"{missing[:5]} (link frames: {', '.join(LINKS)}; doc/ros4hri.md)")
    return tuple(out)


def frame_of(link: str, body_id: str) -> str:
    """The tf frame of ``link`` of body ``body_id`` (``body_<id>`` or ``<link>_<id>``)."""
    return f"body_{body_id}" if link == "body" else f"{link}_{body_id}"


def body_frame_of(body_id: str) -> str:
    return f"body_{body_id}"


def body_topic(body_id: str, leaf: str) -> str:
    """A per-body topic, e.g. ``humans/bodies/<id>/joint_states`` (relative)."""
    return f"humans/bodies/{body_id}/{leaf}"


def person_topic(person_id: str, leaf: str) -> str:
    """A per-person topic, e.g. ``humans/persons/<id>/engagement_status`` (relative)."""
    return f"humans/persons/{person_id}/{leaf}"


def parse_ids(ids, max_ids: int = 10):
    """An IdsList's ``ids`` -> (the valid ids, unique, in order, at most ``max_ids``; a list of
    problems, each a short sentence, for the log)."""
    out, problems, seen = [], [], set()
    for i in ids:
        s = str(i)
        if not ID_PATTERN.fullmatch(s):
            problems.append(f"id {s[:20]!r} is not a valid body id (letters, digits, _)")
        elif s in seen:
            problems.append(f"id {s!r} listed twice")
        else:
            seen.add(s)
            out.append(s)
    if len(out) > max_ids:
        problems.append(f"{len(out)} bodies tracked: only the first {max_ids} are considered")
        out = out[:max_ids]
    return out, problems


# human-tpl.xacro's proportions in size units (size_unit = height / 7.5) and default height
HUMAN_DESCRIPTION = {"height": 1.65, "head_radius": 0.5, "neck_length": 0.25,
                     "neck_shoulder_length": 0.8, "upperarm_length": 1.6, "forearm_length": 1.0,
                     "torso_height": 2.75, "waist_length": 1.2, "thigh_length": 1.5,
                     "tibia_length": 2.0}
# the URDF's movable joints, in the order of /humans/bodies/<id>/joint_states (suffixed _<id>)
URDF_JOINTS = ("waist", "r_head", "y_head", "p_head",
               "l_y_shoulder", "l_p_shoulder", "l_r_shoulder", "l_elbow",
               "r_y_shoulder", "r_p_shoulder", "r_r_shoulder", "r_elbow",
               "l_y_hip", "l_p_hip", "l_r_hip", "l_knee", "r_y_hip", "r_p_hip", "r_r_hip", "r_knee")


def segment_lengths(height: float = HUMAN_DESCRIPTION["height"]) -> dict:
    """human_description's lengths in m for a person of ``height`` m."""
    unit = float(height) / 7.5
    return {k: v * unit for k, v in HUMAN_DESCRIPTION.items() if k != "height"}


def standing_legs(height: float = HUMAN_DESCRIPTION["height"]) -> dict:
    """The leg joints' positions (in ``body_<id>``) of human_description standing straight:
    {link: (3,)} for the fixed frames a recording without legs lacks."""
    L = segment_lengths(height)
    out = {}
    for side, s in (("l", 1.0), ("r", -1.0)):
        hip = np.array([0.0, s * L["waist_length"] / 2, 0.0])
        out[f"{side}_hip"] = hip
        out[f"{side}_knee"] = hip - [0.0, 0.0, L["thigh_length"]]
        out[f"{side}_ankle"] = hip - [0.0, 0.0, L["thigh_length"] + L["tibia_length"]]
    return out


def arm_joint_angles(shoulder, elbow, wrist, side: str) -> tuple:
    """human_description's (y_shoulder, p_shoulder, r_shoulder, elbow) angles, rad, that point
    the upper arm from ``shoulder`` to ``elbow`` and bend the elbow towards ``wrist`` (points in
    the body's frame, x forward, y left, z up). The URDF hangs the arm along -z; ``side`` 'l' or
    'r' sets its axis reflections. An estimate for visualising the stand-in's bodies: the models
    read the frames' positions, not these angles."""
    reflect = 1.0 if side == "l" else -1.0
    u = np.asarray(elbow, float) - np.asarray(shoulder, float)
    f = np.asarray(wrist, float) - np.asarray(elbow, float)
    nu, nf = np.linalg.norm(u), np.linalg.norm(f)
    if not (nu > 1e-9 and nf > 1e-9 and np.isfinite(nu + nf)):
        return 0.0, 0.0, 0.0, 0.0
    u, f = u / nu, f / nf
    # -z rotated by Rx(reflect * p) then Rz(-reflect * y): (sin y sin p', cos y sin p', -cos p')
    pitch = math.acos(max(-1.0, min(1.0, -u[2])))
    yaw = math.atan2(u[0], reflect * u[1]) if pitch > 1e-6 else 0.0
    bend = math.acos(max(-1.0, min(1.0, float(u @ f))))
    # the roll about the upper arm that puts the forearm in the bend's plane
    perp = f - (f @ u) * u
    roll = 0.0
    if np.linalg.norm(perp) > 1e-6:
        ref = np.cross([0.0, 0.0, 1.0], u) if abs(u[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
        ref = np.cross(u, ref)
        roll = math.atan2(float(np.cross(ref, perp) @ u), float(ref @ perp)) * reflect
    return reflect * yaw, reflect * pitch, roll, bend
