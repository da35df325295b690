"""Every parameter of every node takes effect when set at run time, or is read-only; nothing is
accepted and ignored. In-process rclpy: each test sets parameters through the node's parameter
API (what the parameter services call) and asserts the effect or the rejection."""
import contextlib
import math
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from conftest import INSTALL, MARTIAL_ARTS, driver_and_executor, sample_model_files, spin_until
from interaction_learning import skeleton as sk
from interaction_msgs.msg import AgentPosture, InteractionResponse
from ros_helpers import bag_messages

HELD_OUT = MARTIAL_ARTS / "kick_left_low_03"


def set_param(node, name, value):
    """Set one parameter as `ros2 param set` does; the SetParametersResult."""
    return node.set_parameters([Parameter(name, value=value)])[0]


def assert_rejected(node, name, value, reason_part=""):
    before = node.get_parameter(name).value
    r = set_param(node, name, value)
    assert not r.successful, f"{name}={value!r} was accepted"
    assert reason_part.lower() in r.reason.lower(), r.reason
    assert node.get_parameter(name).value == before
    return r.reason


class Rig:
    """A node under test, a helper node and one executor on a private context."""

    def __init__(self, ctx, node):
        self.node = node
        self._nodes = contextlib.ExitStack()
        self.helper, self.executor = self._nodes.enter_context(
            driver_and_executor(ctx, node, name="param_test_helper"))

    def listen(self, cls, topic, qos=50):
        got = []
        self.helper.create_subscription(cls, topic, got.append, qos)
        return got

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def until(self, predicate, timeout=5.0):
        return spin_until(self.executor, predicate, timeout)

    def assert_parameter_toggles_publisher(self, name, topic, on_at_start=False):
        """The boolean parameter ``name`` creates and destroys the node's publisher on ``topic``
        at run time, as the graph sees it: from its start-up state to the other one and back."""
        def publishers_are(on):
            return self.until(lambda: self.helper.count_publishers(topic) == int(on))
        assert publishers_are(on_at_start), f"{topic} at start-up: not {name}={on_at_start}"
        for on in (not on_at_start, on_at_start):
            assert set_param(self.node, name, on).successful
            assert publishers_are(on), f"{name}={on}: {self.helper.count_publishers(topic)} publishers on {topic}"

    def close(self):
        self._nodes.close()


def _read_only(node):
    return sorted(n for n in node._param_rules if node.describe_parameter(n).read_only)


def _every_parameter_handled(node):
    """Each declared parameter is read-only or has a run-time applier (install_validation
    refuses a node otherwise: this checks the bookkeeping the guarantee rests on)."""
    for name in node._param_rules:
        assert node.describe_parameter(name).read_only or node._param_appliers.get(name), name


# -- skeleton_ingest ------------------------------------------------------------------------------
@pytest.fixture
def ingest(ros_context):
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    rig = Rig(ros_context, SkeletonIngestNode(context=ros_context))
    yield rig
    rig.close()


def _frames(n=31, now_ns=None):
    """The held-out bag's first n partner frames (30 Hz); restamped to start at now_ns."""
    msgs = [m for _, m in bag_messages(HELD_OUT)[:n]]
    if now_ns is not None:
        t0 = msgs[0].header.stamp.sec * 10**9 + msgs[0].header.stamp.nanosec
        for m in msgs:
            t = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec - t0 + now_ns
            m.header.stamp.sec, m.header.stamp.nanosec = t // 10**9, t % 10**9
    return msgs


def _feed_ingest(rig, msgs):
    got = rig.listen(AgentPosture, "interaction/observed")
    assert rig.until(lambda: rig.node.pub.get_subscription_count() > 0)
    for m in msgs:
        rig.node.on_frame(m)
    rig.until(lambda: False, 0.3)
    return [p for p in got if p.tracking_state == AgentPosture.TRACKING_TRACKED]


def test_ingest_topics_and_qos_are_read_only(ingest):
    _every_parameter_handled(ingest.node)
    assert _read_only(ingest.node) == ["input_qos", "input_topic", "input_type", "max_abs_angle", "model",
                                       "output_topic"]
    for name in ("input_topic", "output_topic", "input_qos", "model"):
        assert_rejected(ingest.node, name, "other", "read-only")
    assert ingest.node.sub.topic_name == "/human/joint_states"


