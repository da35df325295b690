"""skeleton_ingest: a skeleton stream in, the model's features at the model rate out.

usage: ros2 run interaction_learning skeleton_ingest [--ros-args -p name:=value ...]

input_type (read-only):
  joint_state   sensor_msgs/JointState of Kinect-style canonical angles (default topic
                human/joint_states) -> AgentPosture of the 54 canonical angles [rad]
  azure_kinect  visualization_msgs/MarkerArray as the Azure Kinect ROS driver publishes body
                tracking (default body_tracking_data; id = body_id * 100 + k4abt joint index)
  skeleton3d    interaction_msgs/Skeleton3D (default human/skeleton; several bodies by body_id)
  ros4hri       ROS4HRI bodies: hri_msgs/IdsList on humans/bodies/tracked (reliable, volatile,
                depth 1) and each body's link frames on /tf and /tf_static (tf2_msgs), read in
                reference_frame (default torso), mapped onto the model's joints by
                interaction_learning.ros4hri's table (the wrist for the hand; doc/ros4hri.md);
                a missing or stale link frame is a joint held at its last position; the persons'
                engagement from humans/persons/*. Needs hri_msgs and tf2_msgs (a clear start-up
                error without them)
  The position inputs give position features: AgentPosture joint_names "<joint>.x|y|z", values [m]
  in the partner's body frame (interaction_learning.features, the code training uses); for a
  partner_relative model also "robot/<joint>.x|y|z": the partner seen from the robot, scaled
  to the trained person's size (interaction_learning.robot_view).
Subscribes  input_topic   (sensor-data QoS by default)
Publishes   output_topic  (interaction_msgs/AgentPosture, default interaction/observed);
            position inputs: followed_topic (interaction_msgs/FollowedPartner, default
            interaction/followed_partner, transient local: whom the robot answers and why)
Parameters  model (optional model file: its sample_rate sets the rate and its partner joint set
            is checked against this ingestion's output), rate (Hz; 0 = the model's, or 10
            without a model; a rate that disagrees with the model's is an error), input_type,
            input_topic (empty: the input type's usual topic), output_topic, angle_unit
            (rad|deg; joint_state only), max_gap (s, 0.5), input_qos (sensor_data|reliable),
            agent_id, max_future (s, 1.0), warn_period (s, 2.0); positions only, the partner
            policy (interaction_learning.partner_policy): body_selection (nearest|engaged|fixed),
            body_id (a string or an integer; '' / -1 none), max_distance (m, 2.5),
            field_of_view (deg, 120), hold_time (s, 0.5), keep_time (s, 0.5),
            occluded_keep_time (s, 2.0), occlusion_width (m, 0.4), max_jump (m, 0.4),
            max_bodies (10), robot_yaw (rad, 0) (max_distance 0 and field_of_view 360 by default
            but for ros4hri: a sensor frame has no "in front" until robot_position and
            robot_yaw place the robot); ros4hri: reference_frame; robot_position (x, y, z in the input frame; with a
            partner-relative model and body_x robot, the default [0, 0, 0] means the robot's torso
            as partner_to_robot / the tf tree place it), body_x
            (forward|robot: the body frame's x), up_rotation (9 numbers, row-major, input frame
            -> z up; default identity), min_confidence (0.5), and for a model trained with
            partner-relative channels (train --partner-relative/--contact-adapt): partner_to_robot
            (the skeleton's frame in the robot's torso frame, x y z qx qy qz qw; retarget's value),
            partner_frame (empty: partner_to_robot; else its tf frame, looked up on /tf and
            /tf_static towards robot_frame, default torso; needs tf2_msgs), tf_max_age (s, 0.5:
            an older /tf transform drops the frame); joint_state only: max_abs_angle (rad,
            4 pi: plausibility limit, 0 = none). A model whose partner joints the
            input lacks (azure_kinect: not k4abt joints) is an error at start-up.
            At run time: rate, angle_unit, max_gap, max_future (restart the output grid),
            agent_id, warn_period, the partner policy's parameters, partner_to_robot, tf_max_age
            take effect; the others are read-only
            (set them at start-up; remap topics instead of renaming them).
Topic names are relative: they resolve in the node's namespace (`-r __ns:=/robot1`).

Bad frames (length mismatch, NaN/inf, absurd values beyond max_abs_angle, unknown or missing
joints, stamps out of order or too far in the future, absurd sizes) are dropped with a throttled
warning and counted; they never reach the output. No valid frame for max_gap seconds publishes
one NOT_TRACKED posture; tracking resumes with the next good frame.

Several people in view (ROS4HRI bodies, Azure Kinect bodies, Skeleton3D messages of several
body_ids): the partner policy chooses whom to answer, with hysteresis (a passer-by or a bystander
does not take over); only the followed body is ingested. When the partner leaves or changes, the
ingest restarts and publishes one NOT_TRACKED posture (interaction_inference resets its model
state and behaviour selection; retarget goes to rest or to the new partner within its limits).

Two sensors publishing on input_topic: the ingest follows one, the first whose frames arrive,
told apart by header.frame_id (each sensor driver stamps its own frame), and logs which it
follows, which it ignores and the publishers' nodes; frames of the others are ignored (counted
in ``ignored``) until the followed one is silent for max_gap, then it follows the next that
sends. Two publishers with the same frame_id cannot be told apart: a throttled warning says so.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys
from collections import Counter

from sensor_msgs.msg import JointState

from interaction_msgs.msg import AgentPosture

from interaction_ros import topics
from interaction_ros.stamps import ns_to_seconds, ns_to_stamp, seconds_to_ns, stamp_to_ns
from ..contract import ANGLE_UNITS
from .. import skeleton as sk
from ..ingest import FrameRejected, SkeletonIngestor, SourceFollower, rate_from_model
from ..plausibility import MAX_ABS_ANGLE
from .skeleton_ingest_people import PartnerChoice
from .skeleton_ingest_ros4hri import Ros4hriInput
from interaction_ros.node import (LeanNode, declare, declare_attribute, declare_topic, install_validation,
                                  run_node, warn_throttled)

INPUT_TYPES = ("joint_state", "azure_kinect", "skeleton3d", "ros4hri")
DEFAULT_TOPICS = {"joint_state": topics.HUMAN_JOINT_STATES, "azure_kinect": topics.BODY_TRACKING_DATA,
                  "skeleton3d": topics.HUMAN_SKELETON, "ros4hri": "humans/bodies/tracked"}


class SkeletonIngestNode(PartnerChoice, Ros4hriInput, LeanNode):
    """skeleton_ingest node (see module docstring)."""

    node_name = "skeleton_ingest"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        self.input_type = declare(self, "input_type", "joint_state",
                                  "input message kind: JointState angles, Azure Kinect MarkerArray, "
                                  "Skeleton3D positions or ROS4HRI bodies (tf frames)",
                                  choices=INPUT_TYPES, read_only=True)
        self.input_topic = declare_topic(self, "input_topic", "",
                                         "stream to ingest (empty: the input type's usual topic)")
        self.input_topic = self.input_topic or DEFAULT_TOPICS[self.input_type]
        self.output_topic = declare_topic(self, "output_topic", topics.OBSERVED,
                                          "interaction_msgs/AgentPosture output at the model rate")
        self.model = model = declare(self, "model", "", "model file whose sample_rate and joint set this "
                        "ingestion serves (optional)", read_only=True)
        self._grid = {
            "rate": declare(self, "rate", 0.0, "model rate in Hz; 0 = the model file's (10 without "
                            "one); must agree with the model's", min_value=0.0, max_value=1000.0,
                            on_set=lambda v: self._set_grid(rate=v)),
            "unit": declare(self, "angle_unit", "rad", "unit of the incoming positions (joint_state)",
                            choices=tuple(ANGLE_UNITS), on_set=lambda v: self._set_grid(unit=v)),
            "max_gap": declare(self, "max_gap", 0.5, "seconds without a valid frame before NOT_TRACKED",
                               min_value=0.01, max_value=60.0, on_set=lambda v: self._set_grid(max_gap=v)),
            "max_future": declare(self, "max_future", 1.0, "largest accepted stamp lead over now, s",
                                  min_value=0.0, max_value=3600.0,
                                  on_set=lambda v: self._set_grid(max_future=v)),
        }
        qos = declare(self, "input_qos", "sensor_data", "QoS of the input subscription",
                      choices=("sensor_data", "reliable"), read_only=True)
        declare_attribute(self, "agent_id", "human", "agent_id written into the postures")
        self.max_abs_angle = declare(self, "max_abs_angle", MAX_ABS_ANGLE, "plausibility limit of an "
                                     "incoming angle in rad (0: none); beyond it the frame is dropped",
                                     min_value=0.0, max_value=1e6, read_only=True)
        declare_attribute(self, "warn_period", 2.0, "throttle period of bad-frame warnings, s",
                          min_value=0.0, max_value=3600.0)
        self._positions_input = self.input_type != "joint_state"
        rate = self._grid_rate(self._grid["rate"])
        self.max_gap = self._grid["max_gap"]
        if self._positions_input:
            self._declare_positions(model, rate, self._grid["max_future"])
        install_validation(self)
        self.timer = None
        self._set_grid()
        unit = self._grid["unit"]
        self.dropped = Counter()
        self.ignored = Counter()          # frames of sensors not followed, by frame_id
        self.received = 0
        self.published = 0
        self.tracking = False
        self._last_good = None
        self._names = list(sk.ANGLE_NAMES)
        self.pub = self.create_publisher(AgentPosture, self.output_topic, 10)
        if self._positions_input:
            from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
            from interaction_msgs.msg import FollowedPartner
            self._followed_key, self._skeleton_bodies = None, {}
            self.followed_pub = self.create_publisher(FollowedPartner, self.followed_topic, QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL))
        if self.input_type == "ros4hri":
            self._start_ros4hri()
        elif self.input_type == "joint_state":
            self.sub = self.create_subscription(JointState, self.input_topic, self.on_frame,
                                                topics.qos(qos))
        elif self.input_type == "azure_kinect":
            from visualization_msgs.msg import MarkerArray
            self.sub = self.create_subscription(MarkerArray, self.input_topic, self.on_markers,
                                                topics.qos(qos))
        else:
            from interaction_msgs.msg import Skeleton3D
            self.sub = self.create_subscription(Skeleton3D, self.input_topic, self.on_skeleton,
                                                topics.qos(qos))
        # Resolved names (namespace and remapping applied), not the parameters' defaults.
        self.input_topic, self.output_topic = self.sub.topic_name, self.pub.topic_name
        self.get_logger().info(f"ingesting {self.input_topic} -> {self.output_topic} at {self.rate:g} Hz "
                               f"({unit}, {'reliable, depth 1' if self.input_type == 'ros4hri' else qos} QoS)")

    def _numbers(self, name, default, n, description):
        """A read-only array of ``n`` numbers; integers are accepted too (``[0,0,1,...]`` as a
        user types it on the command line), so the parameter is dynamically typed."""
        from rcl_interfaces.msg import ParameterDescriptor
        self.declare_parameter(name, default, ParameterDescriptor(
            description=description, read_only=True, dynamic_typing=True))
        value = self.get_parameter(name).value
        try:
            out = [float(v) for v in value]
        except (TypeError, ValueError):
            raise ValueError(f"parameter {name}={value!r} must be {n} numbers") from None
        if len(out) != n or not all(abs(v) < float("inf") for v in out):
            raise ValueError(f"parameter {name}={value!r} must be {n} finite numbers")
        return out

    def _grid_rate(self, rate):
        return rate_from_model(self.model or None, rate or None,
                               features="positions" if self._positions_input else "angles")

    def _set_grid(self, **change):
        """(Re)build the ingestor with the grid settings; a run-time change starts a new grid."""
        cfg = {**self._grid, **change}
        rate = self._grid_rate(cfg["rate"])
        if self._positions_input:
            if "unit" in change:
                raise ValueError("angle_unit applies to input_type joint_state only (positions are m)")
            ingestor = self._position_ingestor(rate, cfg["max_future"], cfg["max_gap"])
            self.positions = ingestor
        else:
            ingestor = SkeletonIngestor(rate=rate, unit=cfg["unit"], max_future=cfg["max_future"],
                                        max_gap=cfg["max_gap"], max_abs_angle=self.max_abs_angle)
        self._grid, self.ingestor = cfg, ingestor
        self.rate, self.max_gap = rate, cfg["max_gap"]
        self.sources = SourceFollower(seconds_to_ns(self.max_gap))
        if self.timer is not None:
            self.destroy_timer(self.timer)
        self.timer = self.create_timer(min(self.max_gap / 4.0, 0.1), self.check_tracking)

    def _declare_positions(self, model, rate, max_future):
        """Parameters and the ingestor of the position inputs (azure_kinect, skeleton3d)."""
        import numpy as np
        from ..body_tracking import PositionIngestor
        from ..features import feature_names
        self._followed_frame = ""
        if self.input_type == "ros4hri":
            self._declare_ros4hri()
        self._declare_policy()
        robot = self._numbers("robot_position", [0.0, 0.0, 0.0], 3, "the robot's position in "
                              "the input frame, m (nearest body; body_x=robot)")
        body_x = declare(self, "body_x", "forward", "body frame x axis: the body's forward "
                         "direction, or towards robot_position", choices=("forward", "robot"),
                         read_only=True)
        up = self._numbers("up_rotation", [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], 9,
                           "rotation from the input frame to a z-up frame, 9 numbers row-major "
                           "(identity: the input frame is z up)")
        min_conf = declare(self, "min_confidence", 0.5, "joint confidence below which a joint "
                           "is held at its last position (tracking state INFERRED)",
                           min_value=0.0, max_value=1.0, read_only=True)
        joints, options = None, {}
        if model:
            from ..model_io import read_metadata
            meta = read_metadata(model)
            joints, options = meta["joint_names_b"], meta.get("feature_options") or {}
        if self.input_type == "ros4hri":
            from .. import ros4hri
            if joints is None:                # no model: the link frames by their names
                joints = self._links = ros4hri.LINKS
            else:
                try:
                    self._links = ros4hri.links_for(joints)
                except ValueError as exc:
                    raise ValueError(f"{model}: {exc}") from None
        self._declare_robot_view(model, options)
        R = np.reshape(up, (3, 3))
        # a partner-relative model knows where the robot is (partner_to_robot / tf): with
        # body_x robot and robot_position left at its default, the body frame points there
        from_view = (self.robot_view is not None and body_x == "robot"
                     and list(robot) == [0.0, 0.0, 0.0])

        def position_ingestor(rate, max_future, max_gap):
            ingestor = PositionIngestor(
                rate=rate, joint_names=joints, up_rotation=R,
                robot_position=robot if body_x == "robot" else None, min_confidence=min_conf,
                max_future=max_future, max_gap=max_gap, robot_view=self.robot_view,
                robot_from_view=from_view)
            if self.input_type == "azure_kinect" and joints is None:
                ingestor.joint_names = sk.K4ABT_JOINTS
            return ingestor
        self._position_ingestor = position_ingestor
        self.positions = position_ingestor(rate, max_future, self.max_gap)
        self._to_robot = (R, R @ np.asarray(robot))    # the policy's robot frame (z up, at robot)
        if self.input_type == "azure_kinect":
            missing = self.positions.covers(sk.K4ABT_JOINTS)
            if missing:
                raise ValueError(f"{model}: the model's partner joints {missing[:4]} are not "
                                 f"k4abt joints (input_type=azure_kinect gives "
                                 f"{', '.join(sk.K4ABT_JOINTS[:4])}, ...)")
            if joints is None:
                self.positions.joint_names = sk.K4ABT_JOINTS
        self._feature_names = None if joints is None else feature_names(joints)
        if self.robot_view is not None:
            from ..robot_view import partner_relative_names
            self._feature_names += partner_relative_names(joints)

    def _declare_robot_view(self, model, options):
        """The partner-relative channels of a ``partner_relative`` model
        (interaction_learning.robot_view): the partner's frame in the robot's from the static
        ``partner_to_robot`` or, with ``partner_frame``, from /tf."""
        from .. import tf_tree
        from ..robot_view import RobotView
        static = declare(self, "partner_to_robot", list(tf_tree.IDENTITY), "the partner "
                         "skeleton's frame in the robot's torso frame [x y z qx qy qz qw] (static "
                         "transform; the value retarget's partner_to_robot has), used while "
                         "partner_frame is empty", on_set=self._set_partner_to_robot)
        tf_tree.parse_transform(static)
        self.partner_frame = declare(self, "partner_frame", "", "the partner skeleton's tf frame "
                                     "(the sensor's): look the transform up on /tf and /tf_static "
                                     "(empty: the static partner_to_robot)", read_only=True)
        self.robot_frame = declare(self, "robot_frame", topics.ROBOT_FRAME, "the robot's tf frame "
                                   "the partner is expressed in (NAO's torso)", read_only=True)
        declare_attribute(self, "tf_max_age", 0.5, "a /tf transform older than this, s, than "
                          "the skeleton frame is stale: the frame is dropped",
                          min_value=0.0, max_value=3600.0)
        self.robot_view = RobotView.for_model(options, model, transform=static)
        self.tf = None
        if self.robot_view is None:
            if self.partner_frame:
                self.get_logger().info(f"partner_frame '{self.partner_frame}' unused: the model "
                                       f"has no partner-relative channels")
            return
        if self.partner_frame:
            from .tf_listener import TfListener
            self.tf = TfListener(self)
            where = f"/tf '{self.partner_frame}' -> '{self.robot_frame}'"
        else:
            where = f"partner_to_robot {list(static)}"
        self.get_logger().info(f"partner-relative channels (robot view, scale "
                               f"{self.robot_view.scale:.3f}) from {where}")

    def _set_partner_to_robot(self, value):
        from ..tf_tree import parse_transform
        parse_transform(value)                 # refused with the reason before anything changes
        if self.robot_view is not None and not self.partner_frame:
            self.robot_view.set_transform(value)

    def on_markers(self, msg):
        """Azure Kinect body tracking: group markers into bodies, pick the partner, ingest."""
        import numpy as np
        from ..body_tracking import bodies_from_markers
        self.received += 1
        markers = [m for m in msg.markers if m.action == 0]   # ADD/MODIFY; DELETE carry no pose
        if not markers:
            return
        ids = np.fromiter((m.id for m in markers), dtype=np.int64, count=len(markers))
        pos = np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in markers])
        bodies = bodies_from_markers(ids, pos)
        body = self._choose({str(b): np.nanmean(P, axis=0) for b, (P, _) in bodies.items()})
        if body is None:
            return
        P, present = bodies[int(body)]
        first = markers[0]
        self._ingest(sk.K4ABT_JOINTS, P, present.astype(np.float64),
                     stamp_to_ns(first.header.stamp), first.header.frame_id)

    def on_skeleton(self, msg):
        """One body's skeleton: with several bodies (body_id) on the topic, the partner policy
        chooses among the bodies seen within keep_time; only the followed body's frames are
        ingested."""
        import numpy as np
        self.received += 1
        pos = np.array([(q.x, q.y, q.z) for q in msg.positions]).reshape(-1, 3)
        now = self.get_clock().now().nanoseconds
        if not self._followed(msg.header.frame_id, now):
            return
        c = np.asarray(msg.confidences, dtype=np.float64)
        ok = np.all(np.isfinite(pos), axis=1) & ((c >= self.positions.hold.min_confidence)
                                                 if c.shape == (len(pos),) else True)
        ref = pos[ok].mean(axis=0) if ok.any() else None
        seen = self._skeleton_bodies
        seen[msg.body_id] = (ref, now)
        horizon = seconds_to_ns(max(self._policy_cfg["keep_time"], self.max_gap))
        for b in [b for b, (_, t) in seen.items() if now - t > horizon]:
            del seen[b]
        if len(seen) > 4 * self.policy.max_bodies:      # a flood of ids: forget the oldest
            for b in sorted(seen, key=lambda b: seen[b][1])[:len(seen) - 4 * self.policy.max_bodies]:
                del seen[b]
        if self._choose({b: p for b, (p, _) in seen.items()}) != msg.body_id:
            return
        self._ingest(list(msg.joint_names), pos, c, stamp_to_ns(msg.header.stamp),
                     msg.header.frame_id, checked=True)

    def _followed(self, frame_id, now) -> bool:
        """Whether a frame of sensor ``frame_id`` is from the sensor followed (see the module doc)."""
        ok, event = self.sources.accept(frame_id, now)
        if event is not None:
            pubs = [f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                    for i in self.get_publishers_info_by_topic(self.input_topic)]
            following = self.sources.following
            if event == "following":
                self.get_logger().info(f"following the sensor with frame_id '{following}' on "
                                       f"{self.input_topic} (publishers: {', '.join(pubs) or '?'})")
            else:
                self.get_logger().warning(
                    f"a second sensor on {self.input_topic}: frame_id '{frame_id}' is ignored, "
                    f"following '{following}' (publishers: {', '.join(pubs)}); it is followed "
                    f"only if '{following}' is silent for {self.max_gap:g} s")
        if not ok:
            self.ignored[frame_id] += 1
        return ok

    def _check_sources(self):
        """Several publishers but one frame_id: their frames cannot be told apart."""
        n = self.count_publishers(self.input_topic)
        if n > 1 and not self.sources.ignored and self.tracking:
            warn_throttled(self, "sources", max(self.warn_period, 5.0),
                           f"{n} publishers on {self.input_topic} but every frame has frame_id "
                           f"'{self.sources.following}': their frames cannot be told apart (give "
                           f"each sensor its own frame_id)")

    def _ingest(self, names, positions, confidences, stamp, frame_id, checked=False):
        now = self.get_clock().now().nanoseconds
        if not checked and not self._followed(frame_id, now):
            return
        try:
            if self.tf is not None:
                from ..tf_tree import TfLookupError
                try:
                    self.robot_view.set_transform(self.tf.tree.lookup(
                        self.robot_frame, self.partner_frame, stamp, self.tf_max_age))
                except TfLookupError as exc:
                    raise FrameRejected("transform", str(exc)) from None
            outputs, state = self.positions.push(names, positions, confidences, stamp, now)
        except FrameRejected as exc:
            self._drop(exc)
            return
        if self._feature_names is None:
            from ..features import feature_names
            self._feature_names = feature_names(self.positions.joint_names)
        self._publish(outputs, frame_id, self._feature_names, state, now)

    def _drop(self, exc):
        self.dropped[exc.reason] += 1
        warn_throttled(
            self, "dropped", self.warn_period,
            f"dropped frame on {self.input_topic} ({exc.reason}): {exc} "
            f"[{sum(self.dropped.values())} dropped so far]")

    def _publish(self, outputs, frame_id, names, state, now):
        self._last_good = now
        self.tracking = True
        for t_ns, values in outputs:
            out = AgentPosture()
            out.header.stamp = ns_to_stamp(t_ns, type(out.header.stamp))
            out.header.frame_id = frame_id
            out.agent_id = self.agent_id
            out.role = AgentPosture.ROLE_OPPONENT
            out.tracking_state = state
            out.joint_names = names
            out.angles = values.tolist()
            self.pub.publish(out)
            self.published += 1

    def on_frame(self, msg: JointState):
        self.received += 1
        now = self.get_clock().now().nanoseconds
        if not self._followed(msg.header.frame_id, now):
            return
        try:
            outputs = self.ingestor.push(msg.name, msg.position, stamp_to_ns(msg.header.stamp), now)
        except FrameRejected as exc:
            self._drop(exc)
            return
        self._publish(outputs, msg.header.frame_id, self._names, AgentPosture.TRACKING_TRACKED, now)

    def check_tracking(self):
        self._ticks = getattr(self, "_ticks", 0) + 1
        if self._ticks % 20 == 0:
            self._check_sources()
        if not self.tracking or self._last_good is None:
            return
        now = self.get_clock().now().nanoseconds
        if ns_to_seconds(now - self._last_good) > self.max_gap:
            self.ingestor.reset()
            self._publish_not_tracked(f"no valid frame on {self.input_topic} for "
                                      f"{self.max_gap:g} s")

    def _publish_not_tracked(self, why):
        """One NOT_TRACKED posture: the consumers (interaction_inference) restart their state."""
        self.tracking = False
        out = AgentPosture()
        out.header.stamp = self.get_clock().now().to_msg()
        out.agent_id = self.agent_id
        out.role = AgentPosture.ROLE_OPPONENT
        out.tracking_state = AgentPosture.TRACKING_NOT_TRACKED
        self.pub.publish(out)
        self.get_logger().warning(f"tracking lost: {why}")


def main(args=None):
    return run_node(SkeletonIngestNode, args)


if __name__ == "__main__":
    sys.exit(main())
