"""Topic names and QoS kinds of the interaction packages' ROS graph. No rclpy at import.

* Topics are *relative* names (they resolve under the node's namespace, so a second robot or
  partner is a namespace, not a new set of parameters); bags record the absolute names
  (:func:`bag_topic`), as written by ``bvh_to_bag`` / ``bag_record``.
* QoS: skeleton streams are sensor data (best effort, keep last: a late frame is worth nothing),
  model outputs and robot commands are reliable, one-off descriptions are latched
  (transient local), see :func:`qos` (profiles are built on demand).
"""
from __future__ import annotations

__all__ = [
    "HUMAN_JOINT_STATES", "DEMONSTRATOR_JOINT_STATES", "DEMONSTRATION_INFO", "OBSERVED",
    "HUMAN_SKELETON", "DEMONSTRATOR_SKELETON", "BODY_TRACKING_DATA", "FOLLOWED_PARTNER",
    "RESPONSE", "BEHAVIORS", "PARTNER_FORECAST", "CONTACT_PHASE", "DELAY_BUDGET", "NAO_JOINT_COMMANDS",
    "NAO_JOINT_STATES", "NAO_JOINT_TRAJECTORY", "NAO_ODOM", "NAO_RETARGET_MARKERS", "NAOQI_JOINT_ANGLES",
    "NAOQI_JOINT_STATES", "DIAGNOSTICS", "ROBOT_DESCRIPTION", "TF", "TF_STATIC", "INTERACTION_MARKERS",
    "VISUALISATION_TOPICS", "PIPELINE_TOPICS", "bag_topic", "ROBOT_FRAME", "QOS_CHOICES", "qos",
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
PARTNER_FORECAST = "interaction/partner_forecast"    # interaction_msgs/PartnerForecast
CONTACT_PHASE = "interaction/contact"                # interaction_msgs/ContactPhase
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

# The robot frame the partner is expressed in (NAO's torso: the counterpart of a person's pelvis).
ROBOT_FRAME = "torso"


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
