"""The model contract: what training and run time must agree on besides the model file itself:
the default model rate, the angle units, the robot geometry the learning side needs, and the
joint-name mapping (:class:`NameIndex`, :class:`ContractError`).

Imports no rclpy, so the maths modules use it too. Topic names, QoS kinds and stamps are the
shared ROS layer's (:mod:`interaction_ros.topics`, :mod:`interaction_ros.stamps`). The model
rate and the partner's joint set of a trained model are its file's (``sample_rate``,
``joint_names_b``); :data:`MODEL_RATE_HZ` is only the default for training.
"""
from __future__ import annotations

import numpy as np

__all__ = ["MODEL_RATE_HZ", "ANGLE_UNITS", "ROBOT_TORSO_HEIGHT_M", "NameIndex", "ContractError"]


# -- rates and units ------------------------------------------------------------------------------
MODEL_RATE_HZ = 10.0            # paper: the models run at 10 Hz (tau = 20 frames = 2 s)
ANGLE_UNITS = {"rad": 1.0, "deg": float(np.pi / 180.0)}   # factor to radians

# -- robot geometry shared with interaction_learning (which cannot import nao_retarget) -----------
# NAO's torso frame origin above the floor in the balance IK's standing pose (knees slightly
# bent; nao_retarget.balance.BalanceIK.standing_height, test_contact_live checks they agree):
# the live robot view's scale reference (interaction_learning.robot_view).
ROBOT_TORSO_HEIGHT_M = 0.321

# -- name -> index --------------------------------------------------------------------------------
class ContractError(ValueError):
    """Data that break the contract between training and run time (joint set, rate)."""


class NameIndex:
    """Where each of ``wanted`` names sits in an incoming names list, cached for the common
    case of the same list frame after frame (the check is an identity or equality test, no
    allocation). ``index(names)`` -> int array (len(wanted),) or ValueError naming what is
    missing; ``what`` says whose names they are in the message. ``resolve(names) -> index``
    replaces the lookup when several naming conventions are accepted (e.g. Kinect v1/v2)."""

    def __init__(self, wanted=(), what: str = "frame", resolve=None):
        self.wanted = list(wanted)
        self.what = what
        self.resolve = resolve
        self._names = None
        self._index = None

    def index(self, names) -> np.ndarray:
        if self._names is not None and (names is self._names or names == self._names):
            return self._index
        if self.resolve is not None:
            self._index = np.asarray(self.resolve(names), dtype=np.intp)
            self._names = list(names)
            return self._index
        pos = {n: i for i, n in enumerate(names)}
        missing = [n for n in self.wanted if n not in pos]
        if missing:
            raise ValueError(f"{self.what} lacks {len(missing)} of the {len(self.wanted)} joints "
                             f"needed (first: {missing[:3]})")
        self._index = np.array([pos[n] for n in self.wanted], dtype=np.intp)
        self._names = list(names)
        return self._index
