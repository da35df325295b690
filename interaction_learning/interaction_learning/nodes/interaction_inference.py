"""interaction_inference: the learned interaction model, online.

usage: ros2 run interaction_learning interaction_inference --ros-args -p model:=FILE [-p ...]

Subscribes  input_topic      (interaction_msgs/AgentPosture, default interaction/observed)
Publishes   response_topic   (interaction_msgs/InteractionResponse, default interaction/response),
            behaviors_topic  (interaction_msgs/BehaviorLikelihoods, default interaction/behaviors),
            contact_topic    (interaction_msgs/ContactPhase, default interaction/contact: a model
                             with a contact model's p(contact) per contact pair, every frame, before
                             the frame's response; retarget contact_source model reads it),
            forecast_topic   (interaction_msgs/PartnerForecast, default interaction/partner_forecast:
                             the partner's predicted trajectory over forecast_horizon s, one row per
                             model period, with variances; while someone subscribes),
            /diagnostics     (diagnostic_msgs/DiagnosticArray: frames, drops, rate mismatches,
                             latency percentiles)
Subscribes  delay_topic      (diagnostic_msgs/DiagnosticArray, default interaction/delay_budget, from
                             delay_monitor) while lookahead_mode is auto
Service     ~/load_model     (interaction_msgs/LoadModel): swap the model; a bad file keeps the old
                             one; the `model` parameter follows it
Parameters  model (required; setting it at run time loads the file like ~/load_model, a bad file
            is rejected with the reason and the running model kept), algorithm ('' or a registered
            algorithm: the file must hold it), behavior ('' = automatic selection),
            diagnostics_period (s), lookahead (s, [0, 1]: answer that far ahead, the model's
            anticipation), lookahead_mode (fixed: the lookahead parameter; auto: the delay budget's
            sensor -> command latency plus the robot's tracking lag, plus lookahead_margin, clipped
            to [0, lookahead_max]; the lookahead parameter until the first budget arrives),
            lookahead_margin (s), lookahead_max (s), forecast_horizon (s, 0 = no forecast);
            read-only: input_topic, response_topic, behaviors_topic, forecast_topic, contact_topic,
            delay_topic (remap the topics instead), max_abs_angle (rad, 4 pi) / max_abs_position (m, 5):
            plausibility limits of the input (0 = none)
Algorithm parameters: every run-time parameter of the loaded algorithm (its `Param(runtime=True)`,
            `train --help` lists them) is a ROS parameter, declared with the algorithm's help, range
            (`ros2 param describe`) or allowed values, and the loaded model's value. Named as the
            algorithm names it (PM-IM: `response` mean|map|map_interp; hmm_ppca_im:
            `response_smoothing` 0..0.99; ppca_im: none) unless that name is one of the node's own
            parameters above, then `<algorithm>.<name>`. Set at run time it takes effect on the
            running model from the next frame (the filter's state kept), or is refused with the
            reason (out of range, not an allowed value, wrong type). Given at start-up (`-p
            response:=map`) it overrides the file's value. A model swap (`model`, ~/load_model)
            undeclares the old algorithm's and declares the new model's, with the new file's
            values; changing `behavior` keeps them.
Topic names are relative: they resolve in the node's namespace (`-r __ns:=/robot1`).

One response per tracked input frame (from the first), stamped with the observation's stamp. On
a NOT_TRACKED posture the model state is reset and nothing is published until tracking resumes.
The model file is the contract: postures must carry the model's partner joints (by name; a
posture without them is dropped with an error naming the model) and arrive at the model's
sample_rate (a different period is logged as an error and counted as rate_mismatches, and the
diagnostics turn ERROR).
A frame with NaN/inf or values beyond the plausibility limits is dropped with a throttled warning
naming the joint; a frame that drives the model's state non-finite resets it, so the next valid
frame answers normally.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys
import threading
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.task import Future
from rclpy.parameter import Parameter

from interaction_msgs.msg import (AgentPosture, BehaviorLikelihoods, ContactPhase,
                                  InteractionResponse, PartnerForecast)
from interaction_msgs.srv import LoadModel

from interaction_ros.topics import BEHAVIORS, CONTACT_PHASE, DELAY_BUDGET, DIAGNOSTICS, OBSERVED, PARTNER_FORECAST, RESPONSE, qos
from interaction_ros.stamps import duration_msg, stamp_to_ns
from ..delay import lookahead_s_from_budget
from ..inference import InteractionEngine
from ..model_io import ModelFileError
from ..models import algorithm_names
from ..plausibility import MAX_ABS_ANGLE, MAX_ABS_POSITION
from interaction_ros.node import LeanNode, declare, declare_topic, install_validation, run_node, undeclare


class InteractionInferenceNode(LeanNode):
    """interaction_inference node (see module docstring)."""

    node_name = "interaction_inference"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        self.engine = None
        self._model_from_service = None
        self._lock = threading.Lock()
        model = declare(self, "model", "", "model library file written by `train` (required)",
                        on_set=self._set_model)
        self.algorithm = declare(self, "algorithm", "", "expected algorithm of the file",
                                 choices=("", *algorithm_names()), on_set=self._set_algorithm)
        self.behavior = declare(self, "behavior", "", "fixed behaviour; empty for automatic selection",
                                on_set=lambda v: self._load(self.engine.path, behavior=v,
                                                            keep_algorithm_params=True))
        # Anticipation: answer `lookahead` s ahead, fixed or from the delay budget.
        self.lookahead_s = declare(self, "lookahead", 0.0, "answer this far ahead, s (the model "
                                   "predicts the response at t + lookahead; lookahead_mode fixed)",
                                   min_value=0.0, max_value=1.0, on_set=self._set_lookahead)
        self.lookahead_mode = declare(self, "lookahead_mode", "fixed", "fixed: the lookahead "
                                      "parameter; auto: the measured downstream delay (delay_topic)",
                                      choices=("fixed", "auto"), on_set=self._set_lookahead_mode)
        self.lookahead_max_s = declare(self, "lookahead_max", 0.5, "upper bound of the automatic "
                                       "lookahead, s", min_value=0.0, max_value=1.0,
                                       on_set=self._set_lookahead_max)
        self.lookahead_margin_s = declare(self, "lookahead_margin", 0.0, "lookahead_mode auto: "
                                          "added to the measured delay (what the budget cannot "
                                          "see: the model's own lag, the servos' smoothing), s",
                                          min_value=0.0, max_value=1.0,
                                          on_set=self._set_lookahead_margin)
        self.auto_lookahead_s = None        # the latest value the delay budget gave, s
        self.forecast_horizon = declare(self, "forecast_horizon", 0.5, "the partner forecast's "
                                        "horizon, s (0: no forecast)", min_value=0.0, max_value=5.0,
                                        on_set=lambda v: setattr(self, "forecast_horizon", v))
        fc = declare_topic(self, "forecast_topic", PARTNER_FORECAST, "PartnerForecast output")
        ct = declare_topic(self, "contact_topic", CONTACT_PHASE, "ContactPhase output (a model "
                           "with a contact model: p(contact) per pair, each frame)")
        delay = declare_topic(self, "delay_topic", DELAY_BUDGET, "delay budget input "
                              "(DiagnosticArray of delay_monitor), read when lookahead_mode is auto")
        inp = declare_topic(self, "input_topic", OBSERVED, "AgentPosture input")
        out = declare_topic(self, "response_topic", RESPONSE, "InteractionResponse output")
        beh = declare_topic(self, "behaviors_topic", BEHAVIORS, "BehaviorLikelihoods output")
        self.diagnostics_period = declare(self, "diagnostics_period", 1.0, "diagnostics period, s",
                                          min_value=0.05, max_value=3600.0,
                                          on_set=self._set_diagnostics_period)
        self.limits = {
            "max_abs_angle": declare(self, "max_abs_angle", MAX_ABS_ANGLE, "plausibility limit of an "
                                     "input angle, rad (0: none); beyond it the frame is dropped",
                                     min_value=0.0, max_value=1e6, read_only=True),
            "max_abs_position": declare(self, "max_abs_position", MAX_ABS_POSITION, "plausibility "
                                        "limit of an input joint position, m (0: none)",
                                        min_value=0.0, max_value=1e6, read_only=True)}
        self.algorithm_params = {}          # ROS name -> Param of the loaded algorithm
        self._algorithm_params_declared = False
        install_validation(self)
        if not model:
            raise ValueError("parameter 'model' is required: --ros-args -p model:=/path/to/model.npz")
        try:
            self._load(model)
            # after every parameter of the node's own (a clash gets the algorithm's prefix)
            self._declare_algorithm_params(start_up=True)
        except ValueError as exc:
            raise ValueError(f"cannot start: {exc}") from None
        except Exception as exc:    # never a traceback at start-up: one line naming the file
            raise ValueError(f"cannot start: {model}: {type(exc).__name__}: {exc}") from None
        self.frames = 0
        self.responses = 0
        self.dropped = 0
        self.rate_mismatches = 0
        self.latencies = deque(maxlen=1000)
        self.pub_response = self.create_publisher(InteractionResponse, out, qos("reliable"))
        self.pub_behaviors = self.create_publisher(BehaviorLikelihoods, beh, qos("reliable"))
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self.pub_forecast = self.create_publisher(PartnerForecast, fc, qos("reliable"))
        self.pub_contact = self.create_publisher(ContactPhase, ct, qos("reliable"))
        self._delay_topic, self.sub_delay = delay, None   # subscribed only in lookahead_mode auto
        self._subscribe_budget()
        self.sub = self.create_subscription(AgentPosture, inp, self.on_posture, qos("reliable"))
        # One thread spins everything (a single-threaded executor: no hand-offs, no locks); a
        # model file is read in a worker thread while frames keep flowing through the old model,
        # and the new engine is swapped in on the executor thread, between two frames. (The
        # service has its own callback group: while its coroutine waits for the worker, it holds
        # that group, not the subscription's.)
        self.srv = self.create_service(LoadModel, "~/load_model", self.on_load_model,
                                       callback_group=MutuallyExclusiveCallbackGroup())
        self.timer = self.create_timer(self.diagnostics_period, self.publish_diagnostics)
        self.get_logger().info(f"{self.engine.algorithm} library {model}: "
                               f"{len(self.engine.behaviors)} behaviours {self.engine.behaviors}; "
                               f"{self.sub.topic_name} -> {self.pub_response.topic_name}, "
                               f"{self.pub_behaviors.topic_name}; service {self.srv.srv_name}")
    def _load(self, path, *, algorithm=None, behavior=None, keep_algorithm_params=False):
        """Load ``path`` with the node's algorithm/behavior (or the given new values) and swap it
        in; raise ValueError with the reason (the running model is kept). A new model brings its
        own algorithm parameters (re-declared); ``keep_algorithm_params`` (a reload of the same
        file for another behaviour) keeps the running model's values instead."""
        algorithm = self.algorithm if algorithm is None else algorithm
        behavior = self.behavior if behavior is None else behavior
        if not path:
            raise ValueError("model must name a model file")
        overrides = None
        if keep_algorithm_params and self.engine is not None:
            old = self.engine.library.model
            overrides = {p.name: getattr(old, p.name) for p in self.engine.runtime_params()}
        try:
            engine = InteractionEngine.load(path, algorithm or None, behavior or None, overrides,
                                            **self.limits)
        except (ModelFileError, ValueError, OSError) as exc:
            raise ValueError(str(exc)) from None
        except Exception as exc:    # any failure keeps the running model, with the reason
            raise ValueError(f"{path}: {type(exc).__name__}: {exc}") from None
        engine.set_lookahead_s(self.effective_lookahead_s())
        self._swap(engine, redeclare=not keep_algorithm_params)
        self.algorithm, self.behavior = algorithm, behavior
        return engine

    def _swap(self, engine, redeclare=True):
        with self._lock:
            self.engine = engine
        if redeclare and self._algorithm_params_declared:     # (at start-up: declared once loaded)
            self._declare_algorithm_params(start_up=False)

    # -- the loaded algorithm's run-time parameters ------------------------------------------
    def _declare_algorithm_params(self, start_up: bool):
        """Undeclare the previous algorithm's run-time parameters and declare the loaded
        model's (see the module docstring). ``start_up``: values given on the command line or
        in a parameter file override the file's (and are applied); later, a newly loaded model
        declares its own values."""
        for name in list(self.algorithm_params):
            undeclare(self, name)
        self.algorithm_params = {}
        self._algorithm_params_declared = True
        engine = self.engine
        model = engine.library.model
        own = set(self._parameters)
        applied = {}
        for p in engine.runtime_params():
            name = p.name if p.name not in own else f"{engine.algorithm}.{p.name}"
            value = _to_ros(p, getattr(model, p.name))
            help_ = f"{engine.algorithm} run-time parameter: {p.help}"
            if p.choices:
                help_ += f" (one of: {', '.join(map(str, p.choices))})"
            elif p.kind in ("int_or_none", "int_or_list"):
                help_ += " (a whole number or 'auto')" if p.kind == "int_or_none" else " (whole numbers, a,b,c)"
            rng = {"min_value": p.low, "max_value": p.high} if p.kind in ("int", "float") else {}
            given = declare(self, name, value, help_, choices=p.choices or None,
                            on_set=lambda v, p=p: self._set_algorithm_param(p, v),
                            ignore_override=not start_up, **rng)
            self.algorithm_params[name] = p
            if given != value:
                applied[p.name] = _from_ros(p, given, name)
        if applied:
            engine.set_runtime_params(**applied)

    def _set_algorithm_param(self, p, value):
        """`ros2 param set <p>`: the running stepper takes it from the next frame (ValueError
        with the reason otherwise: nothing changed)."""
        v = _from_ros(p, value, p.name)
        with self._lock:
            in_place = self.engine.set_runtime_params(**{p.name: v})
        if not in_place:
            self.get_logger().info(f"{p.name}: the model's online state restarts with the new value")

    # -- anticipation ----------------------------------------------------------------------
    def effective_lookahead_s(self) -> float:
        """The lookahead in use, s: the parameter (fixed), or the delay budget's plus the margin,
        capped (auto; the parameter until the first complete budget arrives)."""
        if self.lookahead_mode == "auto" and self.auto_lookahead_s is not None:
            return min(self.auto_lookahead_s + self.lookahead_margin_s, self.lookahead_max_s)
        return self.lookahead_s

    def _apply_lookahead_s(self, seconds):
        if self.engine is not None:
            self.engine.set_lookahead_s(seconds)

    def _set_lookahead(self, value):
        if self.engine is not None and value > 0:
            problem = self.engine.predictor.stepper.anticipation_problem()
            if problem:
                raise ValueError(problem)
        self.lookahead_s = value
        self._apply_lookahead_s(self.effective_lookahead_s())

    def _set_lookahead_mode(self, value):
        self.lookahead_mode = value
        self._subscribe_budget()
        self._apply_lookahead_s(self.effective_lookahead_s())

    def _subscribe_budget(self):
        """The delay budget is read only in auto mode (in fixed mode the node keeps no extra
        subscription in its wait set)."""
        if not hasattr(self, "_delay_topic"):          # during the constructor's declarations
            return
        want = self.lookahead_mode == "auto"
        if want and self.sub_delay is None:
            self.sub_delay = self.create_subscription(DiagnosticArray, self._delay_topic,
                                                      self.on_delay_budget, 10)
        elif not want and self.sub_delay is not None:
            self.destroy_subscription(self.sub_delay)
            self.sub_delay = None

    def _set_lookahead_margin(self, value):
        self.lookahead_margin_s = value
        self._apply_lookahead_s(self.effective_lookahead_s())

    def _set_lookahead_max(self, value):
        self.lookahead_max_s = value
        self._apply_lookahead_s(self.effective_lookahead_s())

    def on_delay_budget(self, msg: DiagnosticArray):
        """delay_monitor's budget: the sensor -> command latency and the tracking lag (s) give
        the automatic lookahead (interaction_learning.delay.lookahead_s_from_budget)."""
        for st in msg.status:
            vals = {kv.key: kv.value for kv in st.values}
            if "tracking_lag_s" not in vals and "command_latency_s" not in vals:
                continue

            def num(key):
                try:
                    v = float(vals.get(key, "nan"))
                except ValueError:
                    return None
                return v if np.isfinite(v) else None
            if num("tracking_lag_s") is None:   # the robot has not moved enough yet: keep the
                return                          # previous value (or the lookahead parameter)
            self.auto_lookahead_s = lookahead_s_from_budget(num("command_latency_s"),
                                                            num("tracking_lag_s"), self.lookahead_max_s)
            if self.lookahead_mode == "auto":
                try:
                    self._apply_lookahead_s(self.effective_lookahead_s())
                except ValueError as exc:
                    self.get_logger().error(f"automatic lookahead refused: {exc}",
                                            throttle_duration_sec=10.0)
            return

    def _publish_forecast(self, msg, engine, r):
        try:
            mean, var = engine.forecast(self.forecast_horizon)
        except (ValueError, RuntimeError) as exc:     # an algorithm without a forecast: say once
            self.get_logger().warning(f"no partner forecast: {exc}", throttle_duration_sec=60.0)
            return
        fc = PartnerForecast()
        fc.header = msg.header
        fc.algorithm = engine.algorithm
        fc.behavior = r.behavior
        # the model's own partner values (a contact model's library forecasts the partner's
        # own-frame half only, not the robot/<joint> channels)
        fc.joint_names = engine.value_names_b[: mean.shape[1]]
        fc.step = duration_msg(1.0 / engine.sample_rate)
        fc.steps = int(mean.shape[0])
        fc.positions = mean.ravel().tolist()
        fc.variances = var.ravel().tolist()
        self.pub_forecast.publish(fc)

    def _set_model(self, path):
        """`ros2 param set model FILE`: load it like ~/load_model (a bad file is refused with
        the reason and the running model kept). When ~/load_model has just swapped the model in,
        the parameter only follows it."""
        if self._model_from_service == path:
            return
        self._load(path)

    def _set_algorithm(self, value):
        if value and self.engine is not None and value != self.engine.algorithm:
            raise ValueError(f"the running model {self.engine.path} holds a {self.engine.algorithm} "
                             f"library; load a {value} model (set `model`) instead")
        self.algorithm = value

    def _set_diagnostics_period(self, value):
        self.diagnostics_period = value
        self.destroy_timer(self.timer)
        self.timer = self.create_timer(value, self.publish_diagnostics)


    def on_posture(self, msg: AgentPosture):
        self.frames += 1
        engine = self.engine
        if msg.tracking_state == AgentPosture.TRACKING_NOT_TRACKED:
            engine.reset()
            return
        problem = engine.check_period(stamp_to_ns(msg.header.stamp))
        if problem:
            self.rate_mismatches += 1
            self.get_logger().error(problem, throttle_duration_sec=2.0)
        try:
            r = engine.step(msg.joint_names, msg.angles)
        except ValueError as exc:
            self.dropped += 1
            self.get_logger().warning(f"dropped posture: {exc}", throttle_duration_sec=2.0)
            return
        self.latencies.append(r.seconds)
        calibration = engine.pop_calibration()
        if calibration is not None:
            note, refused = calibration
            (self.get_logger().warning if refused else self.get_logger().info)(note)
        if r.contact is not None:    # before the response: retarget blends that frame with it
            cp = ContactPhase()
            cp.header = msg.header
            cp.behavior = r.behavior
            cp.controlled_joints, cp.partner_joints = engine.contact_pairs(r.selected)
            cp.weights = r.contact.tolist()
            self.pub_contact.publish(cp)
        resp = InteractionResponse()
        resp.header = msg.header
        resp.algorithm = engine.algorithm
        resp.behavior = r.behavior
        resp.joint_names = engine.value_names_a
        resp.positions = r.mean.tolist()
        resp.variances = np.broadcast_to(r.variance, r.mean.shape).tolist()
        resp.processing_time = duration_msg(r.seconds)
        self.pub_response.publish(resp)
        lk = BehaviorLikelihoods()
        lk.header = msg.header
        lk.behaviors = engine.behaviors
        lk.log_likelihoods = r.log_likelihoods.tolist()
        lk.selected_index = int(r.selected)
        lk.selected_behavior = r.behavior
        lk.window_frames = int(engine.library.window)
        lk.evidence_behavior = r.evidence_behavior or ""
        lk.combined_behavior = r.combined_behavior or ""
        self.pub_behaviors.publish(lk)
        self.responses += 1
        if self.forecast_horizon > 0 and self.pub_forecast.get_subscription_count():
            self._publish_forecast(msg, engine, r)

    def _load_engine(self, path):
        engine = InteractionEngine.load(path, self.algorithm or None, self.behavior or None,
                                        None, **self.limits)
        engine.set_lookahead_s(self.effective_lookahead_s())
        return engine

    async def on_load_model(self, request, response):
        """Read the file in a worker thread; the executor keeps serving frames meanwhile (this
        callback is a coroutine awaiting the worker), then the engine is swapped in here, on the
        executor thread, so no frame ever sees a half-swapped model."""
        executor = self.executor
        if executor is None:                     # not spinning in an executor: load in place
            outcome = self._load_outcome(request.path)
        else:
            done = Future()

            def work():
                result = self._load_outcome(request.path)
                try:
                    executor.create_task(lambda: done.set_result(result))   # wakes the executor
                except (AttributeError, RuntimeError):   # the executor shut down meanwhile
                    pass

            threading.Thread(target=work, name="load_model", daemon=True).start()
            outcome = await done
        engine, problem = outcome
        if engine is None:
            response.success = False
            response.message = f"kept the running model: {problem}"
            response.behaviors = self.engine.behaviors
            self.get_logger().error(response.message)
            return response
        self._swap(engine)
        # The `model` parameter follows the service: `ros2 param get model` names the running file.
        self._model_from_service = request.path
        try:
            self.set_parameters([Parameter("model", value=request.path)])
        finally:
            self._model_from_service = None
        response.success = True
        response.message = f"loaded {engine.algorithm} library {request.path}"
        response.behaviors = engine.behaviors
        self.get_logger().info(response.message)
        return response

    def _load_outcome(self, path):
        try:
            return self._load_engine(path), None
        except (ModelFileError, ValueError, OSError) as exc:
            return None, exc
        except Exception as exc:    # every request is answered; any failure keeps the old model
            return None, f"{path}: {type(exc).__name__}: {exc}"

    def publish_diagnostics(self):
        lat = np.asarray(self.latencies) * 1e3
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"{self.get_fully_qualified_name()}: inference",
                                  hardware_id="interaction_model",
                                  message=f"{self.engine.algorithm} {len(self.engine.behaviors)} behaviours")
        vals = {"frames": self.frames, "responses": self.responses, "dropped_frames": self.dropped,
                "rate_mismatches": self.rate_mismatches, "model_rate_hz": self.engine.sample_rate,
                "model": self.engine.path, "lookahead_s": f"{self.engine.lookahead_s:.3f}",
                "lookahead_mode": self.lookahead_mode,
                "latency_p50_ms": f"{np.percentile(lat, 50):.4f}" if lat.size else "nan",
                "latency_p99_ms": f"{np.percentile(lat, 99):.4f}" if lat.size else "nan"}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in vals.items()]
        if self.dropped:
            status.level = DiagnosticStatus.WARN
        if self.rate_mismatches:
            status.level = DiagnosticStatus.ERROR
            status.message += f"; {self.rate_mismatches} postures off the model's {self.engine.sample_rate:g} Hz"
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [status]
        self.pub_diag.publish(arr)


def _to_ros(p, value):
    """An algorithm parameter's value as a ROS parameter value: bool, int, float and str as they
    are; "int_or_none" / "int_or_list" as the command-line text (`train --help`: 'auto', '3',
    '2,4,8')."""
    if p.kind in ("int_or_none", "int_or_list"):
        if value is None:
            return "auto"
        return ",".join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)
    if p.kind == "float":
        return float(value)
    if p.kind == "int":
        return int(value)
    return value


def _from_ros(p, value, name):
    """The inverse of :func:`_to_ros`, checked by the Param (ValueError naming ``name``)."""
    if p.kind in ("int_or_none", "int_or_list"):
        if not isinstance(value, str):
            raise ValueError(f"{name} must be given as text, e.g. 'auto' or '3', got {value!r}")
        return p.parse(value)
    return p.check(value)


def main(args=None):
    return run_node(InteractionInferenceNode, args)


if __name__ == "__main__":
    sys.exit(main())