def test_ingest_rate_takes_effect(ingest):
    assert set_param(ingest.node, "rate", 20.0).successful
    out = _feed_ingest(ingest, _frames(31))          # one second at 30 Hz
    stamps = np.array([p.header.stamp.sec * 1e9 + p.header.stamp.nanosec for p in out])
    assert 19 <= len(out) <= 21, len(out)
    assert np.allclose(np.diff(stamps), 0.05e9, atol=2e6)
    assert_rejected(ingest.node, "rate", -1.0, "range")


def test_ingest_angle_unit_takes_effect(ingest):
    rad = _feed_ingest(ingest, _frames(4))[0].angles
    assert set_param(ingest.node, "angle_unit", "deg").successful
    deg = _feed_ingest(ingest, _frames(4))[0].angles
    assert np.allclose(np.asarray(deg), np.asarray(rad) * math.pi / 180.0)
    assert_rejected(ingest.node, "angle_unit", "grad", "one of")


def test_ingest_max_gap_takes_effect(ingest):
    got = ingest.listen(AgentPosture, "interaction/observed")
    assert set_param(ingest.node, "max_gap", 0.05).successful
    now = ingest.node.get_clock().now().nanoseconds
    assert ingest.until(lambda: ingest.node.pub.get_subscription_count() > 0)
    for m in _frames(4, now_ns=now - 10**8):
        ingest.node.on_frame(m)
    t0 = time.monotonic()
    assert ingest.until(lambda: any(p.tracking_state == AgentPosture.TRACKING_NOT_TRACKED for p in got), 2.0)
    assert time.monotonic() - t0 < 0.4          # default 0.5 s would not be reached yet


def test_ingest_max_future_takes_effect(ingest):
    frames = _frames(2)

    def ahead(msg, seconds):      # stamped `seconds` ahead of the node's clock now
        t = ingest.node.get_clock().now().nanoseconds + int(seconds * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = t // 10**9, t % 10**9
        return msg
    ingest.node.on_frame(ahead(frames[0], 0.5))
    assert sum(ingest.node.dropped.values()) == 0    # default 1 s lead accepted
    assert set_param(ingest.node, "max_future", 0.1).successful
    ingest.node.on_frame(ahead(frames[1], 0.6))
    assert dict(ingest.node.dropped) == {"stamp_future": 1}


def test_ingest_agent_id_takes_effect(ingest):
    assert set_param(ingest.node, "agent_id", "partner_2").successful
    assert {p.agent_id for p in _feed_ingest(ingest, _frames(7))} == {"partner_2"}


def test_ingest_warn_period_takes_effect(ingest):
    from rcl_interfaces.msg import Log
    logs = ingest.listen(Log, "/rosout", 100)
    bad = _frames(1)[0]
    bad.position = [float("nan")] * len(bad.position)

    def warnings_for(n):
        before = len(logs)
        for _ in range(n):
            ingest.node.on_frame(bad)
        ingest.until(lambda: False, 0.3)
        return sum("dropped frame" in m.msg for m in logs[before:])
    assert set_param(ingest.node, "warn_period", 0.0).successful
    assert warnings_for(5) == 5
    assert set_param(ingest.node, "warn_period", 100.0).successful
    assert warnings_for(5) <= 1


def test_ingest_partner_policy_parameters_take_effect(ros_context):
    """The position inputs' partner policy: every parameter set at run time changes the policy
    (the followed body carried over), a bad value is refused with the reason."""
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    node = SkeletonIngestNode(context=ros_context, parameter_overrides=[
        Parameter("input_type", value="skeleton3d"), Parameter("body_id", value=3)])
    rig = Rig(ros_context, node)
    try:
        _every_parameter_handled(node)
        assert "followed_topic" in _read_only(node)
        assert node.policy.fixed_id == "3"
        for name, value, attr, expect in (
                ("max_distance", 4.0, "max_distance", 4.0), ("hold_time", 0.2, "hold_time", 0.2),
                ("keep_time", 0.7, "keep_time", 0.7), ("max_jump", 0.3, "max_jump", 0.3),
                ("max_bodies", 3, "max_bodies", 3), ("occluded_keep_time", 3.0, "occluded_keep_time", 3.0),
                ("occlusion_width", 0.5, "occlusion_width", 0.5),
                ("field_of_view", 90.0, "field_of_view", math.radians(90.0)),
                ("body_id", "abcde", "fixed_id", "abcde"), ("body_id", -1, "fixed_id", "")):
            assert set_param(node, name, value).successful, name
            assert getattr(node.policy, attr) == pytest.approx(expect) if isinstance(expect, float) \
                else getattr(node.policy, attr) == expect, name
        node.policy.current = "7"                        # the followed body survives a change
        assert set_param(node, "robot_yaw", 0.5).successful and node._policy_cfg["robot_yaw"] == 0.5
        assert node.policy.current == "7"
        assert_rejected(node, "body_selection", "fixed", "needs a body id")
        assert set_param(node, "body_id", 7).successful
        assert set_param(node, "body_selection", "fixed").successful and node.policy.mode == "fixed"
        assert_rejected(node, "body_selection", "engaged", "needs input_type ros4hri")
        assert_rejected(node, "hold_time", -1.0, "out of range")
        assert_rejected(node, "field_of_view", 400.0, "out of range")
        assert_rejected(node, "body_id", 2.5, "string or an integer")
    finally:
        rig.close()


# -- interaction_inference ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return sample_model_files(tmp_path_factory.mktemp("models"), ("punch_right_high", "kick_left_low"), 2,
                              pm_im={"n_states": 8}, ppca_im={"tau": 5, "n_components": 4},
                              hmm_ppca_im={"n_states": 4, "n_components": 2, "n_iter": 4})


