"""One bad frame never poisons inference; absurd values are refused at ingest, inference and
training with a message naming the field (issue 13, defects 3 and 4)."""
import io
import contextlib

import numpy as np
import pytest
from rclpy.parameter import Parameter

from conftest import MARTIAL_ARTS, driver_and_executor, sample_model_files, spin_until
from interaction_learning import skeleton as sk
from interaction_learning.inference import InteractionEngine, StateReset
from interaction_learning.ingest import FrameRejected, SkeletonIngestor

BEHAVIORS = ["punch_right_high", "kick_left_low"]
HELD_OUT = MARTIAL_ARTS / "kick_left_low_03"


@pytest.fixture(scope="module")
def small_models(tmp_path_factory):
    """Small PM-IM and PPCA-IM libraries (seconds to train)."""
    return sample_model_files(tmp_path_factory.mktemp("small_models"), BEHAVIORS, 2,
                              pm_im=dict(n_states=8, n_iter=10), ppca_im=dict(tau=5, n_components=5))


def _frames():
    from interaction_learning.bagio import read_demonstration_bag
    _, _, B = read_demonstration_bag(HELD_OUT).aligned(10.0)
    return B


def _run(engine, frames):
    out = []
    for b in frames:
        out.append(engine.step(sk.ANGLE_NAMES, b).mean.copy())
    return np.array(out)


@pytest.mark.parametrize("algo", ["pm_im", "ppca_im"])
@pytest.mark.parametrize("value", [1e200, 1e300, -1e250, 1e15])
def test_an_absurd_frame_is_refused_naming_the_joint_and_the_stream_goes_on(small_models, algo, value):
    B = _frames()
    clean = _run(InteractionEngine.load(small_models[algo]), B)
    eng = InteractionEngine.load(small_models[algo])
    first = _run(eng, B[:20])
    bad = B[20].copy()
    bad[sk.ANGLE_NAMES.index("LeftArm.x")] = value
    with pytest.raises(ValueError, match=r"'LeftArm.x'.*max_abs_angle"):
        eng.step(sk.ANGLE_NAMES, bad)
    rest = _run(eng, B[20:])
    assert np.all(np.isfinite(rest))
    # The refused frame never reached the model: the answers are those without it.
    np.testing.assert_allclose(np.vstack([first, rest]), clean, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("algo", ["pm_im", "ppca_im"])
@pytest.mark.parametrize("value", [1e200, 1e100, 1e30])
def test_a_frame_that_poisons_the_state_resets_it_cleanly(small_models, algo, value):
    """Plausibility limit off: the absurd frame reaches the model; its state is reset and the
    next valid frames answer exactly as a fresh model does (never NaN until tracking loss)."""
    B = _frames()
    eng = InteractionEngine.load(small_models[algo], max_abs_angle=0)
    _run(eng, B[:20])
    bad = np.full(54, value)
    with pytest.raises(StateReset, match="reset"):
        eng.step(sk.ANGLE_NAMES, bad)
    after = _run(eng, B[21:])
    fresh = _run(InteractionEngine.load(small_models[algo]), B[21:])
    assert len(after) == len(fresh) > 10 and np.all(np.isfinite(after))
    np.testing.assert_allclose(after, fresh, rtol=1e-9, atol=1e-9)


def test_inference_node_answers_normally_after_an_absurd_posture(ros_context, small_models):
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_msgs.msg import AgentPosture, InteractionResponse
    node = InteractionInferenceNode(context=ros_context,
                                    parameter_overrides=[Parameter("model", value=str(small_models["pm_im"]))])
    with driver_and_executor(ros_context, node) as (test, ex):
        got = []
        test.create_subscription(InteractionResponse, "/interaction/response", got.append, 100)
        pub = test.create_publisher(AgentPosture, "/interaction/observed", 100)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0
                          and node.pub_response.get_subscription_count() > 0)
        B = _frames()
        def send(k, angles):
            m = AgentPosture(agent_id="human", role=AgentPosture.ROLE_OPPONENT,
                             tracking_state=AgentPosture.TRACKING_TRACKED,
                             joint_names=list(sk.ANGLE_NAMES), angles=list(map(float, angles)))
            m.header.stamp.sec, m.header.stamp.nanosec = 100 + k // 10, (k % 10) * 100_000_000
            n = node.frames
            pub.publish(m)
            spin_until(ex, lambda: node.frames > n, 2.0, step=0.002)
        for k in range(10):
            send(k, B[k])
        send(10, np.full(54, 1e200))
        for k in range(11, 30):
            send(k, B[k])
        assert spin_until(ex, lambda: len(got) >= 29, 3.0)
        assert node.dropped == 1 and len(got) == 29
        P = np.array([r.positions for r in got])
        assert np.all(np.isfinite(P)) and np.abs(P).max() < 4


@pytest.mark.parametrize("scale,value", [(180 / np.pi, None), (1.0, 1e15), (1.0, 1e300)])
def test_ingest_refuses_degrees_as_radians_and_absurd_values(scale, value):
    names = sk.kinect_angle_names(2)
    ing = SkeletonIngestor(rate=10.0)
    B = _frames()
    frame = B[15] * scale
    if value is not None:
        frame = B[15].copy()
        frame[3] = value
    with pytest.raises(FrameRejected, match=r"beyond the plausibility limit .*max_abs_angle") as exc:
        ing.push(names, frame, 10 ** 18)
    assert exc.value.reason == "implausible"
    assert repr(names[int(np.argmax(np.abs(frame) > 4 * np.pi))]) in str(exc.value)
    if value is None:
        assert "degrees sent as radians?" in str(exc.value)
    # The ingestor is unharmed: a good frame goes through.
    assert len(ing.push(names, B[15], 10 ** 18)) == 1


@pytest.mark.parametrize("how", ["degrees", "1e15", "1e300"])
def test_train_refuses_bags_with_degrees_or_absurd_values(tmp_path, how):
    from interaction_learning.bagio import read_demonstration_bag, write_demonstration_bag
    from interaction_learning.cli.train import main as train
    d = read_demonstration_bag(HELD_OUT)
    opp = d.opponent.copy()
    if how == "degrees":
        opp = np.degrees(opp)
    else:
        opp[7, 12] = float(how)
    bag = write_demonstration_bag(tmp_path / "bad_bag", "kick", 30.0, opp, d.demonstrator,
                                  opponent_times=d.opponent_times, demonstrator_times=d.demonstrator_times)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = train([bag, "--out", str(tmp_path / "m.npz"), "--quiet"])
    msg = err.getvalue().strip()
    assert rc == 2 and len(msg.splitlines()) == 1, msg
    assert "bad_bag" in msg and "/human/joint_states" in msg and "plausibility limit" in msg
    assert not (tmp_path / "m.npz").exists()
