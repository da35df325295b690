"""skeleton_ingest's choice of whom to answer among several people (a mixin of
:class:`~interaction_learning.nodes.skeleton_ingest.SkeletonIngestNode`; its parameters are
documented there): the partner policy's parameters, the choice per frame and the
FollowedPartner topic. The policy itself is :mod:`interaction_learning.partner_policy`."""
from __future__ import annotations

import numpy as np


from interaction_ros import topics
from interaction_ros.node import declare, declare_topic, warn_throttled


class PartnerChoice:
    """Whom skeleton_ingest answers."""

    def _declare_policy(self):
        """The partner policy's parameters (interaction_learning.partner_policy): whom to answer
        when several bodies are in view."""
        import math
        from rcl_interfaces.msg import ParameterDescriptor
        from ..partner_policy import MODES
        cfg = {"mode": declare(self, "body_selection", "nearest", "whom to answer among the "
                               "bodies in view: the nearest eligible, the nearest whose person is "
                               "ENGAGED (ros4hri), or body_id; kept with hysteresis",
                               choices=MODES, on_set=lambda v: self._set_policy(mode=v))}
        # body_id: the ROS4HRI id (a string) or an Azure Kinect body number; either typed
        self.declare_parameter("body_id", "", ParameterDescriptor(
            description="the partner's body id for body_selection=fixed ('' or -1: none)",
            dynamic_typing=True))
        self._param_rules["body_id"] = (None, None, None)
        self._param_appliers["body_id"] = lambda v: self._set_policy(fixed_id=_body_id(v))
        cfg["fixed_id"] = _body_id(self.get_parameter("body_id").value)
        # the zone in front of the robot: by default only where the input frame is the robot's
        # (ros4hri's reference_frame); a sensor's frame needs robot_position and robot_yaw first
        robots = self.input_type == "ros4hri"
        for name, default, lo, hi, what in (
                ("max_distance", 2.5 if robots else 0.0, 0.0, 100.0, "farthest eligible body, m "
                                                                     "(horizontal; 0: no limit)"),
                ("field_of_view", 120.0 if robots else 360.0, 1.0, 360.0, "full angle in front "
                                                                          "of the robot a body must "
                                                                          "be in, deg (360: all)"),
                ("hold_time", 0.5, 0.0, 60.0, "s a new body must be the best eligible one before "
                                              "it is followed"),
                ("keep_time", 0.5, 0.0, 60.0, "s the followed body is kept while not seen or out "
                                              "of range (occlusions)"),
                ("max_jump", 0.4, 0.0, 10.0, "m: a new id this near where the followed body was "
                                             "continues it; a followed id jumping further is "
                                             "not it (id swaps)"),
                ("occluded_keep_time", 2.0, 0.0, 60.0, "s the followed body is kept while another "
                                                       "body stands between it and the robot"),
                ("occlusion_width", 0.4, 0.0, 5.0, "m from the line of sight within which a "
                                                   "nearer body hides the followed one")):
            cfg[name] = declare(self, name, default, what, min_value=lo, max_value=hi,
                                on_set=lambda v, n=name: self._set_policy(**{n: v}))
        cfg["max_bodies"] = declare(self, "max_bodies", 10, "bodies considered at once (the "
                                    "nearest); more are ignored with a warning", min_value=1,
                                    max_value=100, on_set=lambda v: self._set_policy(max_bodies=v))
        cfg["robot_yaw"] = declare(self, "robot_yaw", 0.0, "the robot's forward direction in the "
                                   "z-up input frame, rad about z (ros4hri: the reference frame's "
                                   "x is forward, 0)", min_value=-math.pi, max_value=math.pi,
                                   on_set=lambda v: self._set_policy(robot_yaw=v))
        self.followed_topic = declare_topic(self, "followed_topic", topics.FOLLOWED_PARTNER,
                                            "interaction_msgs/FollowedPartner: whom the robot "
                                            "answers and why")
        self._policy_cfg = {}
        self.policy = None
        self._set_policy(**cfg)

    def _set_policy(self, **change):
        """(Re)build the partner policy; the followed body and the candidates' history carry
        over, so a parameter change alone never switches the partner."""
        import math
        from ..partner_policy import PartnerPolicy
        cfg = {**self._policy_cfg, **change}
        if cfg["mode"] == "engaged" and self.input_type != "ros4hri":
            raise ValueError("body_selection engaged needs input_type ros4hri (the persons' "
                             "engagement on /humans/persons)")
        new = PartnerPolicy(cfg["mode"], cfg["fixed_id"], cfg["max_distance"],
                            math.radians(cfg["field_of_view"]), cfg["hold_time"], cfg["keep_time"],
                            cfg["max_jump"], cfg["max_bodies"], cfg["occluded_keep_time"],
                            cfg["occlusion_width"])
        if self.policy is not None:
            new.__dict__.update({k: v for k, v in self.policy.__dict__.items()
                                 if k in ("current", "_last_seen", "_last_pos", "_since", "_prev")})
        self.policy, self._policy_cfg = new, cfg

    def _policy_positions(self, points):
        """Body reference points (N, 3) of the input frame -> the robot's frame (x forward)."""
        from ..partner_policy import robot_frame_points
        R, robot = self._to_robot
        return robot_frame_points(points @ R.T, robot, self._policy_cfg["robot_yaw"])

    def _choose(self, bodies: dict, persons=None, engagement=None, in_robot_frame=False):
        """One policy update with {id: reference point in the input frame or None}: the
        followed body id (or None). A partner change restarts the models' filters: the ingest's
        state and, through one NOT_TRACKED posture, interaction_inference's."""
        import numpy as np
        ids = list(bodies)
        pts = np.array([bodies[b] if bodies[b] is not None else (np.nan,) * 3 for b in ids],
                       dtype=np.float64).reshape(-1, 3)
        robot = pts if in_robot_frame else self._policy_positions(pts)
        now = self.get_clock().now()
        d = self.policy.update(now.nanoseconds * 1e-9,
                               {b: (None if not np.all(np.isfinite(p)) else p)
                                for b, p in zip(ids, robot)}, persons, engagement)
        if len(bodies) > self.policy.max_bodies:
            warn_throttled(self, "bodies", self.warn_period, f"{len(bodies)} bodies at once: only "
                           f"the nearest {self.policy.max_bodies} are considered (max_bodies)")
        if d.changed:
            self.positions.reset()
            self._hri_stamp = None
            if self.tracking:
                self._publish_not_tracked("partner changed" if d.body else "partner left")
            self.get_logger().info(f"partner: {d.detail}")
        elif d.renamed:
            self.get_logger().info(f"partner: {d.detail}")
        if d.key() != self._followed_key or d.changed:
            self._followed_key = d.key()
            self._publish_followed(d, now)
        return d.body

    def _publish_followed(self, d, now):
        from interaction_msgs.msg import FollowedPartner
        msg = FollowedPartner()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = self._followed_frame
        msg.body_id = d.body or ""
        msg.person_id = d.person or ""
        msg.reason = d.reason
        msg.detail = d.detail
        msg.partner_changed = bool(d.changed)
        msg.distance = float(d.distance)
        msg.candidates = list(d.candidates)
        self.followed_pub.publish(msg)


def _body_id(value) -> str:
    """A body_id parameter value as the policy's id: '' for none (-1, '')."""
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        raise ValueError(f"body_id must be a string or an integer, got {value!r}")
    if isinstance(value, int):
        if value < -1:
            raise ValueError(f"body_id must be >= -1, got {value}")
        return "" if value == -1 else str(value)
    return value.strip()