@pytest.fixture
def inference(ros_context, models):
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    node = InteractionInferenceNode(context=ros_context,
                                    parameter_overrides=[Parameter("model", value=str(models["pm_im"]))])
    rig = Rig(ros_context, node)
    yield rig
    rig.close()


def _postures(n=20):
    from interaction_learning.bagio import read_demonstration_bag
    demo = read_demonstration_bag(HELD_OUT)
    out = []
    for row in demo.opponent[:3 * n:3]:          # 30 Hz -> 10 Hz
        p = AgentPosture()
        p.tracking_state = AgentPosture.TRACKING_TRACKED
        p.joint_names = list(sk.ANGLE_NAMES)
        p.angles = row.tolist()
        out.append(p)
    return out


def test_model_parameter_loads_and_rejects(inference, models):
    node = inference.node
    _every_parameter_handled(node)
    assert node.engine.algorithm == "pm_im"
    assert set_param(node, "model", str(models["ppca_im"])).successful
    assert node.engine.algorithm == "ppca_im" and node.engine.path == str(models["ppca_im"])
    reason = assert_rejected(node, "model", "/nonexistent.npz", "/nonexistent.npz")
    assert "no such" in reason.lower() or "not found" in reason.lower() or "exist" in reason.lower()
    assert node.engine.path == str(models["ppca_im"])          # the running model is kept


def test_load_model_service_keeps_the_parameter_in_sync(inference, models):
    from interaction_msgs.srv import LoadModel
    node = inference.node
    client = inference.helper.create_client(LoadModel, "/interaction_inference/load_model")
    assert client.wait_for_service(timeout_sec=5.0)
    fut = client.call_async(LoadModel.Request(path=str(models["ppca_im"])))
    assert inference.until(fut.done, 10.0)
    assert fut.result().success, fut.result().message
    assert node.get_parameter("model").value == str(models["ppca_im"])
    assert node.engine.algorithm == "ppca_im"
    assert not node.has_parameter("response") and node.algorithm_params == {}    # PM-IM's went with it
    fut = client.call_async(LoadModel.Request(path=str(models["hmm_ppca_im"])))
    assert inference.until(fut.done, 10.0) and fut.result().success, fut.result().message
    assert node.get_parameter("response_smoothing").value == node.engine.library.model.response_smoothing
    fut = client.call_async(LoadModel.Request(path="/nonexistent.npz"))
    assert inference.until(fut.done, 10.0)
    assert not fut.result().success and "kept the running model" in fut.result().message
    assert node.get_parameter("model").value == str(models["hmm_ppca_im"])
    assert node.has_parameter("response_smoothing")                    # kept with the running model


def test_algorithm_parameter_checks_the_running_model(inference):
    node = inference.node
    assert_rejected(node, "algorithm", "ppca_im", "pm_im")
    assert_rejected(node, "algorithm", "bogus", "one of")
    assert set_param(node, "algorithm", "pm_im").successful
    assert node.algorithm == "pm_im"


def test_behavior_parameter_fixes_the_behaviour(inference):
    node = inference.node
    got = inference.listen(InteractionResponse, "interaction/response")
    assert_rejected(node, "behavior", "nosuch", "nosuch")
    assert set_param(node, "behavior", "punch_right_high").successful
    assert inference.until(lambda: node.pub_response.get_subscription_count() > 0)
    for p in _postures(15):                     # a kick: automatic selection would say kick
        node.on_posture(p)
    assert inference.until(lambda: len(got) >= 15)
    assert {r.behavior for r in got} == {"punch_right_high"}


