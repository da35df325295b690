"""skeleton_ingest: Kinect-style skeleton stream in, canonical postures at the model rate out.

usage: ros2 run interaction_learning skeleton_ingest [--ros-args -p name:=value ...]

Subscribes  ~input_topic   (sensor_msgs/JointState, default human/joint_states, sensor-data QoS)
Publishes   ~output_topic  (interaction_msgs/AgentPosture, default interaction/observed)
Parameters  model (optional model file: its sample_rate sets the rate and its partner joint set
            is checked against this ingestion's output), rate (Hz; 0 = the model's, or 10
            without a model; a rate that disagrees with the model's is an error), input_topic,
            output_topic, angle_unit (rad|deg), max_gap (s, 0.5), input_qos
            (sensor_data|reliable), agent_id, max_future (s, 1.0), warn_period (s, 2.0)

Bad frames (length mismatch, NaN/inf, unknown or missing joints, stamps out of order or too far
in the future, absurd sizes) are dropped with a throttled warning and counted; they never reach
the output. No valid frame for max_gap seconds publishes one NOT_TRACKED posture; tracking
resumes with the next good frame.
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys
from collections import Counter

from rclpy.node import Node
from sensor_msgs.msg import JointState

from interaction_msgs.msg import AgentPosture

from .. import contract as rt
from .. import skeleton as sk
from ..ingest import FrameRejected, SkeletonIngestor, rate_from_model
from .common import declare, install_validation, run_node


class SkeletonIngestNode(Node):
    """skeleton_ingest node (see module docstring)."""

    node_name = "skeleton_ingest"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        self.input_topic = declare(self, "input_topic", rt.HUMAN_JOINT_STATES,
                                   "Kinect-style sensor_msgs/JointState stream to ingest")
        self.output_topic = declare(self, "output_topic", rt.OBSERVED,
                                    "interaction_msgs/AgentPosture output at the model rate")
        model = declare(self, "model", "", "model file whose sample_rate and joint set this "
                        "ingestion serves (optional)", read_only=True)
        rate = declare(self, "rate", 0.0, "model rate in Hz; 0 = the model file's (10 without "
                       "one); must agree with the model's", min_value=0.0, max_value=1000.0)
        unit = declare(self, "angle_unit", "rad", "unit of the incoming positions",
                       choices=tuple(rt.ANGLE_UNITS))
        self.max_gap = declare(self, "max_gap", 0.5, "seconds without a valid frame before NOT_TRACKED",
                               min_value=0.01, max_value=60.0)
        qos = declare(self, "input_qos", "sensor_data", "QoS of the input subscription",
                      choices=("sensor_data", "reliable"))
        self.agent_id = declare(self, "agent_id", "human", "agent_id written into the postures")
        max_future = declare(self, "max_future", 1.0, "largest accepted stamp lead over now, s",
                             min_value=0.0, max_value=3600.0)
        self.warn_period = declare(self, "warn_period", 2.0, "throttle period of bad-frame warnings, s",
                                   min_value=0.0, max_value=3600.0)
        install_validation(self)
        rate = rate_from_model(model or None, rate or None)
        self.ingestor = SkeletonIngestor(rate=rate, unit=unit, max_future=max_future,
                                         max_gap=self.max_gap)
        self.dropped = Counter()
        self.received = 0
        self.published = 0
        self.tracking = False
        self._last_good = None
        self._names = list(sk.ANGLE_NAMES)
        self.pub = self.create_publisher(AgentPosture, self.output_topic, 10)
        self.sub = self.create_subscription(JointState, self.input_topic, self.on_frame, rt.qos(qos))
        self.timer = self.create_timer(min(self.max_gap / 4.0, 0.1), self.check_tracking)
        self.get_logger().info(f"ingesting {self.input_topic} -> {self.output_topic} at {rate:g} Hz "
                               f"({unit}, {qos} QoS)")

    def on_frame(self, msg: JointState):
        self.received += 1
        now = self.get_clock().now().nanoseconds
        try:
            outputs = self.ingestor.push(msg.name, msg.position, rt.stamp_to_ns(msg.header.stamp), now)
        except FrameRejected as exc:
            self.dropped[exc.reason] += 1
            self.get_logger().warning(
                f"dropped frame on {self.input_topic} ({exc.reason}): {exc} "
                f"[{sum(self.dropped.values())} dropped so far]",
                throttle_duration_sec=self.warn_period)
            return
        self._last_good = now
        self.tracking = True
        for t_ns, angles in outputs:
            out = AgentPosture()
            out.header.stamp = rt.ns_to_stamp(t_ns, type(out.header.stamp))
            out.header.frame_id = msg.header.frame_id
            out.agent_id = self.agent_id
            out.role = AgentPosture.ROLE_OPPONENT
            out.tracking_state = AgentPosture.TRACKING_TRACKED
            out.joint_names = self._names
            out.angles = angles.tolist()
            self.pub.publish(out)
            self.published += 1

    def check_tracking(self):
        if not self.tracking or self._last_good is None:
            return
        now = self.get_clock().now().nanoseconds
        if rt.ns_to_seconds(now - self._last_good) > self.max_gap:
            self.tracking = False
            self.ingestor.reset()
            out = AgentPosture()
            out.header.stamp = self.get_clock().now().to_msg()
            out.agent_id = self.agent_id
            out.role = AgentPosture.ROLE_OPPONENT
            out.tracking_state = AgentPosture.TRACKING_NOT_TRACKED
            self.pub.publish(out)
            self.get_logger().warning(f"tracking lost: no valid frame on {self.input_topic} "
                                      f"for {self.max_gap:g} s")


def main(args=None):
    return run_node(SkeletonIngestNode, args)


if __name__ == "__main__":
    sys.exit(main())
