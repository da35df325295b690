"""Position features: 3-D joints in each person's own body frame, flattened (T, J*3), metres.

The body frame of a person is fixed at the first frame of a trial (or of an online stream) and
then held, so the features keep the person's translation and turning during the interaction:

* origin: the pelvis at the first frame (the first joint found of :data:`PELVIS_NAMES`, e.g.
  Nuitrack's ``waist``, KTH's ``hip``, BVH ``Hips``, k4abt ``PELVIS``), else the centroid of all
  joints at the first frame;
* z: up (the world's +z; every importer delivers z-up positions);
* x: horizontal, towards the partner when both people are in one world frame (the horizontal
  direction from this person's origin to the partner's origin at the first frame, as in KTH
  and CMU); otherwise -- NuiSI, where each person is in their own sensor frame -- the body's
  forward direction at the first frame: horizontal, perpendicular to the shoulder line
  (right -> left shoulder, hips when there are no shoulders), pointing to the front. In a
  face-to-face interaction the front is where the partner is, so both definitions agree;
* y = z x x (the person's left when x points forward).

Everything is vectorised numpy with no rclpy: :func:`body_frame` once, then
:meth:`BodyFrame.apply` per frame (shape (J, 3)) or per trial (shape (T, J, 3)) -- the online
ingest node and training call the same code.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BodyFrame", "body_frame", "position_features", "PELVIS_NAMES", "side_joint",
           "feature_names"]

# Pelvis names of the supported skeletons, tried in this order (case-insensitive).
PELVIS_NAMES = ("pelvis", "waist", "hips", "hip", "spinebase", "hipcenter", "spine_base",
                "hip_center")


@dataclass(frozen=True)
class BodyFrame:
    """A rigid frame: ``origin`` (3,) in world coordinates and ``rotation`` (3, 3) whose rows
    are the frame's x, y, z axes in world coordinates (so local = (p - origin) @ rotation.T)."""
    origin: np.ndarray
    rotation: np.ndarray

    def apply(self, positions) -> np.ndarray:
        """World positions (..., J, 3) -> flattened body-frame features (..., J*3)."""
        p = np.asarray(positions, dtype=np.float64)
        local = (p - self.origin) @ self.rotation.T
        return local.reshape(p.shape[:-2] + (p.shape[-2] * 3,))

    def inverse(self, features, n_joints: int | None = None) -> np.ndarray:
        """Flattened body-frame features (..., J*3) -> world positions (..., J, 3)."""
        f = np.asarray(features, dtype=np.float64)
        local = f.reshape(f.shape[:-1] + (-1, 3))
        return local @ self.rotation + self.origin

    def to_dict(self) -> dict:
        return {"origin": self.origin.tolist(), "rotation": self.rotation.tolist()}


def _find(names, candidates):
    low = [str(n).lower() for n in names]
    for c in candidates:
        if c in low:
            return low.index(c)
    return None


def side_joint(names, part: str, side: str):
    """Index of the ``side`` ('left'/'right') ``part`` (e.g. 'shoulder') joint under the usual
    spellings (left_shoulder, LeftShoulder, ShoulderLeft, SHOULDER_LEFT, LShoulder), or None."""
    s = side.lower()
    short = s[0]
    for i, n in enumerate(names):
        low = str(n).lower().replace("_", "").replace(" ", "")
        if low in (f"{s}{part}", f"{part}{s}", f"{short}{part}"):
            return i
    return None


def _horizontal_unit(v):
    h = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(h)
    return h / n if n > 1e-9 else None


def body_frame(first_positions, joint_names, partner_first_positions=None) -> BodyFrame:
    """The body frame (see the module docstring) of one person from their first frame
    ``first_positions`` (J, 3) world, z up. ``partner_first_positions`` (K, 3): the partner's
    first frame when both are in one world frame (x then points towards the partner)."""
    p = np.asarray(first_positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] != len(joint_names):
        raise ValueError(f"body_frame needs (J, 3) positions for {len(joint_names)} joints, "
                         f"got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("body_frame: the first frame has NaN or inf positions")
    k = _find(joint_names, PELVIS_NAMES)
    origin = p[k].copy() if k is not None else p.mean(axis=0)
    x = None
    if partner_first_positions is not None:
        q = np.asarray(partner_first_positions, dtype=np.float64)
        x = _horizontal_unit(q.mean(axis=0) - p.mean(axis=0))
    if x is None:
        for part in ("shoulder", "hip", "upleg", "arm"):
            i, j = side_joint(joint_names, part, "left"), side_joint(joint_names, part, "right")
            if i is not None and j is not None:
                left = _horizontal_unit(p[i] - p[j])
                if left is not None:
                    x = np.cross(left, [0.0, 0.0, 1.0])   # forward = left x up
                    break
    if x is None:
        x = np.array([1.0, 0.0, 0.0])   # no partner, no left/right pair: keep the world's x
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    return BodyFrame(origin=origin, rotation=np.stack([x, y, z]))


def position_features(positions, joint_names, partner_positions=None, frame: BodyFrame | None = None):
    """(T, J, 3) world positions, z up -> ((T, J*3) body-frame features, the BodyFrame).

    ``partner_positions`` (T, K, 3), only when both people share one world frame: x then points
    towards the partner at the first frame. ``frame``: use this frame instead (online: the
    frame fixed at the stream's first frame)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[2] != 3:
        raise ValueError(f"positions must be (T, J, 3), got shape {p.shape}")
    if frame is None:
        frame = body_frame(p[0], joint_names,
                           None if partner_positions is None else np.asarray(partner_positions)[0])
    return frame.apply(p), frame


def feature_names(joint_names):
    """Names of the flattened features, ``"<joint>.x|y|z"`` in order."""
    return [f"{j}.{a}" for j in joint_names for a in "xyz"]


# -- partner-relative input (issue 20; FEATURES.md item 2) -----------------------------------
def partner_relative(frame: BodyFrame, partner_world) -> np.ndarray:
    """The partner's world joints (..., K, 3) in the controlled person's body ``frame``,
    flattened (..., K*3): where the partner is relative to the robot's part."""
    return frame.apply(partner_world)


def with_partner_relative(B, frame: BodyFrame, partner_world) -> np.ndarray:
    """B (T, K*3) (the partner in their own frame) with the partner-relative channels appended:
    (T, 2*K*3) = [B, partner_relative(frame, partner_world)]; the contact model reads the second
    half (:class:`interaction_learning.contact.ContactModel`)."""
    B = np.asarray(B, dtype=np.float64)
    rel = partner_relative(frame, partner_world)
    if rel.shape != B.shape:
        raise ValueError(f"partner-relative channels {rel.shape} do not match B {B.shape}")
    return np.concatenate([B, rel], axis=-1)


__all__ += ["partner_relative", "with_partner_relative"]
