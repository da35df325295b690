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

Contact (issue 20): with contact_radius > 0 the partner's skeleton (interaction_msgs/Skeleton3D
on partner_topic, default human/skeleton), brought into NAO's torso frame by the static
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

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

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

from interaction_learning import contract as rt
from interaction_learning import skeleton as sk
from interaction_learning.nodes.common import (LeanNode, declare, declare_attribute, declare_topic,
                                              install_validation, plain, run_node)
from interaction_msgs.msg import ContactPhase, InteractionResponse, Skeleton3D

from .. import nao_model as nm
from ..balance import BalanceIK, pelvis_rotation
from ..correspondence import HumanToNao
from ..ik import NaoIK
from ..contact_target import IDENTITY, PartnerContact
from ..lead import VelocityLead
from ..position_targets import PositionsToNao, joint_names_of_values
from ..safety import SafetyFilter
from .. import naoqi as nq

INTERFACES = ("sim", "naoqi")
# naoqi: the measured posture is compared with the range of this many recent commands (the
# robot follows with a delay of a few command periods: that is lag, not a push).
RECENT_COMMANDS = 5
# contact_source model: longest wait of a response for its own frame's contact phase, s (the
# rest timer checks it; the phase is published just before the response, a few ms)
PHASE_WAIT = 0.03

# Recent per-frame IK figures kept for diagnostics and tests (a ring: a node never grows).
STATS_FRAMES = 1000