def _other_value(p, current):
    """A valid value of Param ``p`` unlike ``current`` (as a ROS parameter value)."""
    if p.choices:
        return next(c for c in p.choices if c != current)
    if p.kind == "bool":
        return not current
    lo = p.low if p.low is not None else current - 1
    hi = p.high if p.high is not None else current + 1
    conv = float if p.kind == "float" else int
    return conv(lo if abs(current - lo) > abs(current - hi) else hi)


def _bad_values(p, name):
    """(value, part of the reason) pairs the node must refuse for Param ``p``."""
    bad = []
    if p.choices:
        bad.append(("bogus", "one of"))
    if p.kind in ("int", "float"):
        bad.append(("text", "type"))                                    # rclpy: wrong type
        if p.high is not None:
            bad.append((float(p.high) + 1.0 if p.kind == "float" else int(p.high) + 1, "range"))
        if p.low is not None:
            bad.append((float(p.low) - 1.0 if p.kind == "float" else int(p.low) - 1, "range"))
    if p.kind == "str" or p.kind == "bool":
        bad.append((3.5, "type"))
    return bad


def _responses(inference, node, postures):
    """The published responses' positions for ``postures`` fed from a reset model state."""
    got = inference.listen(InteractionResponse, "interaction/response")
    assert inference.until(lambda: node.pub_response.get_subscription_count() > 0)
    inference.spin(0.2)
    node.engine.reset()
    for p in postures:
        node.on_posture(p)
    assert inference.until(lambda: len(got) >= len(postures)), len(got)
    return np.array([r.positions for r in got[:len(postures)]])


def test_every_runtime_param_of_every_algorithm_is_a_ros_parameter(inference, models):
    """For each registered algorithm: its `Param(runtime=True)` are exactly the node's algorithm
    parameters (declared by a model swap, the old ones undeclared), with the model's value, the
    help and range in the descriptor; setting each changes the responses exactly as a model
    file loaded with that value answers (the running stepper took it), and bad values (out of
    range, not a choice, wrong type) are refused with the reason."""
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.models import algorithm_names, get_algorithm
    node = inference.node
    postures = _postures(15)
    assert set(models) == set(algorithm_names())
    node_own = {"model", "algorithm", "behavior", "diagnostics_period"}
    for algorithm in algorithm_names():
        assert set_param(node, "model", str(models[algorithm])).successful
        assert node.engine.algorithm == algorithm
        runtime = [p for p in get_algorithm(algorithm).PARAMS if p.runtime]
        names = {(p.name if p.name not in node_own else f"{algorithm}.{p.name}"): p for p in runtime}
        declared = set(node.algorithm_params)
        assert declared == set(names), (algorithm, declared)
        for other in algorithm_names():        # no other algorithm's parameter lingers
            for q in get_algorithm(other).PARAMS:
                if q.runtime and q.name not in names:
                    assert not node.has_parameter(q.name), (algorithm, q.name)
        _every_parameter_handled(node)
        for name, p in names.items():
            model = node.engine.library.model
            assert node.get_parameter(name).value == getattr(model, p.name), name
            desc = node.describe_parameter(name)
            assert p.help.split()[0] in desc.description and not desc.read_only, desc
            if p.kind == "float" and p.high is not None:
                (r,) = desc.floating_point_range
                assert (r.from_value, r.to_value) == (p.low, p.high), r
            if p.choices:
                assert all(str(c) in desc.description for c in p.choices), desc.description
            before = _responses(inference, node, postures)
            new = _other_value(p, node.get_parameter(name).value)
            stepper = node.engine.predictor.stepper
            assert set_param(node, name, new).successful, (name, new)
            assert getattr(node.engine.library.model, p.name) == new
            assert node.engine.predictor.stepper is stepper          # taken in place, state kept
            after = _responses(inference, node, postures)
            assert not np.allclose(before, after), f"{algorithm} {name}={new!r} changed no response"
            # Exactly what a model loaded with that value answers:
            ref = InteractionEngine.load(models[algorithm], overrides={p.name: new})
            expected = np.array([ref.step(q.joint_names, q.angles).mean for q in postures])
            np.testing.assert_allclose(after, expected, rtol=1e-9, atol=1e-12)
            for bad, reason in _bad_values(p, name):
                assert_rejected(node, name, bad, reason)
            assert getattr(node.engine.library.model, p.name) == new       # a refusal changes nothing
    # The swap declared the new model's values: back to pm_im, the file's `response` again.
    assert set_param(node, "model", str(models["pm_im"])).successful
    assert node.get_parameter("response").value == get_algorithm("pm_im")().response
    assert not node.has_parameter("response_smoothing")


