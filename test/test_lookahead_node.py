"""interaction_inference's anticipation at run time (issue 22): the `lookahead` parameter takes
effect (and equals an engine loaded with it: online == offline), bad values are refused,
`lookahead_mode:=auto` follows the delay budget, and the partner forecast is published with the
documented shape. In-process rclpy on a private context."""
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.parameter import Parameter

from interaction_msgs.msg import InteractionResponse, PartnerForecast
from test_ros_params import Rig, _postures, assert_rejected, set_param
from test_ros_params import inference, models  # noqa: F401  (the interaction_inference rig and its models)


def _run(rig, postures):
    got = rig.listen(InteractionResponse, "interaction/response")
    assert rig.until(lambda: rig.node.pub_response.get_subscription_count() > 0)
    rig.node.engine.reset()
    for p in postures:
        rig.node.on_posture(p)
    assert rig.until(lambda: len(got) >= len(postures))
    return np.array([r.positions for r in got])


def test_lookahead_parameter_takes_effect_and_matches_an_offline_engine(inference, models):
    from interaction_learning.inference import InteractionEngine
    node, postures = inference.node, _postures(15)
    plain = _run(inference, postures)
    assert set_param(node, "lookahead", 0.3).successful
    assert node.engine.lookahead_s == pytest.approx(0.3)
    ahead = _run(inference, postures)
    assert not np.allclose(plain, ahead)
    offline = InteractionEngine.load(str(models["pm_im"]))
    offline.set_lookahead_s(0.3)
    rows = np.array([offline.step(p.joint_names, p.angles).mean for p in postures])
    np.testing.assert_allclose(ahead, rows, rtol=0, atol=0)
    assert_rejected(node, "lookahead", 1.5, "range")
    assert_rejected(node, "lookahead_mode", "sometimes", "one of")
    assert set_param(node, "lookahead", 0.0).successful
    np.testing.assert_array_equal(_run(inference, postures), plain)


def test_auto_lookahead_follows_the_delay_budget(inference):
    node = inference.node
    pub = inference.helper.create_publisher(DiagnosticArray, "interaction/delay_budget", 10)
    assert node.sub_delay is None                            # fixed mode: not subscribed
    assert set_param(node, "lookahead_mode", "auto").successful
    assert inference.until(lambda: pub.get_subscription_count() > 0)

    def budget(cmd, lag):
        st = DiagnosticStatus(name="delay_budget", values=[
            KeyValue(key="command_latency_s", value=str(cmd)), KeyValue(key="tracking_lag_s", value=str(lag))])
        pub.publish(DiagnosticArray(status=[st]))
    assert set_param(node, "lookahead", 0.2).successful      # no budget yet: the parameter
    assert node.engine.lookahead_s == pytest.approx(0.2)
    budget(0.03, float("nan"))                               # no tracking lag yet: ignored
    inference.spin(0.3)
    assert node.auto_lookahead_s is None and node.engine.lookahead_s == pytest.approx(0.2)
    budget(0.03, 0.15)
    assert inference.until(lambda: node.auto_lookahead_s is not None)
    assert node.engine.lookahead_s == pytest.approx(0.18)
    assert set_param(node, "lookahead_margin", 0.1).successful
    assert node.engine.lookahead_s == pytest.approx(0.28)
    budget(0.05, 2.0)                                        # clipped at lookahead_max (0.5)
    assert inference.until(lambda: abs(node.engine.lookahead_s - 0.5) < 1e-9)
    assert set_param(node, "lookahead_mode", "fixed").successful
    assert node.engine.lookahead_s == pytest.approx(0.2) and node.sub_delay is None


