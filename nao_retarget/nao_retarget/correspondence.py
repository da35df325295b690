"""Correspondence (paper IV-D): the human skeleton scaled to NAO, and IK on the extremities.

The paper scales the human skeleton to the robot and uses IK so the robot's hands, feet,
pelvis and head match the scaled human's. Here:

* Human FK (``interaction_learning.skeleton``) from the 54 canonical angles and the skeleton
  offsets (from the BVH / bag metadata; the default 175 cm adult otherwise).
* Everything is expressed in the human's pelvis (Hips) frame and mapped onto NAO's torso axes
  (human Y up / Z forward / X left -> NAO Z up / X forward / Y left). The pelvis target is
  therefore met by construction: NAO's torso is the root, and the heading and lean of the
  human's pelvis in the world are the robot's balance, not joint commands.
* Segment-wise scaling (the documented choice): each limb's end-point offset from its root
  joint (shoulder -> hand, hip -> ankle, neck -> head) is scaled by NAO's limb length over the
  human's, and added to NAO's corresponding root joint. This keeps every target reachable when
  the human's limb is, whatever the two bodies' proportions.
* Orientation targets for the feet (sole parallel to the human's foot) and the head (gaze).
"""
from __future__ import annotations

import numpy as np

from interaction_learning import skeleton as sk

from . import nao_model as nm
from .ik import NaoIK

__all__ = ["HumanToNao", "retarget_to_nao", "HUMAN_TO_NAO_AXES"]

# Rows: NAO x, y, z in human axes (x = left, y = up, z = forward).
HUMAN_TO_NAO_AXES = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

_J = {name: i for i, name in enumerate(sk.JOINTS)}
# NAO's limb roots and lengths are nao_model's (the one source of its geometry).
_NAO_ROOTS = nm.LIMB_ROOTS
_NAO_LENGTHS = nm.LIMB_LENGTHS
# The human point that corresponds to NAO's gaze frame: between the eyes, forward and up of the
# head joint in the same 47 deg direction as NAO's (cm, 175 cm adult).
HUMAN_EYES = np.array([0.0, 8.5, 7.8])


def _human_lengths(offsets):
    o = {k: np.asarray(v, dtype=float) for k, v in offsets.items()}
    scale = sk.end_site_scale(o)
    end = sk.END_SITES["LeftHand"] * scale
    arm = np.linalg.norm(o["LeftForeArm"]) + np.linalg.norm(o["LeftHand"]) + np.linalg.norm(end)
    leg = np.linalg.norm(o["LeftLeg"]) + np.linalg.norm(o["LeftFoot"])
    head = np.linalg.norm(HUMAN_EYES * scale)
    return {"arm": arm, "leg": leg, "head": head}


class HumanToNao:
    """Scaled human targets for NAO. ``offsets``: canonical skeleton offsets (any length
    unit); ``scales``: optional {arm, leg, head} overrides of the automatic ratios."""

    def __init__(self, offsets=None, scales=None):
        self.offsets = offsets or sk.default_offsets()
        human = _human_lengths(self.offsets)
        self.scales = {k: _NAO_LENGTHS[k] / human[k] for k in human}
        for k, v in (scales or {}).items():
            if k not in self.scales or not (v > 0 and np.isfinite(v)):
                raise ValueError(f"bad scale {k}={v!r}")
            self.scales[k] = float(v)
        self._P = HUMAN_TO_NAO_AXES
        self._scale_end = sk.end_site_scale(self.offsets)
        self._root = np.zeros((1, 3))

    def targets(self, angles: np.ndarray) -> dict:
        """54 canonical angles -> {target: (position (3,), rotation (3, 3) or None)} in NAO's
        torso frame."""
        a = np.asarray(angles, dtype=np.float64).reshape(1, -1)
        P3, R3 = sk.global_pose(a, self.offsets, root_positions=self._root)
        p, R = P3[0], R3[0]
        scale_end = self._scale_end
        to_pelvis = R[_J["Hips"]].T
        P = self._P

        def rel(v):   # a human world vector -> NAO torso axes, pelvis frame
            return P @ (to_pelvis @ v)

        def rot(Rg):  # a human global rotation -> NAO torso axes, relative to the pelvis
            return P @ (to_pelvis @ Rg) @ P.T

        hand = {s: p[_J[f"{s}Hand"]] + R[_J[f"{s}Hand"]] @ (sk.END_SITES[f"{s}Hand"] * scale_end)
                for s in sk.SIDES}
        eyes = p[_J["Head"]] + R[_J["Head"]] @ (HUMAN_EYES * scale_end)
        out = {}
        for s in sk.SIDES:
            key = s.lower()
            out[f"{key}_hand"] = (_NAO_ROOTS[f"{key}_hand"]
                                  + self.scales["arm"] * rel(hand[s] - p[_J[f"{s}Arm"]]), None)
            out[f"{key}_foot"] = (_NAO_ROOTS[f"{key}_foot"]
                                  + self.scales["leg"] * rel(p[_J[f"{s}Foot"]] - p[_J[f"{s}UpLeg"]]),
                                  rot(R[_J[f"{s}Foot"]]))
        out["head"] = (_NAO_ROOTS["head"] + self.scales["head"] * rel(eyes - p[_J["Head"]]),
                       rot(R[_J["Head"]]))
        return out


def retarget_to_nao(angles, ik: NaoIK | None = None, mapping: HumanToNao | None = None, q0=None):
    """One human posture (54 canonical angles) -> IKResult with NAO joint angles."""
    ik = ik or NaoIK()
    mapping = mapping or HumanToNao()
    return ik.solve(mapping.targets(angles), q0)
