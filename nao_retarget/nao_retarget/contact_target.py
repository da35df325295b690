"""The partner at the robot: the partner's skeleton in the robot's frame and the hand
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

At the node (:class:`PartnerContact`, used by ``retarget``): the contact weight is geometric
(``source`` ``geometric``, the default), :func:`contact_weight`: 1 while the response's own hand
target is within ``override_radius_m`` of the partner's hand (both in the torso frame), falling
linearly to 0 at twice that radius (the node's ``contact_radius`` parameter); the model's
response (with its ContactModel, if any) decides when the hand goes there, the override makes
it meet the partner's real hand. With ``source`` ``model``
the weight is the ContactModel's own p(contact) of the right hand's pair (interaction_msgs/
ContactPhase from interaction_inference, :meth:`PartnerContact.update_phase`): the phase the
model learned from the demonstrations, not a distance rule. A partner frame or a phase older
than ``max_age`` s (wall clock) is ignored (weight 0).
"""
from __future__ import annotations

import numpy as np

# One source of truth for the transform's format (the ingest's robot view and /tf use it too).
from interaction_learning.tf_tree import IDENTITY, parse_transform

from . import nao_model as nm

__all__ = ["parse_transform", "to_robot", "into_reach", "contact_override", "scale_partner",
           "contact_weight", "PartnerContact", "IDENTITY"]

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


def contact_weight(own, partner, override_radius_m) -> float:
    """1 within ``override_radius_m`` of ``partner``, 0 beyond twice it, linear between; 0 when
    ``override_radius_m`` <= 0 (off)."""
    if not override_radius_m > 0:
        return 0.0
    d = float(np.linalg.norm(np.asarray(own, dtype=np.float64) - partner))
    return float(np.clip(2.0 - d / override_radius_m, 0.0, 1.0))


class PartnerContact:
    """The live partner's hand in NAO's torso frame and the contact override of the retarget's
    targets (see the module docstring). ``transform``: ``partner_to_robot`` (7 numbers, the
    partner skeleton's frame in NAO's torso frame); ``override_radius_m`` (0: off); ``joint``: the
    partner's hand joint name ("" = the right hand, found by name as position_targets does)."""

    SOURCES = ("geometric", "model")

    def __init__(self, transform=IDENTITY, override_radius_m=0.0, joint="", hand="right_hand",
                 max_age=0.5, reach=0.95, source="geometric"):
        self.set_transform(transform)
        self.set_source(source)
        self.phase = None             # the model's p(contact) of the hand's pair (source model)
        self.phase_stamp = None       # wall-clock (monotonic) time it arrived
        self.override_radius_m, self.joint, self.hand = float(override_radius_m), str(joint), hand
        self.max_age, self.reach = float(max_age), float(reach)
        self.partner = None           # (3,) torso frame
        self.stamp = None             # wall-clock (monotonic) time of the partner frame
        self.weight = 0.0
        self._names = None

    def set_transform(self, values) -> None:
        self.transform = parse_transform(values)

    def set_source(self, source) -> None:
        """``geometric``: the weight from the hand targets' distance (:func:`contact_weight`);
        ``model``: the interaction model's p(contact) (:meth:`update_phase`)."""
        if source not in self.SOURCES:
            raise ValueError(f"contact_source must be one of {self.SOURCES}, got {source!r}")
        self.source = source

    def update_phase(self, controlled_joints, weights, now) -> None:
        """A ContactPhase: the weight of the pair whose controlled joint is the right hand (by
        name, as position_targets finds it), or 0 when the selected behaviour has none."""
        from interaction_learning.features import side_joint
        names = list(controlled_joints)
        w = np.asarray(weights, dtype=np.float64).ravel()
        if w.shape != (len(names),) or not np.all(np.isfinite(w)):
            raise ValueError(f"contact phase: {len(names)} joints but weights {w.tolist()[:4]}")
        side = self.hand.split("_")[0]
        i = next((k for k in (side_joint(names, p, side) for p in ("hand", "wrist"))
                  if k is not None), None)
        self.phase = 0.0 if i is None else float(np.clip(w[i], 0.0, 1.0))
        self.phase_stamp = float(now)

    def _index(self, names):
        if self._names is None or self._names[0] != names:
            if self.joint:
                if self.joint not in names:
                    raise ValueError(f"partner skeleton has no joint {self.joint!r} "
                                     f"(joints: {', '.join(names[:8])}...)")
                i = names.index(self.joint)
            else:
                from interaction_learning.features import side_joint
                i = next((k for k in (side_joint(names, p, "right") for p in ("hand", "wrist"))
                          if k is not None), None)
                if i is None:
                    raise ValueError(f"partner skeleton has no right hand joint "
                                     f"(joints: {', '.join(names[:8])}...)")
            self._names = (list(names), i)
        return self._names[1]

    def update(self, joint_names, positions, now) -> None:
        """One partner frame: names (K,), positions (K, 3) in the skeleton's frame; ValueError
        for a bad frame (nothing changes then)."""
        names = list(joint_names)
        p = np.asarray(positions, dtype=np.float64)
        if p.shape != (len(names), 3):
            raise ValueError(f"{len(names)} joint names but positions of shape {p.shape}")
        i = self._index(names)
        if not np.all(np.isfinite(p[i])):
            raise ValueError(f"partner joint {names[i]!r} is NaN or inf")
        self.partner = to_robot(p[i], self.transform)
        self.stamp = float(now)

    def apply(self, targets: dict, now) -> dict:
        """``targets`` with the hand moved towards the partner's hand by the contact weight."""
        self.weight = 0.0
        if (self.override_radius_m <= 0 or self.partner is None or self.hand not in targets
                or now - self.stamp > self.max_age):
            return targets
        if self.source == "model":
            fresh = self.phase is not None and now - self.phase_stamp <= self.max_age
            self.weight = self.phase if fresh else 0.0
        else:
            self.weight = contact_weight(targets[self.hand][0], self.partner,
                                         self.override_radius_m)
        return contact_override(targets, self.partner, self.weight, self.hand, self.reach)
