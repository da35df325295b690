"""The run-time contract: topic names, QoS, stamps, name->index mapping, rates and units.

One place for what the nodes, tools, tests and the main job must agree on. Imports no rclpy
at module level (QoS profiles are built on demand), so the maths modules may use it too.

* Topics are *relative* names (they resolve under the node's namespace, so a second robot or
  partner is a namespace, not a new set of parameters); bags record the absolute names
  (:func:`bag_topic`), as written by ``bvh_to_bag`` / ``bag_record``.
* QoS: skeleton streams are sensor data (best effort, keep last: a late frame is worth nothing),
  model outputs and robot commands are reliable, one-off descriptions are latched
  (transient local), see :func:`qos`.
* Stamps are integer nanoseconds inside the code (float seconds at epoch scale only resolve
  ~0.2 us), converted at the message boundary with :func:`stamp_to_ns` / :func:`ns_to_stamp`.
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

# -- topics (relative; bags use bag_topic(name)) -------------------------------------------------
HUMAN_JOINT_STATES = "human/joint_states"            # sensor_msgs/JointState, the partner (Kinect-style)
DEMONSTRATOR_JOINT_STATES = "demonstrator/joint_states"  # the demonstrator, in training bags
DEMONSTRATION_INFO = "demonstration/info"            # std_msgs/String JSON, in training bags
HUMAN_SKELETON = "human/skeleton"                    # interaction_msgs/Skeleton3D, the partner's 3-D joints
DEMONSTRATOR_SKELETON = "demonstrator/skeleton"      # the demonstrator's 3-D joints, in training bags
BODY_TRACKING_DATA = "body_tracking_data"            # visualization_msgs/MarkerArray, Azure Kinect driver
FOLLOWED_PARTNER = "interaction/followed_partner"    # interaction_msgs/FollowedPartner, whom the ingest follows
OBSERVED = "interaction/observed"                    # interaction_msgs/AgentPosture at the model rate
RESPONSE = "interaction/response"                    # interaction_msgs/InteractionResponse
BEHAVIORS = "interaction/behaviors"                  # interaction_msgs/BehaviorLikelihoods
PARTNER_FORECAST = "interaction/partner_forecast"    # interaction_msgs/PartnerForecast (issue 22)
CONTACT_PHASE = "interaction/contact"                # interaction_msgs/ContactPhase (issue 20)
DELAY_BUDGET = "interaction/delay_budget"            # diagnostic_msgs/DiagnosticArray, delay_monitor
NAO_JOINT_COMMANDS = "nao/joint_commands"            # sensor_msgs/JointState to the robot
NAO_JOINT_STATES = "nao/joint_states"                # sensor_msgs/JointState from the robot
NAO_JOINT_TRAJECTORY = "nao/joint_trajectory"        # trajectory_msgs/JointTrajectory
NAO_ODOM = "nao/odom"                                # nav_msgs/Odometry, the torso in the world (floating base)
NAO_RETARGET_MARKERS = "nao/retarget_markers"        # visualization_msgs/MarkerArray
# NAO's own driver, naoqi_driver2 (retarget / nao_sim with interface:=naoqi), its topic names.
NAOQI_JOINT_ANGLES = "joint_angles"                  # naoqi_bridge_msgs/JointAnglesWithSpeed to the robot
NAOQI_JOINT_STATES = "joint_states"                  # sensor_msgs/JointState, the robot's measured angles
DIAGNOSTICS = "/diagnostics"                         # the ROS-wide diagnostics topic (absolute)
# Visualisation (RViz / Foxglove): the URDF (latched), the robot's links, the skeleton markers.
ROBOT_DESCRIPTION = "robot_description"              # std_msgs/String, transient local (retarget)
TF = "tf"                                            # tf2_msgs/TFMessage (nao_sim)
TF_STATIC = "tf_static"                              # tf2_msgs/TFMessage, transient local (nao_sim)
INTERACTION_MARKERS = "interaction/markers"          # visualization_msgs/MarkerArray (interaction_markers)
VISUALISATION_TOPICS = (ROBOT_DESCRIPTION, INTERACTION_MARKERS)   # + TF, TF_STATIC where tf2_msgs exists

# What the pipeline publishes downstream of the skeleton stream (recorded by the main job).
PIPELINE_TOPICS = (OBSERVED, RESPONSE, BEHAVIORS, NAO_JOINT_COMMANDS, NAO_JOINT_STATES)


def bag_topic(name: str) -> str:
    """The absolute name a relative topic has in bags (recorded in the root namespace)."""
    return name if name.startswith("/") else "/" + name


# -- rates and units ------------------------------------------------------------------------------
MODEL_RATE_HZ = 10.0            # paper: the models run at 10 Hz (tau = 20 frames = 2 s)
ANGLE_UNITS = {"rad": 1.0, "deg": float(np.pi / 180.0)}   # factor to radians

# -- robot geometry shared with interaction_learning (which cannot import nao_retarget) -----------
# NAO's torso frame origin above the floor in the balance IK's standing pose (knees slightly
# bent; nao_retarget.balance.BalanceIK.standing_height, test_contact_live checks they agree):
# the live robot view's scale reference (interaction_learning.robot_view).
ROBOT_TORSO_HEIGHT_M = 0.321
# The robot frame the partner is expressed in (NAO's torso: the counterpart of a person's pelvis).
ROBOT_FRAME = "torso"

# -- stamps ---------------------------------------------------------------------------------------
NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time (or anything with sec/nanosec) -> integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int, cls):
    """Integer nanoseconds -> an instance of the Time class ``cls`` (message or rosbags type)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return cls(sec=sec, nanosec=nanosec)


def seconds_to_stamp(seconds: float, cls):
    """Float seconds (e.g. epoch times of generated bags) -> Time class ``cls``, splitting off
    the whole seconds first so the nanoseconds keep their precision at epoch scale."""
    sec = int(np.floor(seconds))
    nanosec = int(round((seconds - sec) * NS_PER_S))
    if nanosec >= NS_PER_S:
        sec, nanosec = sec + 1, nanosec - NS_PER_S
    return cls(sec=sec, nanosec=nanosec)


def seconds_to_ns(seconds: float) -> int:
    return int(round(float(seconds) * NS_PER_S))


def ns_to_seconds(ns) -> float:
    return ns * 1e-9


def duration_msg(seconds: float):
    """builtin_interfaces/Duration of ``seconds`` (>= 0)."""
    from builtin_interfaces.msg import Duration
    return ns_to_stamp(max(seconds_to_ns(seconds), 0), Duration)


# -- QoS ------------------------------------------------------------------------------------------
QOS_CHOICES = ("sensor_data", "reliable", "latched")


def qos(kind: str, depth: int = 10):
    """The QoS profile of a kind of stream: "sensor_data" (skeleton streams: best effort, keep
    last), "reliable" (model outputs, robot commands), "latched" (reliable + transient local,
    depth 1: descriptions a late subscriber must still get)."""
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                           qos_profile_sensor_data)
    if kind == "sensor_data":
        return qos_profile_sensor_data
    if kind == "reliable":
        return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
    if kind == "latched":
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    raise ValueError(f"qos must be one of {QOS_CHOICES}, got {kind!r}")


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
