"""The run-time contract: topic names, QoS, stamps, name->index mapping, rates and units.

One place for what the nodes, tools, tests and the main job must agree on. Imports no rclpy
at module level, so the maths modules may use it too.

* Topic names, QoS kinds and stamps are the shared ROS layer's (:mod:`interaction_ros.topics`,
  :mod:`interaction_ros.stamps`: the robot packages use them without this package); they are
  importable here under the same names.
* The model rate and the partner's joint set are the model file's (``sample_rate``,
  ``joint_names_b``); :data:`MODEL_RATE_HZ` is only the default for training.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "HUMAN_JOINT_STATES", "DEMONSTRATOR_JOINT_STATES", "DEMONSTRATION_INFO", "OBSERVED",
    "HUMAN_SKELETON", "DEMONSTRATOR_SKELETON", "BODY_TRACKING_DATA", "FOLLOWED_PARTNER",
    "RESPONSE", "BEHAVIORS", "PARTNER_FORECAST", "CONTACT_PHASE", "DELAY_BUDGET", "NAO_JOINT_COMMANDS", "NAO_JOINT_STATES", "NAO_JOINT_TRAJECTORY", "NAO_ODOM",
    "NAO_RETARGET_MARKERS", "NAOQI_JOINT_ANGLES", "NAOQI_JOINT_STATES", "DIAGNOSTICS", "PIPELINE_TOPICS", "bag_topic",
    "MODEL_RATE_HZ", "ANGLE_UNITS", "ROBOT_TORSO_HEIGHT_M", "ROBOT_FRAME", "NS_PER_S", "stamp_to_ns", "ns_to_stamp", "seconds_to_ns",
    "seconds_to_stamp",
    "ns_to_seconds", "duration_msg", "QOS_CHOICES", "qos", "NameIndex", "ContractError",
]

# -- topics, QoS and stamps: the ROS layer's (interaction_ros), under their names here too ------
from interaction_ros.stamps import *  # noqa: E402,F401,F403
from interaction_ros.topics import *  # noqa: E402,F401,F403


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