def test_algorithm_parameters_given_at_start_up_override_the_file(ros_context, models):
    """`-p response:=map` (or a parameter file) at start-up sets the loaded model's value; a bad
    one stops the node with the reason."""
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    node = InteractionInferenceNode(context=ros_context, parameter_overrides=[
        Parameter("model", value=str(models["hmm_ppca_im"])), Parameter("response_smoothing", value=0.8)])
    try:
        assert node.get_parameter("response_smoothing").value == 0.8
        assert node.engine.library.model.response_smoothing == 0.8
        assert node.engine.predictor.stepper._smoothing == 0.8
    finally:
        node.destroy_node()
    with pytest.raises(ValueError, match="response"):
        InteractionInferenceNode(context=ros_context, parameter_overrides=[
            Parameter("model", value=str(models["pm_im"])), Parameter("response", value="bogus")])


def test_behavior_change_keeps_the_algorithm_parameters(inference):
    node = inference.node
    assert set_param(node, "response", "map").successful
    assert set_param(node, "behavior", "kick_left_low").successful
    assert node.get_parameter("response").value == "map" == node.engine.library.model.response
    assert node.engine.predictor.stepper.response_rule == "map"


def test_inference_topics_read_only_and_diagnostics_period(inference):
    from diagnostic_msgs.msg import DiagnosticArray
    node = inference.node
    assert _read_only(node) == ["behaviors_topic", "contact_topic", "delay_topic", "forecast_topic",
                                "input_topic", "max_abs_angle", "max_abs_position", "response_topic"]
    for name in _read_only(node):
        assert_rejected(node, name, "x", "read-only")
    got = inference.listen(DiagnosticArray, "/diagnostics")
    assert set_param(node, "diagnostics_period", 0.1).successful
    inference.spin(1.0)
    assert len(got) >= 5, len(got)                     # 1 s at the default period: at most 1


# -- retarget ---------------------------------------------------------------------------------------
@pytest.fixture
def retarget(ros_context):
    from nao_retarget.nodes.retarget import RetargetNode
    rig = Rig(ros_context, RetargetNode(context=ros_context))
    yield rig
    rig.close()


def _response(angles=None):
    r = InteractionResponse()
    r.joint_names = list(sk.ANGLE_NAMES)
    r.positions = (np.zeros(len(sk.ANGLE_NAMES)) if angles is None else angles).tolist()
    r.header.stamp.sec = 1
    return r


def test_retarget_ik_settings_take_effect(retarget):
    node = retarget.node
    _every_parameter_handled(node)
    q = node.q.copy()
    for name, value, check in (
            ("hand_weight", 0.5, lambda: node.ik.weights["left_hand"] == 0.5 == node.ik.weights["right_hand"]),
            ("foot_weight", 0.3, lambda: node.ik.weights["left_foot"] == 0.3),
            ("head_weight", 0.7, lambda: node.ik.weights["head"] == 0.7),
            ("orientation_weight", 0.2, lambda: node.ik.orientation_weights["head"] == 0.2),
            ("arm_scale", 0.004, lambda: node.mapping.scales["arm"] == 0.004),
            ("leg_scale", 0.003, lambda: node.mapping.scales["leg"] == 0.003),
            ("head_scale", 0.005, lambda: node.mapping.scales["head"] == 0.005),
            ("max_iterations", 3, lambda: node.ik.max_iterations == 3),
            ("damping", 0.01, lambda: node.ik.damping == 0.01)):
        assert set_param(node, name, value).successful, name
        assert check(), name
    assert np.array_equal(node.q, q)                   # a change never moves the robot
    assert_rejected(node, "hand_weight", -1.0, "range")
    assert_rejected(node, "max_iterations", 0, "range")


def test_retarget_velocity_scale_takes_effect(retarget):
    node = retarget.node
    fast = node.safety.max_speed.copy()
    assert set_param(node, "velocity_scale", 0.1).successful
    assert np.allclose(node.safety.max_speed, fast * 0.1 / 0.5)
    # The filter now limits a step to 0.1 of NAO's velocity limits.
    q0 = node.q.copy()
    node.on_response(_response(np.full(len(sk.ANGLE_NAMES), 0.8)))
    assert np.all(np.abs(node.q - q0) <= node.safety.max_speed * 0.1 + 1e-9)


