"""delay_monitor: the pipeline's delay budget, measured online and published.

usage: ros2 run interaction_learning delay_monitor [--ros-args -p name:=value ...]

Subscribes  observed_topic  (interaction_msgs/AgentPosture, default interaction/observed)
            response_topic  (interaction_msgs/InteractionResponse, default interaction/response)
            command_topic   (sensor_msgs/JointState, default nao/joint_commands)
            state_topic     (sensor_msgs/JointState, default nao/joint_states: the robot's measured
                            state, simulated or from naoqi)
Publishes   budget_topic    (diagnostic_msgs/DiagnosticArray, default interaction/delay_budget),
                            every `period` s, one status "delay_budget" whose values are seconds:
              sensor_to_observed_s   observation receive time - its stamp (the sensor's capture
                                     time; "nan" when the stamps are on another clock, e.g. a
                                     replayed bag: |offset| > max_clock_offset)
              observed_to_response_s response receive time - the same observation's receive time
              response_to_command_s  command receive time - the latest response's receive time
              command_latency_s      sensor stamp -> command (the sum of the stages above that
                                     are known)
              tracking_lag_s         the robot's state behind its commands: cross-correlation
                                     peak over the last `window` s (interaction_learning.delay),
                                     both timed by their receive time here (the commands' stamps
                                     may be the observation's, on another clock); "nan" until
                                     the robot has moved enough; the median of the last 10
                                     estimates (one per publication)
              tracking_correlation   the peak's normalised correlation
              lookahead_auto_s       what interaction_inference's lookahead_mode:=auto uses:
                                     command_latency_s + tracking_lag_s, clipped to [0, 1]
            (each stage as its median over the last samples, *_p90_s its 90th percentile)
Parameters  period (s), window (s), max_lag (s), min_motion (rad), max_clock_offset (s): all take
            effect at run time; read-only: the *_topic names (remap the topics instead)

The maths (lag estimator, statistics) is interaction_learning.delay; this node only collects
the stamps and joint vectors and publishes. Joints: those the commands and the states share,
by name.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from interaction_msgs.msg import AgentPosture, InteractionResponse

from interaction_ros.topics import DELAY_BUDGET, NAO_JOINT_COMMANDS, NAO_JOINT_STATES, OBSERVED, RESPONSE
from interaction_ros.stamps import ns_to_seconds, seconds_to_ns, stamp_to_ns
from ..contract import NameIndex
from ..delay import StageLatency, TrackingLag, lookahead_s_from_budget
from interaction_ros.node import LeanNode, declare, declare_topic, install_validation, run_node


class DelayMonitorNode(LeanNode):
    """delay_monitor node (see module docstring)."""

    node_name = "delay_monitor"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        obs = declare_topic(self, "observed_topic", OBSERVED, "AgentPosture input")
        resp = declare_topic(self, "response_topic", RESPONSE, "InteractionResponse input")
        cmd = declare_topic(self, "command_topic", NAO_JOINT_COMMANDS, "robot command input")
        state = declare_topic(self, "state_topic", NAO_JOINT_STATES, "robot joint state input")
        out = declare_topic(self, "budget_topic", DELAY_BUDGET, "delay budget output")
        self.period = declare(self, "period", 1.0, "publishing period, s", min_value=0.05,
                              max_value=60.0, on_set=self._set_period)
        self.window = declare(self, "window", 4.0, "tracking-lag window, s", min_value=0.5,
                              max_value=60.0, on_set=lambda v: self._new_tracker(window=v))
        self.max_lag = declare(self, "max_lag", 0.6, "largest tracking lag searched, s",
                               min_value=0.02, max_value=5.0,
                               on_set=lambda v: self._new_tracker(max_lag=v))
        self.min_motion = declare(self, "min_motion", 0.02, "the commands must move at least this "
                                  "much (rad, std of the most moving joint) in the window for a "
                                  "lag estimate", min_value=0.0, max_value=10.0,
                                  on_set=lambda v: self._new_tracker(min_motion=v))
        self.max_clock_offset = declare(self, "max_clock_offset", 1.0, "observation stamps further "
                                        "than this from the receive time are on another clock: "
                                        "sensor_to_observed is then unknown, s", min_value=0.0,
                                        max_value=3600.0,
                                        on_set=lambda v: setattr(self, "max_clock_offset", v))
        install_validation(self)
        self.stages = {k: StageLatency() for k in ("sensor_to_observed", "observed_to_response",
                                                   "response_to_command")}
        self._obs_rx = {}                   # observation stamp ns -> receive time ns (recent)
        self._last_resp_rx = None
        self._cmd_names = self._index = None
        self._state_index = NameIndex(what="joint state")
        self._new_tracker()
        self.pub = self.create_publisher(DiagnosticArray, out, 10)
        self.create_subscription(AgentPosture, obs, self.on_observed, 50)
        self.create_subscription(InteractionResponse, resp, self.on_response, 50)
        self.create_subscription(JointState, cmd, self.on_command, 50)
        self.create_subscription(JointState, state, self.on_state, qos_profile_sensor_data)
        self.timer = self.create_timer(self.period, self.publish_budget)
        self.get_logger().info(f"delay budget of {obs}, {resp}, {cmd}, {state} -> {self.pub.topic_name}")

    # -- parameters -------------------------------------------------------------------------
    def _set_period(self, value):
        self.period = value
        self.destroy_timer(self.timer)
        self.timer = self.create_timer(value, self.publish_budget)

    def _new_tracker(self, **change):
        for k, v in change.items():
            setattr(self, k, v)
        self.tracker = TrackingLag(window=self.window, max_lag=self.max_lag, min_motion=self.min_motion)
        self._lags = deque(maxlen=10)

    # -- inputs (short: stamps and vectors only) ----------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def on_observed(self, msg: AgentPosture):
        now, stamp = self._now_ns(), stamp_to_ns(msg.header.stamp)
        if abs(now - stamp) <= seconds_to_ns(self.max_clock_offset):
            self.stages["sensor_to_observed"].add(ns_to_seconds(now - stamp))
        self._obs_rx[stamp] = now
        if len(self._obs_rx) > 200:
            for k in list(self._obs_rx)[:100]:
                del self._obs_rx[k]

    def on_response(self, msg: InteractionResponse):
        now = self._now_ns()
        rx = self._obs_rx.pop(stamp_to_ns(msg.header.stamp), None)
        if rx is not None:
            self.stages["observed_to_response"].add(ns_to_seconds(now - rx))
        self._last_resp_rx = now

    def on_command(self, msg: JointState):
        now = self._now_ns()
        if self._last_resp_rx is not None:
            self.stages["response_to_command"].add(ns_to_seconds(now - self._last_resp_rx))
            self._last_resp_rx = None          # one command per response
        if self._cmd_names is None or list(msg.name) != self._cmd_names:
            self._cmd_names = list(msg.name)
            self._state_index = NameIndex(self._cmd_names, what="joint state")
            self.tracker.reset()
        if len(msg.position) == len(msg.name):
            self.tracker.add_command(ns_to_seconds(now), msg.position)

    def on_state(self, msg: JointState):
        if self._cmd_names is None or len(msg.position) != len(msg.name):
            return
        try:
            idx = self._state_index.index(msg.name)
        except ValueError as exc:
            self.get_logger().warning(f"{exc}", throttle_duration_sec=10.0)
            return
        self.tracker.add_state(ns_to_seconds(self._now_ns()), np.asarray(msg.position)[idx])

    # -- output -------------------------------------------------------------------------------
    def budget(self) -> dict:
        """{key: seconds or nan} (see the module docstring)."""
        vals = {}
        for name, st in self.stages.items():
            s = st.summary()
            vals[f"{name}_s"], vals[f"{name}_p90_s"] = (s[0], s[1]) if s else (np.nan, np.nan)
        known = [vals[f"{k}_s"] for k in self.stages if np.isfinite(vals[f"{k}_s"])]
        vals["command_latency_s"] = float(sum(known)) if known else np.nan
        lag = self.tracker.estimate()
        if lag is not None:
            self._lags.append(lag)
        if self._lags:        # the median of the recent estimates: one window may catch a pause
            lag = tuple(np.median(np.array(self._lags), axis=0))
        vals["tracking_lag_s"], vals["tracking_correlation"] = lag if lag else (np.nan, np.nan)
        vals["lookahead_auto_s"] = lookahead_s_from_budget(
            vals["command_latency_s"] if known else None, lag[0] if lag else None)
        return vals

    def publish_budget(self):
        vals = self.budget()
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name="delay_budget",
                              hardware_id="interaction_pipeline",
                              message=f"sensor -> robot state {1e3 * vals['lookahead_auto_s']:.0f} ms")
        if not np.isfinite(vals["tracking_lag_s"]):
            st.level = DiagnosticStatus.WARN
            st.message += " (no tracking lag yet: the robot has not moved enough)"
        st.values = [KeyValue(key=k, value=f"{v:.4f}") for k, v in vals.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self.pub.publish(arr)


def main(args=None):
    return run_node(DelayMonitorNode, args)


if __name__ == "__main__":
    sys.exit(main())
