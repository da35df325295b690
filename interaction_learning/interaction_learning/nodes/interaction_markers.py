"""interaction_markers: the observed partner and the predicted response as skeletons for RViz and
Foxglove.

usage: ros2 run interaction_learning interaction_markers [--ros-args -p name:=value ...]

Subscribes  observed_topic  (interaction_msgs/AgentPosture, default interaction/observed)
            response_topic  (interaction_msgs/InteractionResponse, default interaction/response)
Publishes   markers_topic   (visualization_msgs/MarkerArray, default interaction/markers): per
                            skeleton one LINE_LIST of bones and one SPHERE_LIST of joints
                            (namespaces `partner` orange, `response` blue), in frame_id
Parameters  frame_id (default `world`: the simulator's world frame, floor at z = 0, the robot at
            the origin facing +x), partner_pose [x, y, yaw] where the partner stands (default
            1.2 m in front of the robot, facing it), response_pose [x, y, yaw] where the predicted
            response (the human-form motion the robot imitates) is drawn (default beside the
            robot), scale (1.0: a 1.75 m adult); all take effect when set at run time; read-only:
            the *_topic names (remap the topics instead)

Skeletons come from the canonical forward kinematics (interaction_learning.skeleton, default
adult offsets). Markers are stamped with the node clock (sim time under use_sim_time), so a
viewer finds the frame at that time. A NOT_TRACKED posture deletes the partner's skeleton.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import math
import sys

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from interaction_msgs.msg import AgentPosture, InteractionResponse

from interaction_ros.topics import INTERACTION_MARKERS, OBSERVED, RESPONSE
from .. import skeleton as sk
from interaction_ros.node import LeanNode, declare, declare_attribute, declare_topic, install_validation, run_node

# Canonical skeleton axes (x left, y up, z forward, cm) -> ROS body axes (x forward, y left,
# z up, m).
_TO_ROS = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]) * 0.01
_BONES = [(j, int(p)) for j, p in enumerate(sk.PARENT_INDEX) if p >= 0]
_COLORS = {"partner": (1.0, 0.55, 0.1, 1.0), "response": (0.2, 0.55, 1.0, 1.0)}


def skeleton_points(angles: np.ndarray, pose, scale: float = 1.0) -> np.ndarray:
    """Joint positions (18, 3) in metres in the markers' frame: canonical FK of one frame of
    angles (54,), turned into ROS axes, scaled, yawed and placed at pose = (x, y, yaw)."""
    p, _ = sk.forward_kinematics(np.asarray(angles, dtype=np.float64)[None, :])
    body = p[0] @ _TO_ROS.T * scale
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return body @ rot.T + np.array([x, y, 0.0])


class InteractionMarkersNode(LeanNode):
    """interaction_markers node (see module docstring)."""

    node_name = "interaction_markers"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        obs = declare_topic(self, "observed_topic", OBSERVED, "AgentPosture input")
        resp = declare_topic(self, "response_topic", RESPONSE, "InteractionResponse input")
        out = declare_topic(self, "markers_topic", INTERACTION_MARKERS, "MarkerArray output")
        self.frame_id = declare(self, "frame_id", "world", "frame of the markers",
                                on_set=self._set_frame_id)
        self.poses = {
            "partner": self._pose(declare(self, "partner_pose", [1.2, 0.0, math.pi],
                                          "where the partner stands: x, y (m), yaw (rad)",
                                          on_set=lambda v: self._set_pose("partner", v))),
            "response": self._pose(declare(self, "response_pose", [0.0, -0.9, 0.0],
                                           "where the predicted response is drawn: x, y (m), yaw (rad)",
                                           on_set=lambda v: self._set_pose("response", v))),
        }
        declare_attribute(self, "scale", 1.0, "skeleton scale (1: a 1.75 m adult)",
                          min_value=0.01, max_value=10.0)
        install_validation(self)
        self.published = 0
        self.pub = self.create_publisher(MarkerArray, out, 10)
        self.sub_obs = self.create_subscription(AgentPosture, obs, self.on_observed, 10)
        self.sub_resp = self.create_subscription(InteractionResponse, resp, self.on_response, 10)
        self.get_logger().info(f"skeleton markers of {self.sub_obs.topic_name} and "
                               f"{self.sub_resp.topic_name} -> {self.pub.topic_name} in frame "
                               f"{self.frame_id!r}")

    @staticmethod
    def _pose(value):
        v = [float(x) for x in value]
        if len(v) != 3 or not all(math.isfinite(x) for x in v):
            raise ValueError(f"a pose is [x, y, yaw] (3 finite numbers), got {list(value)!r}")
        return v

    def _set_pose(self, which, value):
        self.poses[which] = self._pose(value)

    def _set_frame_id(self, value):
        if not value:
            raise ValueError("frame_id must name a frame")
        self.frame_id = value

    def _angles(self, names, values, what):
        if list(names) == list(sk.ANGLE_NAMES):
            a = np.asarray(values, dtype=np.float64)
        else:
            pos = {n: i for i, n in enumerate(names)}
            missing = [n for n in sk.ANGLE_NAMES if n not in pos]
            if missing or len(values) != len(names):
                self.get_logger().warning(f"{what}: not a canonical skeleton (missing {missing[:3]})",
                                          throttle_duration_sec=5.0)
                return None
            a = np.asarray(values, dtype=np.float64)[[pos[n] for n in sk.ANGLE_NAMES]]
        if a.shape != (len(sk.ANGLE_NAMES),) or not np.all(np.isfinite(a)):
            self.get_logger().warning(f"{what}: non-finite or mis-sized angles", throttle_duration_sec=5.0)
            return None
        return a

    def on_observed(self, msg: AgentPosture):
        if msg.tracking_state == AgentPosture.TRACKING_NOT_TRACKED:
            self.publish("partner", None)
            return
        a = self._angles(msg.joint_names, msg.angles, self.sub_obs.topic_name)
        if a is not None:
            self.publish("partner", a)

    def on_response(self, msg: InteractionResponse):
        a = self._angles(msg.joint_names, msg.positions, self.sub_resp.topic_name)
        if a is not None:
            self.publish("response", a)

    def publish(self, which, angles):
        stamp = self.get_clock().now().to_msg()
        arr = MarkerArray()
        for k, kind in enumerate((Marker.LINE_LIST, Marker.SPHERE_LIST)):
            m = Marker()
            m.header.stamp = stamp
            m.header.frame_id = self.frame_id
            m.ns, m.id, m.type = which, k, kind
            if angles is None:
                m.action = Marker.DELETE
            else:
                p = skeleton_points(angles, self.poses[which], self.scale)
                m.action = Marker.ADD
                m.pose.orientation.w = 1.0
                pts = p[np.array(_BONES).ravel()] if kind == Marker.LINE_LIST else p
                m.points = [Point(x=x, y=y, z=z) for x, y, z in pts.tolist()]
                size = 0.03 * self.scale if kind == Marker.LINE_LIST else 0.06 * self.scale
                m.scale.x = m.scale.y = m.scale.z = size
                m.color = ColorRGBA(r=_COLORS[which][0], g=_COLORS[which][1], b=_COLORS[which][2],
                                    a=_COLORS[which][3])
            arr.markers.append(m)
        self.pub.publish(arr)
        self.published += 1


def main(args=None):
    return run_node(InteractionMarkersNode, args)


if __name__ == "__main__":
    sys.exit(main())