def test_partner_forecast_is_published_with_its_shape(inference):
    node = inference.node
    got = inference.listen(PartnerForecast, "interaction/partner_forecast")
    assert inference.until(lambda: node.pub_forecast.get_subscription_count() > 0)
    postures = _postures(6)
    for p in postures:
        node.on_posture(p)
    assert inference.until(lambda: len(got) >= 6)
    fc = got[-1]
    nb = len(node.engine.value_names_b)
    assert fc.steps == 5 and list(fc.joint_names) == node.engine.value_names_b     # 0.5 s at 10 Hz
    assert fc.step.sec == 0 and fc.step.nanosec == 100_000_000
    assert len(fc.positions) == len(fc.variances) == 5 * nb
    assert fc.header.stamp == postures[-1].header.stamp and fc.behavior
    mean, var = node.engine.forecast(0.5)
    np.testing.assert_allclose(np.reshape(fc.positions, (5, nb)), mean)
    assert np.all(np.asarray(fc.variances) >= 0)
    assert set_param(node, "forecast_horizon", 0.3).successful
    node.on_posture(postures[0])
    assert inference.until(lambda: len(got) >= 7) and got[-1].steps == 3


def test_delay_monitor_measures_the_stages_and_the_tracking_lag(ros_context):
    """Synthetic commands and joint states 120 ms apart (by stamp), observations and responses:
    the published budget names the tracking lag and the automatic lookahead."""
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import JointState
    from interaction_ros.stamps import ns_to_stamp, seconds_to_ns
    from interaction_learning.nodes.delay_monitor import DelayMonitorNode
    from interaction_msgs.msg import AgentPosture
    node = DelayMonitorNode(context=ros_context, parameter_overrides=[Parameter("period", value=0.1)])
    rig = Rig(ros_context, node)
    try:
        got = rig.listen(DiagnosticArray, "interaction/delay_budget")
        names = ["LShoulderPitch", "RShoulderPitch"]
        t0 = node.get_clock().now().nanoseconds
        clock = [t0]
        node._now_ns = lambda: clock[0]             # receive times: those of a live stream
        events = [(i / 30.0, "cmd") for i in range(120)] + [(i / 100.0, "state") for i in range(400)]
        for s, kind in sorted(events):              # 4 s: 30 Hz commands, 100 Hz states 120 ms behind
            clock[0] = t0 + seconds_to_ns(s)
            if kind == "cmd":
                node.on_command(JointState(name=names, position=[0.5 * np.sin(2.0 * s), 0.3 * np.sin(3.1 * s)]))
            else:
                node.on_state(JointState(name=names[::-1], position=[0.3 * np.sin(3.1 * (s - 0.12)),
                                                                     0.5 * np.sin(2.0 * (s - 0.12))]))
        del node._now_ns
        obs = AgentPosture()
        obs.header.stamp = ns_to_stamp(node.get_clock().now().nanoseconds, Time)
        node.on_observed(obs)
        node.on_response(InteractionResponse(header=obs.header))
        b = node.budget()
        assert abs(b["tracking_lag_s"] - 0.12) < 0.01 and b["tracking_correlation"] > 0.95
        assert 0 <= b["observed_to_response_s"] < 0.1 and 0 <= b["sensor_to_observed_s"] < 0.1
        assert b["lookahead_auto_s"] == pytest.approx(b["tracking_lag_s"] + b["command_latency_s"])
        assert rig.until(lambda: len(got) > 0, 5.0)
        vals = {kv.key: kv.value for kv in got[-1].status[0].values}
        assert abs(float(vals["tracking_lag_s"]) - 0.12) < 0.01
        assert_rejected(node, "window", 0.1, "range")
        assert set_param(node, "max_lag", 0.05).successful        # searched range shrinks: 50 ms cap
        assert node.tracker.max_lag == 0.05
    finally:
        rig.close()


def test_delay_monitor_help(installed_env):
    import subprocess
    from conftest import INSTALL
    exe = INSTALL / "interaction_learning" / "lib" / "interaction_learning" / "delay_monitor"
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60, env=installed_env)
    assert out.returncode == 0 and "delay_budget" in out.stdout and "tracking_lag_s" in out.stdout
