"""retarget's naoqi_driver2 interface (``interface:=naoqi``): the robot's measured joint_states
and diagnostics, resynchronisation, faulty joints, and JointAnglesWithSpeed commands. A mixin of
:class:`~nao_retarget.nodes.retarget.RetargetNode` (its parameters are documented there); the
maths is :mod:`nao_retarget.naoqi`."""
from __future__ import annotations

import time
from collections import deque

import numpy as np
from sensor_msgs.msg import JointState

from interaction_ros import topics
from interaction_ros.node import declare, declare_attribute, declare_topic

from .. import nao_model as nm
from .. import naoqi as nq

# The measured posture is compared with the range of this many recent commands (the robot
# follows with a delay of a few command periods: that is lag, not a push).
RECENT_COMMANDS = 5


class NaoqiInterface:
    """The naoqi_driver2 side of the retarget node."""

    def _declare_naoqi(self):
        self._JointAngles = nq.joint_angles_type()
        self._angles_topic = declare_topic(self, "joint_angles_topic", topics.NAOQI_JOINT_ANGLES,
                                           "JointAnglesWithSpeed output (naoqi_driver2 input)")
        self._state_topic = declare_topic(self, "robot_state_topic", topics.NAOQI_JOINT_STATES,
                                          "the robot's measured JointState (naoqi_driver2 output)")
        self._diag_topic = declare_topic(self, "diagnostics_topic", topics.DIAGNOSTICS,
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
                                                  topics.qos("sensor_data"))
        self.sub_diag = self.create_subscription(DiagnosticArray, self._diag_topic,
                                                 self.on_diagnostics, topics.qos("sensor_data"))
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
            self.safety.hold(~self.commanded, self.measured.q, self.measured.t)
        d = self.measured.deviations(self._sent, self.commanded)
        moved = d > self.measured.resync_bound
        k = int(np.argmax(d))
        dev, joint = float(d[k]), nm.JOINT_NAMES[k]
        if moved.any():
            # Those joints (only) restart from where they are: no pull back at speed, and the
            # rest of the body (the balance IK's stance) carries on.
            self.safety.hold(moved, self.measured.q, self.measured.t)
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
            self.safety.hold(~self.commanded, self.measured.q, self.measured.t)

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