def test_retarget_lead_takes_effect_on_the_arms_only(retarget, ros_context):
    """lead set at run time: the same responses give head and arm commands further along their
    motion than a twin node without lead, and the same legs."""
    from nao_retarget import nao_model as nm
    from nao_retarget.nodes.retarget import RetargetNode
    node = retarget.node
    assert set_param(node, "lead", 0.2).successful and node.lead.lead == 0.2
    assert_rejected(node, "lead", 2.0, "range")
    twin = RetargetNode(context=ros_context)
    try:
        up = np.isin(nm.JOINT_NAMES, nm.UPPER_BODY_JOINTS)
        k = sk.ANGLE_NAMES.index("RightForeArm.z")       # the right elbow
        for step in range(8):              # an elbow motion at 30 Hz (wall clock: the filter's)
            a = np.zeros(len(sk.ANGLE_NAMES))
            a[k] = 0.02 * step
            for n in (node, twin):
                n.on_response(_response(a))
            time.sleep(1 / 30)
        d = np.abs(twin.q - node.q)
        # The arms are further along; the legs differ only by the two calls' few microseconds of
        # wall clock in the filter's acceleration bound.
        assert d[up].max() > 0.01 and d[up].max() > 20 * d[~up].max(), d
    finally:
        twin.destroy_node()
    assert set_param(node, "lead", 0.0).successful and node.lead.lead == 0.0


def test_retarget_timeout_and_rest_rate_take_effect(retarget):
    from sensor_msgs.msg import JointState
    node = retarget.node
    got = retarget.listen(JointState, "nao/joint_commands")
    assert retarget.until(lambda: node.pub.get_subscription_count() > 0)
    assert set_param(node, "timeout", 5.0).successful
    for _ in range(10):                             # away from rest (acceleration limited)
        node.on_response(_response(np.full(len(sk.ANGLE_NAMES), 0.3)))
    assert not np.allclose(node.q, node.safety.rest, atol=1e-3)
    retarget.spin(1.5)                              # default 1 s would have gone to rest
    assert len(got) == 10
    assert set_param(node, "rest_rate", 50.0).successful
    assert node.timer.timer_period_ns == int(1e9 / 50.0)
    assert set_param(node, "timeout", 0.1).successful
    retarget.spin(0.6)
    # Moving to rest: commands again, ending at the rest posture. How many steps it takes depends
    # on how far the ten responses above got in their microseconds of wall clock (the filter's
    # clock), so the count is not the check.
    assert len(got) > 10
    rest = np.array(got[-1].position)
    assert np.allclose(rest, node.safety.rest, atol=1e-6), np.abs(rest - node.safety.rest).max()


def test_retarget_outputs_switch_at_run_time(retarget):
    from visualization_msgs.msg import MarkerArray
    node = retarget.node
    retarget.assert_parameter_toggles_publisher("publish_trajectory", "/nao/joint_trajectory")
    got = retarget.listen(MarkerArray, "nao/retarget_markers")
    assert set_param(node, "publish_markers", True).successful
    assert set_param(node, "frame_id", "l_sole").successful
    assert_rejected(node, "frame_id", "", "frame")
    assert retarget.until(lambda: node.pub_markers.get_subscription_count() > 0)
    node.on_response(_response())
    assert retarget.until(lambda: len(got) > 0)
    assert {m.header.frame_id for m in got[0].markers} == {"l_sole"}
    stamp = got[0].markers[0].header.stamp
    assert abs(stamp.sec - node.get_clock().now().nanoseconds / 1e9) < 5   # node clock, not the message's
    assert _read_only(node) == ["balance", "com_margin", "contact_topic", "input_topic", "interface",
                                "markers_topic", "output_topic", "partner_frame", "partner_topic",
                                "robot_frame", "trajectory_topic"]
    for name in _read_only(node):
        assert_rejected(node, name, "x", "read-only")


def test_retarget_publishes_robot_description_latched(retarget):
    from std_msgs.msg import String
    got = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    retarget.helper.create_subscription(String, "robot_description", got.append, qos)   # joins late
    assert retarget.until(lambda: got, 5.0)
    installed = INSTALL / "nao_retarget" / "share" / "nao_retarget" / "urdf" / "nao.urdf"
    assert got[0].data == installed.read_text()
    assert "<robot name=" in got[0].data


# -- nao_sim ----------------------------------------------------------------------------------------
@pytest.fixture
def sim(ros_context):
    from nao_sim_bridge.nodes.nao_sim import NaoSimNode
    rig = Rig(ros_context, NaoSimNode(context=ros_context, parameter_overrides=[
        Parameter("realtime", value=False), Parameter("publish_rate", value=100.0)]))
    yield rig
    rig.close()