class RetargetNode(LeanNode):
    """retarget node (see module docstring)."""

    node_name = "retarget"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        self.interface = declare(self, "interface", "sim", "robot interface: sim (JointState "
                                 "commands) or naoqi (naoqi_driver2: JointAnglesWithSpeed, the "
                                 "robot's joint_states and diagnostics)", choices=INTERFACES,
                                 read_only=True)
        inp = declare_topic(self, "input_topic", rt.RESPONSE, "InteractionResponse input")
        out = declare_topic(self, "output_topic", rt.NAO_JOINT_COMMANDS, "NAO JointState commands")
        self._traj_topic = declare_topic(self, "trajectory_topic", rt.NAO_JOINT_TRAJECTORY,
                                         "JointTrajectory output")
        self._markers_topic = declare_topic(self, "markers_topic", rt.NAO_RETARGET_MARKERS,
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
        self.contact = PartnerContact(
            declare(self, "partner_to_robot", list(IDENTITY), "the partner skeleton's frame in "
                    "NAO's torso frame: [x y z qx qy qz qw] (static transform)",
                    on_set=lambda v: self.contact.set_transform(v)),
            declare(self, "contact_radius", 0.0, "m: the hand target meets the partner's hand "
                    "while within this of it (0: off)", min_value=0.0, max_value=1.0,
                    on_set=self._set_contact_radius),
            declare(self, "partner_hand", "", "the partner's hand joint (empty: the right hand)",
                    on_set=lambda v: (setattr(self.contact, "joint", v),
                                      setattr(self.contact, "_names", None))))
        partner_topic = declare_topic(self, "partner_topic", rt.HUMAN_SKELETON,
                                      "the partner's Skeleton3D (contact)")
        self.partner_frame = declare(self, "partner_frame", "", "the partner skeleton's tf "
                                     "frame: look its transform to robot_frame up on /tf and "
                                     "/tf_static (empty: the static partner_to_robot)",
                                     read_only=True)
        self.robot_frame = declare(self, "robot_frame", rt.ROBOT_FRAME, "the robot's tf frame "
                                   "of the contact targets (NAO's torso)", read_only=True)
        declare_attribute(self, "tf_max_age", 0.5, "a /tf transform older than this, s, than the "
                          "partner frame is stale: the partner frame is dropped",
                          min_value=0.0, max_value=3600.0)
        self.tf = None
        self.contact.set_source(declare(
            self, "contact_source", "geometric", "what sets the contact weight: geometric (the "
            "response's hand within contact_radius of the partner's) or model (the contact "
            "model's p(contact) on contact_topic)", choices=PartnerContact.SOURCES,
            on_set=self._set_contact_source))
        self._contact_topic = declare_topic(self, "contact_topic", rt.CONTACT_PHASE,
                                            "the ContactPhase input (contact_source model)")
        self.sub_phase = None
        self._phase_ns = None        # stamp of the last contact phase (its observation's)
        self._held = None            # (response, time.monotonic()) waiting for its phase
        if self.interface == "naoqi":
            self._declare_naoqi()
        install_validation(self)
        self._cfg = {}
        self.q = None
        self._resting = True
        self.support_margins = deque(maxlen=STATS_FRAMES)     # m, per frame (balance IK)
        self._configure(**cfg)
        self._name_index = rt.NameIndex(sk.ANGLE_NAMES, what="response")
        self._last_stamp = None
        self._last_dt = 1.0 / rt.MODEL_RATE_HZ    # until two responses give the real period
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
            String, rt.ROBOT_DESCRIPTION,
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE))
        self.pub_description.publish(String(data=nm.urdf()))
        self.sub = self.create_subscription(InteractionResponse, inp, self.on_response, 10)
        # The partner's skeleton only while contact is on: no idle waitable in the wait set.
        self._partner_topic, self.sub_partner = partner_topic, None
        self._set_contact_radius(self.contact.radius)
        self.timer = None
        self._set_rest_rate(rest_rate)
        self.get_logger().info(f"retargeting {self.sub.topic_name} -> {self.pub.topic_name} "
                               f"(scales {plain(self.mapping.scales)}); URDF on "
                               f"{self.pub_description.topic_name}")

    # -- naoqi_driver2 interface ------------------------------------------------------------------
    def _declare_naoqi(self):
        self._JointAngles = nq.joint_angles_type()
        self._angles_topic = declare_topic(self, "joint_angles_topic", rt.NAOQI_JOINT_ANGLES,
                                           "JointAnglesWithSpeed output (naoqi_driver2 input)")
        self._state_topic = declare_topic(self, "robot_state_topic", rt.NAOQI_JOINT_STATES,
                                          "the robot's measured JointState (naoqi_driver2 output)")
        self._diag_topic = declare_topic(self, "diagnostics_topic", rt.DIAGNOSTICS,
                                         "naoqi_driver2's DiagnosticArray (joint temperature, stiffness)")
        mp = {"timeout": declare(self, "state_timeout", 0.5, "seconds without joint_states before the "
                                 "commands stop", min_value=0.05, max_value=60.0,
                                 on_set=lambda v: self._set_measured(timeout=v)),
              "resync_bound": declare(self, "resync_bound", 1.0, "rad between a measured joint and its "
                                      "command beyond which the commands restart from the measured "
                                      "posture (robot moved by hand)", min_value=0.01, max_value=10.0,
                                      on_set=lambda v: self._set_measured(resync_bound=v)),
              "lag_bound": declare(self, "lag_warning", 0.2, "rad of lag behind the commands worth a "
                                   "warning", min_value=0.005, max_value=10.0,
                                   on_set=lambda v: self._set_measured(lag_bound=v))}
        declare_attribute(self, "hot_temperature", nq.HOT_TEMPERATURE, "deg C from which a joint is "
                          "no longer commanded", min_value=0.0, max_value=200.0)
        declare_attribute(self, "min_stiffness", nq.MIN_STIFFNESS, "stiffness under which a joint is "
                          "no longer commanded", min_value=0.0, max_value=1.0)
        self.measured = nq.MeasuredPosture(**mp)
        self._mp_cfg = mp

    def _set_measured(self, **change):
        cfg = {**self._mp_cfg, **change}
        m = nq.MeasuredPosture(**cfg)        # ValueError (rejects the change) before anything moves
        m.q, m.t, m._stale = self.measured.q, self.measured.t, self.measured._stale
        self.measured, self._mp_cfg = m, cfg

    def _start_naoqi(self):
        from diagnostic_msgs.msg import DiagnosticArray
        self.pub_angles = self.create_publisher(self._JointAngles, self._angles_topic, 10)
        self.sub_state = self.create_subscription(JointState, self._state_topic, self.on_state,
                                                  rt.qos("sensor_data"))
        self.sub_diag = self.create_subscription(DiagnosticArray, self._diag_topic,
                                                 self.on_diagnostics, rt.qos("sensor_data"))
        self.health = {}
        self.faults = {}                  # joint -> reason (not commanded)
        self.commanded = np.ones(len(nm.JOINT_NAMES), dtype=bool)
        self.resyncs = 0
        self._pair = {**nm.COUPLED, **{l: f for f, l in nm.COUPLED.items()}}
        self._index = {n: i for i, n in enumerate(nm.JOINT_NAMES)}

    def on_state(self, msg: JointState):
        now = time.monotonic()
        try:
            restarted = self.measured.update(list(msg.name), list(msg.position), now)
        except (TypeError, ValueError) as exc:
            self.get_logger().warning(f"bad joint_states on {self.sub_state.topic_name}: {exc}",
                                      throttle_duration_sec=2.0)
            return
        if self.measured.q is None:
            return
        if restarted:
            self._resync(f"joint_states on {self.sub_state.topic_name} "
                         + ("(re)started" if self.resyncs else "started"))
            return
        if self.commands == 0:        # nothing sent yet: the commands will start from here
            self.q = np.clip(self.measured.q, self.safety.lower, self.safety.upper)
            self.safety.reset(self.q)
            self.q = self.safety.last.copy()
            return
        if not self.commanded.all():
            self.safety.hold(~self.commanded, self.measured.q)
        d = self.measured.deviations(self._sent, self.commanded)
        moved = d > self.measured.resync_bound
        k = int(np.argmax(d))
        dev, joint = float(d[k]), nm.JOINT_NAMES[k]
        if moved.any():
            # Those joints (only) restart from where they are: no pull back at speed, and the
            # rest of the body (the balance IK's stance) carries on.
            self.safety.hold(moved, self.measured.q)
            self.q = self.safety.last.copy()
            self.resyncs += 1
            self.get_logger().info(f"{', '.join(n for n, m in zip(nm.JOINT_NAMES, moved) if m)} measured "
                                   f"up to {dev:.2f} rad from the commands (moved by hand?): restarting "
                                   f"from the measured angle", throttle_duration_sec=1.0)
        elif dev > self.measured.lag_bound:
            self.get_logger().warning(f"the robot lags its commands: {joint} {dev:.2f} rad behind "
                                      f"(lag_warning {self.measured.lag_bound:g} rad)",
                                      throttle_duration_sec=2.0)

    def _resync(self, why):
        """The safety filter (and the balance IK's start) restart from the measured posture."""
        self.q = np.clip(self.measured.q, self.safety.lower, self.safety.upper)
        self.safety.reset(self.q)
        self.q = self.safety.last.copy()
        self._sent = deque([self.q.copy()], maxlen=RECENT_COMMANDS)
        self._prev_q = self.q
        self._resting = True
        self.resyncs += 1
        self.get_logger().info(f"{why}: commands start from the measured posture")

    def on_diagnostics(self, msg):
        self.health.update(nq.joint_health(msg.status))
        faults = nq.faulty_joints(self.health, self.hot_temperature, self.min_stiffness)
        for j in list(faults):
            if j in self._pair and self._pair[j] not in faults:
                faults[self._pair[j]] = f"{j} is the same motor: {faults[j]}"
        if faults == self.faults:
            return
        for j in sorted(set(faults) - set(self.faults)):
            self.get_logger().warning(f"{j} {faults[j]}: no longer commanded")
        for j in sorted(set(self.faults) - set(faults)):
            self.get_logger().info(f"{j} healthy again: commanded again from its measured angle")
        self.faults = faults
        self.commanded = np.array([n not in faults for n in nm.JOINT_NAMES])
        if self.measured.q is not None and not self.commanded.all():
            self.safety.hold(~self.commanded, self.measured.q)

    def _robot_ready(self, now) -> bool:
        """naoqi: commands only while the robot's joint_states are fresh (sim: always)."""
        if self.interface != "naoqi":
            return True
        if self.measured.q is None:
            self.get_logger().info(f"waiting for the robot's joint_states on {self.sub_state.topic_name}",
                                   throttle_duration_sec=5.0)
            return False
        if not self.measured.fresh(now):
            self.get_logger().warning(f"no joint_states on {self.sub_state.topic_name} for "
                                      f"{now - self.measured.t:.1f} s: commands stopped",
                                      throttle_duration_sec=2.0)
            return False
        return True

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

    def _set_contact_source(self, source):
        self.contact.set_source(source)
        self._set_contact_radius(self.contact.radius)

    def _subscribe_phase(self):
        """The ContactPhase subscription exists while contact is on with contact_source model."""
        want = self.contact.radius > 0 and self.contact.source == "model"
        if want and self.sub_phase is None:
            self.sub_phase = self.create_subscription(ContactPhase, self._contact_topic,
                                                      self.on_contact_phase, rt.qos("reliable"))
        elif not want and self.sub_phase is not None:
            self.destroy_subscription(self.sub_phase)
            self.sub_phase = None

    def on_contact_phase(self, msg: ContactPhase):
        try:
            self.contact.update_phase(msg.controlled_joints, msg.weights, time.monotonic())
        except ValueError as exc:
            self.get_logger().warning(f"dropped contact phase: {exc}", throttle_duration_sec=2.0)
            return
        self._phase_ns = rt.stamp_to_ns(msg.header.stamp)
        if self._held is not None and self._phase_ns >= rt.stamp_to_ns(self._held[0].header.stamp):
            self._release()           # the held response's own phase

    def _awaits_phase(self, msg) -> bool:
        """True when ``msg``'s phase is due but not here yet: contact_source model, the last
        phase was the previous response's (phases follow the responses) and is fresh."""
        c = self.contact
        return (self.sub_phase is not None and self._phase_ns is not None
                and self._phase_ns == self._last_stamp and rt.stamp_to_ns(msg.header.stamp) > self._phase_ns
                and c.phase_stamp is not None and time.monotonic() - c.phase_stamp <= c.max_age)

    def _release(self):
        held, self._held = self._held, None
        self._respond(held[0])

    def _set_contact_radius(self, radius):
        """contact_radius > 0: subscribe to the partner's skeleton (and the contact phase with
        contact_source model); 0: unsubscribe."""
        self.contact.radius = float(radius)
        if hasattr(self, "sub_phase"):
            self._subscribe_phase()
        if self.contact.radius > 0 and self.sub_partner is None:
            if self.partner_frame:           # the tf tree, where skeleton_ingest looks it up too
                from interaction_learning.nodes.tf_listener import TfListener
                self.tf = TfListener(self)
            self.sub_partner = self.create_subscription(Skeleton3D, self._partner_topic,
                                                        self.on_partner, rt.qos("sensor_data"))
        elif self.contact.radius <= 0 and self.sub_partner is not None:
            self.destroy_subscription(self.sub_partner)
            self.sub_partner = None
            if self.tf is not None:
                self.tf.destroy()
                self.tf = None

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

    def on_partner(self, msg: Skeleton3D):
        try:
            if self.tf is not None:
                from interaction_learning.tf_tree import TfLookupError
                try:
                    self.contact.transform = self.tf.tree.lookup(
                        self.robot_frame, self.partner_frame, rt.stamp_to_ns(msg.header.stamp),
                        self.tf_max_age).as_tuple()
                except TfLookupError as exc:
                    raise ValueError(str(exc)) from None
            self.contact.update(msg.joint_names, [(p.x, p.y, p.z) for p in msg.positions],
                                time.monotonic())
        except ValueError as exc:
            self.get_logger().warning(f"dropped partner skeleton: {exc}", throttle_duration_sec=2.0)

    def on_response(self, msg: InteractionResponse):
        if self._held is not None:    # its phase never came: answered with the latest one
            self._release()
        if self._awaits_phase(msg):
            self._held = (msg, time.monotonic())
            return
        self._respond(msg)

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
        stamp = rt.stamp_to_ns(msg.header.stamp)
        if self._last_stamp is not None and stamp > self._last_stamp:
            self._last_dt = rt.ns_to_seconds(stamp - self._last_stamp)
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
            tr.points = [JointTrajectoryPoint(positions=self.q.tolist(), time_from_start=rt.duration_msg(dt))]
            self.pub_traj.publish(tr)
        if self.pub_markers is not None and targets is not None:
            self.pub_markers.publish(self._markers(header, targets))

    def _publish_angles(self, header):
        """One JointAnglesWithSpeed (setAngles) of the joints commanded."""
        if not self.commanded.any():
            self.get_logger().warning("no joint may be commanded (diagnostics): nothing sent",
                                      throttle_duration_sec=2.0)
            return
        prev = getattr(self, "_prev_q", None)
        # Every caller passed _robot_ready: the measured posture is fresh here.
        for mask, speed in nq.speed_groups(self.q if prev is None else prev, self.q, self.safety.last_dt,
                                           self._cfg["velocity_scale"], self.commanded,
                                           measured=self.measured.q):
            msg = self._JointAngles()
            msg.header.stamp = header.stamp
            msg.header.frame_id = header.frame_id
            names, angles, msg.speed, msg.relative = nq.joint_angles_fields(self.q, speed, mask)
            msg.joint_names, msg.joint_angles = names, angles
            self.pub.publish(msg)
        self._sent.append(self.q.copy())
        self.commands += 1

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
