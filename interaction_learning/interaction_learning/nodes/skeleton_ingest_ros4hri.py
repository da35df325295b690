"""skeleton_ingest's ROS4HRI input (a mixin of
:class:`~interaction_learning.nodes.skeleton_ingest.SkeletonIngestNode`; its parameters are
documented there): the tracked bodies, the persons' body ids and engagement, the bodies' link
frames from /tf and /tf_static, mapped by :mod:`interaction_learning.ros4hri`."""
from __future__ import annotations

import numpy as np


from interaction_ros import topics
from interaction_ros.stamps import stamp_to_ns
from interaction_ros.node import declare, warn_throttled


class Ros4hriInput:
    """skeleton_ingest's input_type ros4hri."""

    def _declare_ros4hri(self):
        """input_type ros4hri: the message packages (one clear line when missing) and the frame
        the bodies are read in."""
        from .tf_listener import tf_message_type
        try:
            from hri_msgs.msg import IdsList  # noqa: F401
        except ImportError:
            raise ValueError("input_type ros4hri needs the hri_msgs package, which is not "
                             "installed here (ROS4HRI's messages: apt ros-$ROS_DISTRO-hri-msgs, "
                             "or source $ROS2_TOOLS_SETUP, built from ../shared/ros2_tools)") from None
        try:
            tf_message_type()
        except ValueError:
            raise ValueError("input_type ros4hri reads the bodies from /tf and needs the tf2_msgs "
                             "package, which is not installed here (a standard ROS 2 install has "
                             "it; in this venv source $ROS2_TOOLS_SETUP)") from None
        self.reference_frame = declare(self, "reference_frame", topics.ROBOT_FRAME, "the tf frame the "
                                       "bodies' joints are read in (z up, x the robot's forward "
                                       "direction: the robot's torso or base frame)",
                                       read_only=True)
        self._followed_frame = self.reference_frame

    def _start_ros4hri(self):
        """Subscriptions of input_type ros4hri: the tracked bodies (reliable, volatile, depth 1,
        as the detectors publish), /tf and /tf_static, and the persons (body id, engagement)."""
        from hri_msgs.msg import IdsList
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from .tf_listener import TfListener
        from .. import ros4hri
        if self.tf is None:           # one listener for the bodies and the partner_frame lookup
            self.hri_tf = TfListener(self, on_update=self.on_tf)
        else:
            self.hri_tf = self.tf
            self.hri_tf.on_update = self.on_tf
        self._bodies_msg = None                  # the last tracked ids
        self._hri_stamp = None                   # stamp of the last body frames ingested
        self._persons = {}                       # person id -> [subscriptions, body id, engagement]
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.sub = self.create_subscription(IdsList, self.input_topic, self.on_tracked, qos)
        self.persons_sub = self.create_subscription(IdsList, ros4hri.TRACKED_PERSONS,
                                                    self.on_persons, qos)

    def on_persons(self, msg):
        """/humans/persons/tracked: subscribe each new person's body_id (transient local) and
        engagement_status; forget the persons no longer tracked."""
        from hri_msgs.msg import EngagementLevel
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String
        from .. import ros4hri
        ids, problems = ros4hri.parse_ids(msg.ids, self.policy.max_bodies)
        if problems:
            warn_throttled(self, "persons", self.warn_period, f"{self.persons_sub.topic_name}: "
                           f"{'; '.join(problems[:3])}")
        for pid in [p for p in self._persons if p not in ids]:
            for sub in self._persons.pop(pid)[0]:
                self.destroy_subscription(sub)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        for pid in ids:
            if pid in self._persons:
                continue
            entry = [[], "", 0]

            def on_body(m, e=entry):
                e[1] = m.data

            def on_engagement(m, e=entry):
                e[2] = int(m.level)
            entry[0] = [self.create_subscription(String, ros4hri.person_topic(pid, "body_id"),
                                                 on_body, latched),
                        self.create_subscription(EngagementLevel, ros4hri.person_topic(
                            pid, "engagement_status"), on_engagement, 10)]
            self._persons[pid] = entry

    def _body_position(self, body_id, at_ns):
        """body_<id>'s origin in the reference frame, or (None, why)."""
        import numpy as np
        from ..tf_tree import TfLookupError
        from .. import ros4hri
        try:
            T = self.hri_tf.tree.lookup(self.reference_frame, ros4hri.body_frame_of(body_id),
                                        at_ns, self.tf_max_age)
        except TfLookupError as exc:
            return None, str(exc)
        return (T.t, None) if np.all(np.isfinite(T.t)) else (None, "non-finite position")

    def on_tracked(self, msg):
        """/humans/bodies/tracked: the partner policy over the tracked bodies' positions."""
        from .. import ros4hri
        self.received += 1
        ids, problems = ros4hri.parse_ids(msg.ids, 10 * self.policy.max_bodies)
        at = stamp_to_ns(msg.header.stamp) or self.get_clock().now().nanoseconds
        bodies, missing = {}, []
        for b in ids:
            bodies[b], why = self._body_position(b, at)
            if why:
                missing.append(f"{b}: {why}")
        if problems or missing:
            warn_throttled(self, "bodies", self.warn_period, f"{self.input_topic}: "
                           f"{'; '.join((problems + missing)[:3])}"
                           + (f" (+{len(problems) + len(missing) - 3} more)"
                              if len(problems) + len(missing) > 3 else ""))
        persons = {e[1]: pid for pid, e in self._persons.items() if e[1]}
        engagement = {pid: e[2] for pid, e in self._persons.items()}
        self._followed_body = self._choose(bodies, persons, engagement, in_robot_frame=True)
        if self._followed_body is not None:     # its frames may have arrived before the ids
            self._ingest_body(self._followed_body)

    def on_tf(self, msg, static):
        """A /tf message with the followed body's frames: ingest its joints once every dynamic
        frame of the body is at least as new as the newest (the detector's body_<id> and the
        link frames may arrive in separate messages)."""
        body = getattr(self, "_followed_body", None)
        if body is None or static:
            return
        suffix = f"_{body}"
        if not any(ts.child_frame_id.endswith(suffix) for ts in msg.transforms):
            return
        self._ingest_body(body)

    def _ingest_body(self, body):
        import numpy as np
        from ..tf_tree import TfLookupError
        from .. import ros4hri
        tree = self.hri_tf.tree
        frames = [ros4hri.frame_of(link, body) for link in self._links]
        stamps = [tree.edges[f][2] for f in frames if f in tree.edges and not tree.edges[f][3]]
        if not stamps:
            return
        stamp = min(stamps)
        if self._hri_stamp is not None and stamp <= self._hri_stamp:
            return                    # this image's frames are not complete yet, or done
        P = np.full((len(frames), 3), np.nan)
        conf = np.zeros(len(frames))
        bad = []
        for k, f in enumerate(frames):
            try:
                P[k] = tree.lookup(self.reference_frame, f, stamp, self.tf_max_age).t
                conf[k] = 1.0
            except TfLookupError as exc:
                bad.append(str(exc))
        if bad:
            warn_throttled(self, "links", self.warn_period, f"body {body}: {len(bad)} of "
                           f"{len(frames)} link frames missing or stale (held at their last "
                           f"position): {bad[0]}")
        self._hri_stamp = stamp
        self._ingest(self.positions.joint_names, P, conf, stamp, self.reference_frame)