def test_sim_floating_and_timestep_take_effect(sim):
    node = sim.node
    _every_parameter_handled(node)
    nq_floating = node.sim.model.nq
    assert set_param(node, "floating", False).successful
    assert not node.sim.floating and node.sim.model.nq == nq_floating - 7      # no free joint
    assert set_param(node, "timestep", 0.001).successful
    assert node.sim.model.opt.timestep == 0.001
    assert set_param(node, "floating", True).successful
    assert node.sim.floating and node.sim.model.opt.timestep == 0.001
    assert_rejected(node, "timestep", 1.0, "range")


def test_sim_stepping_parameters_take_effect(sim):
    node = sim.node
    assert set_param(node, "command_interpolation", 0.0).successful
    assert node.interpolation == 0.0
    assert set_param(node, "steps_per_tick", 3).successful
    t0 = node.sim.time
    node.tick()
    assert node.sim.time == pytest.approx(t0 + 3 * node.sim.model.opt.timestep)
    assert set_param(node, "realtime", True).successful
    t0, w0 = node.sim.time, time.monotonic()
    time.sleep(0.2)
    node.tick()
    # Paced by the wall clock (not 3 steps = 6 ms; catch-up may be capped per tick).
    assert node.sim.time - t0 > 0.1
    assert set_param(node, "publish_rate", 25.0).successful
    assert node.timer.timer_period_ns == int(1e9 / 25.0)


def test_sim_clock_and_tf_switch_at_run_time(sim):
    from nao_sim_bridge.nodes import nao_sim as mod
    node = sim.node
    sim.assert_parameter_toggles_publisher("publish_clock", "/clock")
    if mod.TFMessage is None:
        assert node.pub_tf is None and node._said_no_tf      # said so once, runs on
        return
    sim.assert_parameter_toggles_publisher("publish_tf", "/tf", on_at_start=True)


def test_sim_snapshot_parameters_take_effect(sim, tmp_path):
    from std_srvs.srv import Trigger
    node = sim.node
    assert_rejected(node, "snapshot_dir", "", "folder")
    for name, value in (("snapshot_dir", str(tmp_path / "snaps")), ("snapshot_width", 96),
                        ("snapshot_height", 64), ("warn_period", 0.5)):
        assert set_param(node, name, value).successful
    assert node.warn_period == 0.5
    res = node.on_snapshot(Trigger.Request(), Trigger.Response())
    if not res.success:
        pytest.skip(f"no OpenGL context for rendering here: {res.message}")
    from PIL import Image
    assert res.message.startswith(str(tmp_path / "snaps"))
    assert Image.open(res.message).size == (96, 64)
    for name in _read_only(node):
        assert_rejected(node, name, "x", "read-only")
    assert _read_only(node) == ["command_topic", "gravity_compensation", "interface", "odom_topic",
                                "state_topic", "trajectory_topic"]


# -- interaction_markers ---------------------------------------------------------------------------
def test_markers_parameters_take_effect(ros_context):
    from visualization_msgs.msg import MarkerArray
    from interaction_learning.nodes.interaction_markers import InteractionMarkersNode
    rig = Rig(ros_context, InteractionMarkersNode(context=ros_context))
    try:
        node = rig.node
        _every_parameter_handled(node)
        got = rig.listen(MarkerArray, "interaction/markers")
        assert rig.until(lambda: node.pub.get_subscription_count() > 0)
        posture = _postures(1)[0]

        def points():
            n = len(got)
            node.on_observed(posture)
            assert rig.until(lambda: len(got) > n)
            m = got[-1].markers[1]
            return m.header.frame_id, np.array([[p.x, p.y, p.z] for p in m.points])
        frame, p0 = points()
        assert frame == "world" and p0.shape == (len(sk.JOINTS), 3)
        assert 0.6 < p0[:, 0].mean() < 1.8                  # the partner stands in front of the robot
        assert p0[:, 2].max() == pytest.approx(1.5, abs=0.3)  # an adult's head height, z up
        assert set_param(node, "partner_pose", [3.0, 1.0, math.pi]).successful
        assert set_param(node, "frame_id", "map").successful
        frame, p1 = points()
        assert frame == "map"
        assert np.allclose(p1 - p0, [1.8, 1.0, 0.0], atol=1e-9)
        assert set_param(node, "scale", 0.5).successful
        _, p2 = points()
        assert p2[:, 2].max() == pytest.approx(p1[:, 2].max() / 2, rel=1e-6)
        assert_rejected(node, "partner_pose", [1.0, 2.0], "pose")
        assert set_param(node, "response_pose", [0.0, -2.0, 0.0]).successful
        assert node.poses["response"] == [0.0, -2.0, 0.0]
        for name in _read_only(node):
            assert_rejected(node, name, "x", "read-only")
    finally:
        rig.close()


