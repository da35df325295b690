"""The partner at the robot (issue 20): the partner's skeleton in the robot's frame and the hand
target moved to the partner's hand in the contact phases. Plain numpy, no rclpy.

Frames. The partner's joints arrive in the sensor's frame; :func:`to_robot` maps them into the
robot's world frame (the floor under NAO, z up, x forward, as :class:`~.balance.BalanceIK`'s
world) with a rigid transform -- a /tf lookup where the tf tree has it, else the static
transform ``partner_to_robot`` [x y z qx qy qz qw] (:func:`parse_transform`: the sensor frame's
origin and orientation in the robot frame, the ROS convention of a transform from the robot
frame to the sensor frame).

Contact override (:func:`contact_override`). The retarget's targets are in NAO's torso frame
(:class:`~.position_targets.PositionsToNao`, :class:`~.correspondence.HumanToNao`); in a contact
phase of weight w in [0, 1] the hand's target becomes (1 - w) own + w partner, where "partner"
is the partner's hand (+ an optional offset, e.g. the ContactModel's learned placement scaled
to NAO) expressed in the torso frame and pulled into NAO's reach (:func:`into_reach`: inside a
sphere of ``reach`` x the arm length around the shoulder, and not behind the shoulder's
frontal plane). The hand stays a weighted task of the balance IK: feet planted and the CoM
inside the support polygon remain its hard constraints, so balance wins over contact.
"""
from __future__ import annotations

import numpy as np

from . import nao_model as nm

__all__ = ["parse_transform", "to_robot", "into_reach", "contact_override", "scale_partner"]


def parse_transform(values) -> tuple:
    """[x, y, z, qx, qy, qz, qw] -> (R (3, 3), t (3,)); a ValueError naming the problem."""
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.shape != (7,) or not np.all(np.isfinite(v)):
        raise ValueError(f"partner_to_robot must be 7 finite numbers [x y z qx qy qz qw], "
                         f"got {list(np.asarray(values).ravel())[:8]}")
    q = v[3:]
    n = np.linalg.norm(q)
    if not 0.9 < n < 1.1:
        raise ValueError(f"partner_to_robot: quaternion {q.tolist()} is not unit length ({n:.3g})")
    x, y, z, w = q / n
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return R, v[:3].copy()


def to_robot(points, transform) -> np.ndarray:
    """Sensor-frame points (..., 3) -> robot frame with ``transform`` = (R, t) or 7 numbers."""
    R, t = parse_transform(transform) if not isinstance(transform, tuple) else transform
    return np.asarray(points, dtype=np.float64) @ R.T + t


def scale_partner(positions, origin, scale, height) -> np.ndarray:
    """A human partner's positions (..., 3) in a body frame whose origin is a pelvis (e.g. the
    controlled person's, :class:`interaction_learning.features.BodyFrame`) scaled by ``scale``
    about it and lifted so that the pelvis is at ``height`` (NAO's torso height): a recording's
    partner facing a robot of the recorded follower's size x ``scale``."""
    p = (np.asarray(positions, dtype=np.float64) - origin) * scale
    return p + np.array([0.0, 0.0, height])


def into_reach(target, hand="right_hand", reach=0.95) -> np.ndarray:
    """``target`` (3,) in NAO's torso frame pulled inside the arm's reach: within ``reach`` x
    the arm length of the shoulder, and not behind it (x >= the shoulder's x)."""
    root = nm.LIMB_ROOTS[hand]
    d = np.asarray(target, dtype=np.float64) - root
    d[0] = max(d[0], 0.0)
    r = reach * nm.LIMB_LENGTHS["arm"]
    n = np.linalg.norm(d)
    if n > r:
        d *= r / n
    return root + d


def contact_override(targets: dict, partner_hand, weight: float, hand="right_hand",
                     reach=0.95) -> dict:
    """``targets`` ({name: (position (3,), rotation or None)} in NAO's torso frame) with
    ``hand``'s position blended towards ``partner_hand`` (3,) (torso frame) by ``weight``;
    returns a new dict (``targets`` is not changed). Weight 0 or no partner: unchanged."""
    w = float(np.clip(weight, 0.0, 1.0)) if np.isfinite(weight) else 0.0
    if w <= 0.0 or partner_hand is None or hand not in targets:
        return targets
    goal = into_reach(partner_hand, hand, reach)
    out = dict(targets)
    own, rot = targets[hand]
    out[hand] = ((1.0 - w) * np.asarray(own, dtype=np.float64) + w * goal, rot)
    return out
