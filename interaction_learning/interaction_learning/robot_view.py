"""The partner seen from the robot: the live counterpart of the partner-relative channels
(:func:`interaction_learning.features.with_partner_relative`). Plain numpy, no rclpy.

Offline, a ``partner_relative`` model gets, next to the partner in their own body frame, the
partner's joints in the *controlled person's* body frame (origin the pelvis at the first frame,
z up, x towards the partner), in metres of that human. At run time the controlled person is the
robot, and the partner's skeleton arrives in a sensor frame. :class:`RobotView` maps it:

1. sensor -> robot: the rigid transform of the partner skeleton's frame in NAO's torso frame
   (``p_torso = R p + t``), either the static ``partner_to_robot`` parameter or a /tf lookup
   (:class:`~interaction_learning.tf_tree.TfTree`) -- the same transform and the same format
   (:func:`~interaction_learning.tf_tree.parse_transform`) that ``retarget`` uses for its
   contact override, so there is one definition of where the partner is;
2. robot -> the model's controlled person: ``p_model = p_torso / s`` with
   ``s = ROBOT_TORSO_HEIGHT_M / controlled_height``: the robot's torso origin stands for the
   pelvis, and robot-frame distances are scaled up to the trained human's size.

Why that scale. For the model the robot *is* the trained controlled person, so the robot's
scene is expressed at that person's size: distances around the robot are scaled up by the
human/NAO size ratio, both blocks of B alike (the partner in their own frame is scaled by the
same 1/s, :meth:`RobotView.own`: the same partner at the same scale in both). The ratio is the
one ``studies.contact_replay`` uses to put a recording's partner in front of the
simulated NAO (NAO's standing torso height over the controlled person's pelvis height; here the
trained controlled people's mean, ``feature_options["controlled_height"]``, recorded by ``train
--partner-relative/--contact-adapt``), so a recording's partner scaled that way to face the
robot gives exactly the features the model was trained on -- online equals offline on the
recording itself (test_contact_live). The answers are in the trained person's size and
``retarget`` shrinks them back to NAO (limb by limb: NAO's over the human's arm length, 0.37-0.40
for a 0.55-0.6 m arm, close to the height ratio 0.32), so a contact target (the partner's joint
plus the learned placement) lands near the partner as the robot sees them; retarget's contact
override (``contact_radius``) closes the rest at the robot. What this cannot do: an adult facing
the 58 cm NAO is, at this scale, a partner three times the trained size (the human-human
demonstrations say nothing about meeting a giant; the other choice, the partner's own frame
unscaled, mixes two sizes in one input and is no closer to the demonstrations either): the
contact phase of such a partner is recognised less (doc/contact.md, Not done).

Departures: the robot's frame is its torso frame as the transform gives it (x forward), not a
frame whose x points at the partner at the first frame; with /tf the latest transform is used
per frame (a camera on NAO's head that turns keeps the partner where they are relative to the
torso).
"""
from __future__ import annotations

import numpy as np

from .contract import ROBOT_TORSO_HEIGHT_M
from .tf_tree import IDENTITY, Transform, parse_transform

__all__ = ["RobotView", "PARTNER_RELATIVE_PREFIX", "partner_relative_names"]

# The value names of the partner-relative channels in an AgentPosture: "robot/<joint>.x|y|z".
PARTNER_RELATIVE_PREFIX = "robot/"


def partner_relative_names(joint_names) -> list:
    """Value names of the partner-relative channels of ``joint_names`` (in order)."""
    return [f"{PARTNER_RELATIVE_PREFIX}{j}.{a}" for j in joint_names for a in "xyz"]


class RobotView:
    """Partner joints in a sensor frame -> the partner-relative channels a model with
    ``feature_options`` ``controlled_height`` was trained on (module docstring).
    ``transform``: 7 numbers [x y z qx qy qz qw] or a :class:`Transform` (the sensor frame in
    the robot's torso frame); ``robot_height``: the robot's torso height above the floor, m."""

    def __init__(self, controlled_height, transform=IDENTITY,
                 robot_height=ROBOT_TORSO_HEIGHT_M):
        h, r = float(controlled_height), float(robot_height)
        if not (np.isfinite(h) and h > 0.05 and np.isfinite(r) and r > 0):
            raise ValueError(f"robot view: heights must be positive metres, got controlled "
                             f"{controlled_height!r}, robot {robot_height!r}")
        self.scale = r / h
        self.set_transform(transform)

    @classmethod
    def for_model(cls, feature_options, path="the model", **kw) -> "RobotView | None":
        """The view a model's ``feature_options`` asks for (None without partner_relative); a
        ValueError naming ``path`` when the height is missing."""
        fo = feature_options or {}
        if not (fo.get("partner_relative") or fo.get("partner_in_my_frame")):
            return None
        if "controlled_height" not in fo:
            raise ValueError(f"{path}: a partner_relative model without feature_options "
                             f"controlled_height (its robot view's scale): retrain it with "
                             f"`train --partner-relative` or `--contact-adapt`")
        return cls(fo["controlled_height"], **kw)

    def set_transform(self, transform) -> None:
        if not isinstance(transform, Transform):
            transform = Transform(*parse_transform(transform))
        self.transform = transform
        self._R = transform.R / self.scale          # one affine map per frame: (R p + t) / s
        self._t = transform.t / self.scale

    def robot_origin(self) -> np.ndarray:
        """The robot's torso origin in the sensor frame (3,): where the partner's body frame
        points its x (skeleton_ingest body_x robot), from the same transform."""
        return self.transform.inverse().t

    def own(self, features) -> np.ndarray:
        """The partner's own body-frame features (metres of the sensor's scene) at the trained
        person's scale: ``features / s``."""
        return np.asarray(features, dtype=np.float64) / self.scale

    def apply(self, points) -> np.ndarray:
        """Sensor-frame joints (..., K, 3) -> the partner-relative channels (..., K*3)."""
        p = np.asarray(points, dtype=np.float64)
        out = p @ self._R.T + self._t
        return out.reshape(p.shape[:-2] + (p.shape[-2] * 3,))

    def robot_from_model(self, features) -> np.ndarray:
        """The inverse of the scaling (model-space points (..., K*3) -> robot torso frame
        (..., K, 3)): where a model-space contact target is at the robot."""
        f = np.asarray(features, dtype=np.float64)
        return f.reshape(f.shape[:-1] + (-1, 3)) * self.scale