def test_sim_tf_matches_the_simulated_links(sim):
    """world -> torso -> ... -> l_sole composed from the published tf equals MuJoCo's own pose of
    the l_sole site: the tree is the URDF's and the transforms are the simulated robot's."""
    from nao_sim_bridge.nodes import nao_sim as mod
    if mod.TFMessage is None:
        pytest.skip("tf2_msgs is not installed (../shared/ros2_tools builds it): no tf to check")
    import mujoco
    from scipy.spatial.transform import Rotation
    node = sim.node
    dyn = sim.listen(mod.TFMessage, "tf")
    static = []
    sim.helper.create_subscription(mod.TFMessage, "tf_static", static.append, QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE))
    node.sim.set_command(["LKneePitch", "LAnklePitch", "LHipPitch"], [0.6, -0.3, -0.3])
    node.sim.step(200)
    assert sim.until(lambda: dyn and static, 5.0)
    node.destroy_timer(node.timer)          # hold the simulation still while comparing
    mujoco.mj_kinematics(node.sim.model, node.sim.data)
    node.publish_state()
    n = len(dyn)
    assert sim.until(lambda: len(dyn) > n, 5.0)
    edges = {t.child_frame_id: t for m in (dyn[-1], static[-1]) for t in m.transforms}
    frame, T = "l_sole", np.eye(4)
    while frame != "world":
        t = edges[frame].transform
        M = np.eye(4)
        M[:3, :3] = Rotation.from_quat([t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w]).as_matrix()
        M[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
        T = M @ T
        frame = edges[frame].header.frame_id
    site = mujoco.mj_name2id(node.sim.model, mujoco.mjtObj.mjOBJ_SITE, "l_sole")
    assert np.allclose(T[:3, 3], node.sim.data.site_xpos[site], atol=1e-6)
    # (orientation to 1e-5: MuJoCo renormalises the free joint's quaternion, qpos keeps it as integrated)
    assert np.allclose(T[:3, :3], node.sim.data.site_xmat[site].reshape(3, 3), atol=1e-5)


# -- teach ------------------------------------------------------------------------------------
def test_teach_parameters_take_effect_or_are_read_only(ros_context, tmp_path):
    """Every teach parameter: read-only ones refused, the others set at run time take effect
    (the next session's segmenter, demonstrator choice, training process) or are refused with
    the reason when out of range."""
    import numpy as np
    from interaction_learning.nodes.teach import SEG_PARAMS, TeachNode
    node = TeachNode(context=ros_context, parameter_overrides=[
        Parameter("library_dir", value=str(tmp_path / "lib")),
        Parameter("model_dir", value=str(tmp_path / "models"))])
    rig = Rig(ros_context, node)
    try:
        _every_parameter_handled(node)
        assert _read_only(node) == ["input_topic", "input_type", "library_dir", "model_dir",
                                    "summary_topic"]
        assert_rejected(node, "up_rotation", [0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0],
                        "read-only")
        for name in ("input_topic", "input_type", "library_dir", "model_dir", "summary_topic"):
            assert_rejected(node, name, "other", "read-only")
        for name, value in (("inference_node", "/robot1/interaction_inference"),
                            ("algorithm", "pm_im"), ("rate", 30.0), ("algorithm_params", '{"tau": 3}'),
                            ("min_confidence", 0.3), ("demonstrator_spot", [0.8, 0.1]),
                            ("min_repetitions", 5), ("max_duration", 120.0), ("leave_gap", 0.5),
                            ("train_timeout", 60.0), ("summary_period", 1.0)):
            assert set_param(node, name, value).successful, name
            assert getattr(node, name) == value, name
        for name, default, lo, hi, _ in SEG_PARAMS:
            v = (lo + hi) / 2 if name not in ("high", "low") else {"high": 0.6, "low": 0.15}[name]
            assert set_param(node, f"seg_{name}", v).successful
        seg = node._segmenter()
        assert seg.high == 0.6 and seg.low == 0.15 and seg.merge_s == 5.0
        assert_rejected(node, "seg_high", 1.5, "out of range")
        assert_rejected(node, "algorithm", "nope", "must be one of")
        assert set_param(node, "partner_to_robot", [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]).successful
        np.testing.assert_allclose(node.to_robot.apply(np.zeros((1, 3))), [[1.0, 0.0, 0.0]])
        assert_rejected(node, "partner_to_robot", [0.0] * 7, "partner_to_robot")
    finally:
        rig.close()
