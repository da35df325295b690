"""retarget: predicted human posture in, NAO joint commands out (IK correspondence).

usage: ros2 run nao_retarget retarget [--ros-args -p name:=value ...]

Subscribes  input_topic    (interaction_msgs/InteractionResponse, default interaction/response)
Publishes   output_topic   (sensor_msgs/JointState with NAO joint names, default nao/joint_commands)
            trajectory_topic (trajectory_msgs/JointTrajectory, default nao/joint_trajectory, if
                             publish_trajectory)
            markers_topic  (visualization_msgs/MarkerArray of IK targets and reached frames in
                             frame_id, default nao/retarget_markers, if publish_markers)
            robot_description (std_msgs/String, transient local: the NAO URDF, the file installed
                             as share/nao_retarget/urdf/nao.urdf)
Parameters  balance (true: the free-standing robot's balance IK, feet planted and the CoM com_margin
            inside the support polygon, nao_retarget.balance; false: the fixed-torso IK),
            com_margin (m): both read-only; hand_weight, foot_weight (with balance: a lifted foot's;
            planted feet are constraints), head_weight,
            orientation_weight, arm_scale / leg_scale / head_scale (0 = automatic, segment-wise),
            lead (s: head and arm commands ahead by velocity x lead, against servo lag; 0 = off),
            max_iterations, damping, velocity_scale (fraction of NAO's velocity limits),
            acceleration_time (s from rest to that velocity; 0 = none), timeout (s without
            responses before going to rest), rest_rate (Hz), publish_trajectory,
            publish_markers, frame_id: all take effect when set at run time; read-only: the
            *_topic names (remap the topics instead)
Topic names are relative: they resolve in the node's namespace (`-r __ns:=/robot1`).

Contact: with contact_radius (the override radius, m) > 0 the partner's skeleton
(interaction_msgs/Skeleton3D on partner_topic, default human/skeleton), brought into NAO's torso frame by the static
transform partner_to_robot [x y z qx qy qz qw] or, with partner_frame set, by the tf tree
(/tf and /tf_static: partner_frame -> robot_frame, default torso; an edge older than
tf_max_age s drops the partner frame; needs tf2_msgs), pulls the right-hand target onto the partner's
hand (partner_hand, default the right hand) while the response's own hand target is near it
(contact_source geometric, the default) or by the contact model's p(contact) (contact_source
model: interaction_msgs/ContactPhase on contact_topic, default interaction/contact, from
interaction_inference) (nao_retarget.contact_target); the balance constraints stay hard.
With contact_source model each response is answered with the phase of its own frame (same
stamp): inference publishes the phase first, but the two topics may be taken in either order,
so once the phases follow the responses a response whose phase has not arrived yet waits for
it (at most PHASE_WAIT s, or until the next response) instead of taking the previous frame's.

interface (read-only): ``sim`` (default) publishes the JointState commands above (nao_sim reads
them); ``naoqi`` speaks NAO's own driver, naoqi_driver2 (doc/real_nao.md):
  Publishes   joint_angles_topic (naoqi_bridge_msgs/JointAnglesWithSpeed, default joint_angles;
                             no JointState commands): absolute angles (relative = 0) of the NAO
                             joints commanded, inside the URDF limits; per command up to 4
                             messages, the joints grouped by the speed fraction each needs, the
                             speed of each = the largest (safety-filtered velocity / velocity
                             limit) in it, at most velocity_scale (nao_retarget.naoqi.speed_groups)
  Subscribes  robot_state_topic (sensor_msgs/JointState, default joint_states: the robot's
                             measured angles, sensor-data QoS)
              diagnostics_topic (diagnostic_msgs/DiagnosticArray, default /diagnostics: the
                             driver's per-joint Temperature / Stiffness)
  Parameters  state_timeout (s, 0.5), resync_bound (rad, 1.0), lag_warning (rad, 0.2),
              hot_temperature (deg C, 68), min_stiffness (0.5): all take effect at run time.
  * No command before the first joint_states: the safety filter starts from the measured
    posture, and again when the states resume after more than state_timeout (a reconnect); a
    joint measured more than resync_bound outside the range of its last 5 commands (moved by
    hand, blocked) restarts from its measured angle, alone.
  * joint_states older than state_timeout: no commands at all (warning, throttled).
  * The robot lagging its commands by more than lag_warning: a throttled warning.
  * A joint the diagnostics report hot (level WARN or worse, or Temperature >=
    hot_temperature) or not stiff (Stiffness < min_stiffness) is no longer commanded (left out
    of the messages; ALMotion holds it); its safety-filter state follows its measured angle, so
    when it is healthy again it resumes from where it is. HipYawPitch is one motor: L and R
    drop out together.
  naoqi_bridge_msgs must be installed (a start-up error names it otherwise).

A response in position features (joint names "<joint>.x|y|z", metres in the controlled person's
body frame) is retargeted from the predicted positions directly (nao_retarget.position_targets).

Every command is clamped to NAO's joint limits, velocity and acceleration limited over the
elapsed wall-clock (steady) time between commands whatever the stamps say, and finite; RHipYawPitch
always equals LHipYawPitch. Bad input (NaN, wrong joint names, mismatched lengths) is dropped
with a throttled warning. No responses for `timeout` seconds: the robot moves smoothly to rest.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import Point
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from interaction_learning import skeleton as sk
from interaction_learning.contract import MODEL_RATE_HZ, NameIndex
from interaction_msgs.msg import InteractionResponse
from interaction_ros import topics
from interaction_ros.node import (LeanNode, declare, declare_attribute, declare_topic,
                                  install_validation, plain, run_node)
from interaction_ros.stamps import duration_msg, ns_to_seconds, stamp_to_ns

from .. import nao_model as nm
from ..balance import BalanceIK, pelvis_rotation
from ..correspondence import HumanToNao
from ..ik import NaoIK
from ..lead import VelocityLead
from ..position_targets import PositionsToNao, joint_names_of_values
from ..safety import SafetyFilter
from .retarget_contact import PHASE_WAIT, ContactOverride
from .retarget_naoqi import NaoqiInterface

INTERFACES = ("sim", "naoqi")

# Recent per-frame IK figures kept for diagnostics and tests (a ring: a node never grows).
STATS_FRAMES = 1000


class RetargetNode(NaoqiInterface, ContactOverride, LeanNode):
    """retarget node (see module docstring): the IK core here, the naoqi_driver2 interface
    (:mod:`.retarget_naoqi`) and the contact override (:mod:`.retarget_contact`) mixed in."""

    node_name = "retarget"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        self.interface = declare(self, "interface", "sim", "robot interface: sim (JointState "
                                 "commands) or naoqi (naoqi_driver2: JointAnglesWithSpeed, the "
                                 "robot's joint_states and diagnostics)", choices=INTERFACES,
                                 read_only=True)
        inp = declare_topic(self, "input_topic", topics.RESPONSE, "InteractionResponse input")
        out = declare_topic(self, "output_topic", topics.NAO_JOINT_COMMANDS, "NAO JointState commands")
        self._traj_topic = declare_topic(self, "trajectory_topic", topics.NAO_JOINT_TRAJECTORY,
                                         "JointTrajectory output")
        self._markers_topic = declare_topic(self, "markers_topic", topics.NAO_RETARGET_MARKERS,
                                            "MarkerArray output")
        # IK, correspondence and safety settings: a run-time change rebuilds the part it belongs to.
        cfg = {}
        for k, d in (("hand", 1.0), ("foot", 1.0), ("head", 0.2)):
            cfg[f"{k}_weight"] = declare(self, f"{k}_weight", d, f"IK weight of the {k} position targets",
                                         min_value=0.0, max_value=100.0,
                                         on_set=lambda v, n=f"{k}_weight": self._configure(**{n: v}))
        cfg["orientation_weight"] = declare(
            self, "orientation_weight", 0.05, "IK weight of feet and head orientations",
            min_value=0.0, max_value=100.0, on_set=lambda v: self._configure(orientation_weight=v))
        for k in ("arm", "leg", "head"):
            cfg[f"{k}_scale"] = declare(self, f"{k}_scale", 0.0, f"{k} scaling human -> NAO (0: automatic)",
                                        min_value=0.0, max_value=10.0,
                                        on_set=lambda v, n=f"{k}_scale": self._configure(**{n: v}))
        cfg["max_iterations"] = declare(self, "max_iterations", 8, "IK iterations per frame (warm started)",
                                        min_value=1, max_value=1000,
                                        on_set=lambda v: self._configure(max_iterations=v))
        cfg["damping"] = declare(self, "damping", 1e-4, "IK damping lambda", min_value=0.0, max_value=10.0,
                                 on_set=lambda v: self._configure(damping=v))
        cfg["velocity_scale"] = declare(self, "velocity_scale", 0.5, "fraction of NAO's joint velocity limits",
                                        min_value=0.01, max_value=1.0,
                                        on_set=lambda v: self._configure(velocity_scale=v))
        cfg["acceleration_time"] = declare(self, "acceleration_time", 0.1, "seconds from rest to the "
                                           "velocity limit (sets the acceleration limit; 0: none)",
                                           min_value=0.0, max_value=10.0,
                                           on_set=lambda v: self._configure(acceleration_time=v))
        self.lead = VelocityLead(declare(
            self, "lead", 0.0, "s: the head and arm commands lead the IK posture by its velocity "
            "times this, against the servos' tracking lag (0: off; legs never; nao_retarget.lead)",
            min_value=0.0, max_value=1.0, on_set=self._set_lead))
        declare_attribute(self, "timeout", 1.0, "seconds without responses before going to rest",
                          min_value=0.05, max_value=3600.0)
        rest_rate = declare(self, "rest_rate", 20.0, "command rate while moving to rest, Hz",
                            min_value=1.0, max_value=1000.0, on_set=self._set_rest_rate)
        self.publish_trajectory = declare(self, "publish_trajectory", False, "also publish JointTrajectory",
                                          on_set=self._set_publish_trajectory)
        self.publish_markers = declare(self, "publish_markers", False, "publish MarkerArray of targets",
                                       on_set=self._set_publish_markers)
        self.frame_id = declare(self, "frame_id", "torso", "frame of the markers (a URDF link)",
                                on_set=self._set_frame_id)
        self.balance = declare(self, "balance", True, "balance IK for a free-standing NAO (false: "
                               "fixed-torso IK)", read_only=True)
        self.com_margin = declare(self, "com_margin", 0.02, "CoM margin inside the support polygon, m",
                                  min_value=0.0, max_value=0.05, read_only=True)
        self._declare_contact()
        if self.interface == "naoqi":
            self._declare_naoqi()
        install_validation(self)
        self._cfg = {}
        self.q = None
        self._resting = True
        self.support_margins = deque(maxlen=STATS_FRAMES)     # m, per frame (balance IK)
        self._configure(**cfg)
        self._name_index = NameIndex(sk.ANGLE_NAMES, what="response")
        self._last_stamp = None
        self._last_dt = 1.0 / MODEL_RATE_HZ    # until two responses give the real period
        self._last_rx = None         # time.monotonic() of the last response
        self.dropped = 0
        self.commands = 0
        self.ik_times = deque(maxlen=STATS_FRAMES)
        self.residuals = {}          # target -> recent IK position residuals (m), per frame (rings)
        if self.interface == "naoqi":
            self._start_naoqi()
            self.pub = self.pub_angles
        else:
            self.pub = self.create_publisher(JointState, out, 10)
        self.pub_traj = self.pub_markers = None
        self._set_publish_trajectory(self.publish_trajectory)
        self._set_publish_markers(self.publish_markers)
        # The robot model's owner publishes it, latched, for RViz / Foxglove (robot_state_publisher's
        # topic and QoS).
        self.pub_description = self.create_publisher(
            String, topics.ROBOT_DESCRIPTION,
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE))
        self.pub_description.publish(String(data=nm.urdf()))
        self.sub = self.create_subscription(InteractionResponse, inp, self.on_response, 10)
        # The partner's skeleton only while contact is on: no idle waitable in the wait set.
        self.sub_partner = None
        self._set_override_radius(self.contact.override_radius_m)
        self.timer = None
        self._set_rest_rate(rest_rate)
        self.get_logger().info(f"retargeting {self.sub.topic_name} -> {self.pub.topic_name} "
                               f"(scales {plain(self.mapping.scales)}); URDF on "
                               f"{self.pub_description.topic_name}")

    def _configure(self, **change):
        """(Re)build the IK, the correspondence and the safety filter from the settings; the
        safety filter keeps the current posture, so a change never makes the robot jump."""
        cfg = {**self._cfg, **change}
        ik = NaoIK(weights={"left_hand": cfg["hand_weight"], "right_hand": cfg["hand_weight"],
                            "left_foot": cfg["foot_weight"], "right_foot": cfg["foot_weight"],
                            "head": cfg["head_weight"]},
                   orientation_weights={t: cfg["orientation_weight"] for t in ("left_foot", "right_foot", "head")},
                   damping=cfg["damping"], max_iterations=cfg["max_iterations"])
        mapping = HumanToNao(scales={k: cfg[f"{k}_scale"] for k in ("arm", "leg", "head")
                                     if cfg[f"{k}_scale"] > 0})
        safety = SafetyFilter(velocity_scale=cfg["velocity_scale"],
                              acceleration_time=cfg["acceleration_time"])
        # Balance IK: planted feet are constraints, so foot_weight is the lifted foot's weight.
        balance_ik = BalanceIK(com_margin=self.com_margin, velocity_scale=cfg["velocity_scale"],
                               damping=cfg["damping"], max_iterations=cfg["max_iterations"],
                               weights={"hand": cfg["hand_weight"], "head": cfg["head_weight"],
                                        "swing_foot": cfg["foot_weight"],
                                        "head_orientation": cfg["orientation_weight"]}) \
            if self.balance else None
        if self.q is None:
            self.q = safety.rest.copy()
        safety.reset(self.q)
        self._cfg, self.ik, self.mapping, self.safety = cfg, ik, mapping, safety
        self.balance_ik = balance_ik
        self._fixed = {k for k in ("arm", "leg", "head") if cfg[f"{k}_scale"] > 0}
        self._positions = None       # (value names, PositionsToNao) of position responses
        self._resting = True       # the (new) balance IK starts from where the robot stands

    def _set_lead(self, value):
        self.lead = VelocityLead(value)        # ValueError refuses the change

    def _set_rest_rate(self, rate):
        if self.timer is not None:
            self.destroy_timer(self.timer)
        self._rest_dt = 1.0 / rate
        self.timer = self.create_timer(self._rest_dt, self.check_timeout)

    def _optional_publisher(self, pub, on, msg_type, topic):
        """``pub`` created when switched on, destroyed when switched off; returns the new one."""
        if on and pub is None:
            return self.create_publisher(msg_type, topic, 10)
        if not on and pub is not None:
            self.destroy_publisher(pub)
            return None
        return pub

    def _set_publish_trajectory(self, on):
        self.pub_traj = self._optional_publisher(self.pub_traj, on, JointTrajectory, self._traj_topic)
        self.publish_trajectory = on

    def _set_publish_markers(self, on):
        self.pub_markers = self._optional_publisher(self.pub_markers, on, MarkerArray, self._markers_topic)
        self.publish_markers = on

    def _set_frame_id(self, value):
        if not value:
            raise ValueError("frame_id must name a frame")
        self.frame_id = value

    def _targets_of(self, msg):
        """(IK targets, pelvis tilt or None) of a response in angles or in position features
        ("<joint>.x|y|z": targets straight from the predicted positions, position_targets)."""
        names = list(msg.joint_names)
        if len(msg.positions) != len(names):
            raise ValueError(f"{len(names)} joint names but {len(msg.positions)} positions")
        v = np.asarray(msg.positions, dtype=np.float64)
        if not np.all(np.isfinite(v)):
            raise ValueError("positions contain NaN or inf")
        if names and names[0].endswith(".x"):
            if self._positions is None or self._positions[0] != names:
                joints = joint_names_of_values(names)
                if joints is None:
                    raise ValueError(f"joint names {names[:3]}... are neither canonical angles "
                                     f"nor position features <joint>.x|y|z")
                self._positions = (names, PositionsToNao(
                    joints, {k: v for k, v in self.mapping.scales.items() if k in self._fixed}))
            return self._positions[1].targets(v), None
        a = v[self._name_index.index(names)]
        return self.mapping.targets(a), pelvis_rotation(a)

    def _respond(self, msg: InteractionResponse):
        if not self._robot_ready(time.monotonic()):
            return
        try:
            targets, rotation = self._targets_of(msg)
            targets = self.contact.apply(targets, time.monotonic())
        except ValueError as exc:
            self.dropped += 1
            self.get_logger().warning(f"dropped response: {exc}", throttle_duration_sec=2.0)
            return
        # The stamps give the stream's period (the IK step, the trajectory point's time_from_start)
        # and nothing else: the safety limits count the elapsed wall-clock time, whatever they say.
        stamp = stamp_to_ns(msg.header.stamp)
        if self._last_stamp is not None and stamp > self._last_stamp:
            self._last_dt = ns_to_seconds(stamp - self._last_stamp)
        dt = self._last_dt
        t0 = time.perf_counter()
        if self.balance_ik is not None:
            if self._resting:         # standing where the last commands left the robot
                self.balance_ik.reset(self.q)
            result = self.balance_ik.step(targets, dt, rotation)
            self.support_margins.append(result.support_margin)
        else:
            result = self.ik.solve(targets, self.q)
        if self._resting:
            self.lead.reset()         # no velocity from where the robot stood
        self._resting = False
        self.ik_times.append(time.perf_counter() - t0)
        for k, v in result.position_residuals.items():
            self.residuals.setdefault(k, deque(maxlen=STATS_FRAMES)).append(v)
        self._last_stamp = stamp
        self._last_rx = time.monotonic()
        self._prev_q = self.q
        self.q = self.safety(self.lead(result.q, dt), self._last_rx)
        self.publish(msg.header, self._last_dt, targets if self.publish_markers else None)

    def check_timeout(self):
        now = time.monotonic()
        if self._held is not None and now - self._held[1] > PHASE_WAIT:
            self._release()
        if self._last_rx is not None and now - self._last_rx <= self.timeout:
            return
        if not self._robot_ready(now):
            return
        if np.allclose(self.q, self.safety.rest, atol=1e-6) and self.commands > 0:
            return   # at rest: no need to repeat
        self._prev_q = self.q
        self.q = self.safety.towards_rest(now)
        self._last_stamp = None
        self._resting = True
        header = JointState().header
        header.stamp = self.get_clock().now().to_msg()
        self.publish(header, self._rest_dt, None)

    def publish(self, header, dt, targets):
        if self.interface == "naoqi":
            self._publish_angles(header)
        else:
            self._publish_state(header)
        if self.pub_traj is not None:
            tr = JointTrajectory()
            tr.header.stamp, tr.header.frame_id = header.stamp, header.frame_id
            tr.joint_names = nm.JOINT_NAMES
            tr.points = [JointTrajectoryPoint(positions=self.q.tolist(), time_from_start=duration_msg(dt))]
            self.pub_traj.publish(tr)
        if self.pub_markers is not None and targets is not None:
            self.pub_markers.publish(self._markers(header, targets))

    def _publish_state(self, header):
        js = JointState()
        js.header.stamp = header.stamp
        js.header.frame_id = header.frame_id
        js.name = nm.JOINT_NAMES
        js.position = self.q.tolist()
        self.pub.publish(js)
        self.commands += 1

    def _markers(self, header, targets):
        reached = self.ik.forward(self.q)      # torso frame, as the targets
        arr = MarkerArray()
        # Stamped with the node clock (sim time under use_sim_time), so a viewer can look the
        # frame up in /tf at that time; the message stamps carry the observation time.
        stamp = self.get_clock().now().to_msg()
        for i, (name, (pos, _)) in enumerate(targets.items()):
            for k, (p, rgba) in enumerate(((pos, (1.0, 0.3, 0.2, 0.9)), (reached[name][0], (0.2, 0.6, 1.0, 0.9)))):
                m = Marker()
                m.header.stamp = stamp
                m.header.frame_id = self.frame_id
                m.ns = "human_targets" if k == 0 else "nao_reached"
                m.id = i
                m.type = Marker.SPHERE
                m.action = Marker.ADD
                m.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = m.scale.z = 0.03
                m.color.r, m.color.g, m.color.b, m.color.a = rgba
                arr.markers.append(m)
        return arr


def main(args=None):
    return run_node(RetargetNode, args)


if __name__ == "__main__":
    sys.exit(main())
