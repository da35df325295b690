"""/tf and /tf_static into a :class:`~interaction_learning.tf_tree.TfTree` (tf2_ros is not in the
venv; tf2_msgs is, where a standard ROS 2 install or ../shared/ros2_tools provides it).

A node creates a :class:`TfListener` only when a parameter asks for a tf lookup, so its wait
set stays small otherwise (test_nodes_perf). /tf_static is subscribed reliable + transient
local (the latched static transforms of robot_state_publisher, static_transform_publisher or
nao_sim arrive even when published before the node started), /tf reliable, volatile.
"""
from __future__ import annotations

from interaction_ros.topics import TF, TF_STATIC, qos
from interaction_ros.stamps import stamp_to_ns
from ..tf_tree import TfTree, Transform

__all__ = ["TfListener", "tf_message_type"]


def tf_message_type():
    """tf2_msgs/TFMessage, or a ValueError naming the package (a clear start-up error)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        raise ValueError("a /tf lookup needs the tf2_msgs package, which is not installed here "
                         "(a standard ROS 2 install has it; in this venv source "
                         "$ROS2_TOOLS_SETUP, built from ../shared/ros2_tools); or leave "
                         "partner_frame empty and give the static partner_to_robot") from None
    return TFMessage


class TfListener:
    """Feeds ``tree`` from ``node``'s subscriptions to tf and tf_static (relative names: /tf and
    /tf_static in the root namespace). A malformed transform is skipped (counted in ``bad``).
    ``on_update(msg, static)``: called after each message's transforms are in the tree (a
    consumer that reads frames as they arrive)."""

    def __init__(self, node, tree: TfTree | None = None, on_update=None):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        TFMessage = tf_message_type()
        self.tree = tree if tree is not None else TfTree()
        self.bad = 0
        self.node = node
        self.on_update = on_update
        static_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                history=HistoryPolicy.KEEP_LAST,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.subs = [node.create_subscription(TFMessage, TF, self.on_tf, qos("reliable", 100)),
                     node.create_subscription(TFMessage, TF_STATIC, self.on_tf_static, static_qos)]

    def on_tf(self, msg) -> None:
        self._add(msg, False)

    def on_tf_static(self, msg) -> None:
        self._add(msg, True)

    def _add(self, msg, static):
        for ts in msg.transforms:
            tr, q = ts.transform.translation, ts.transform.rotation
            try:
                T = Transform.from_xyz_quat((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w),
                                            f"tf {ts.header.frame_id} -> {ts.child_frame_id}")
                self.tree.set(ts.header.frame_id, ts.child_frame_id, T,
                              stamp_to_ns(ts.header.stamp), static)
            except ValueError as exc:
                self.bad += 1
                self.node.get_logger().warning(f"skipped a transform: {exc}",
                                               throttle_duration_sec=5.0)
        if self.on_update is not None:
            self.on_update(msg, static)

    def destroy(self) -> None:
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.subs = []
