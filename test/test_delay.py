"""The lag estimator (interaction_learning.delay) recovers known delays on synthetic signals."""
import numpy as np
import pytest

from interaction_learning.delay import TrackingLag, estimate_lag, lookahead_s_from_budget, resample


@pytest.mark.parametrize("true_lag", [0.0, 0.05, 0.137, 0.3])
def test_estimate_lag_recovers_a_known_delay(true_lag):
    rng = np.random.default_rng(0)
    dt = 0.01
    t = np.arange(0, 6, dt)
    # three joints, smooth random motions (a sum of sines), the second a delayed, noisy copy
    f = rng.uniform(0.3, 1.5, (3, 4))
    ph = rng.uniform(0, 2 * np.pi, (3, 4))

    def sig(tt):
        return np.sin(2 * np.pi * f[None] * tt[:, None, None] + ph[None]).sum(axis=2)
    x = sig(t)
    y = 0.8 * sig(t - true_lag) + rng.normal(0, 0.02, x.shape)
    lag, corr = estimate_lag(x, y, dt, max_lag=0.6)
    assert abs(lag - true_lag) < 0.004 and corr > 0.9
    lag2, _ = estimate_lag(y, x, dt, max_lag=0.6)       # the other way round: negative
    assert abs(lag2 + true_lag) < 0.004


def test_nothing_moving_is_nan_and_resample_interpolates():
    lag, corr = estimate_lag(np.ones((50, 2)), np.ones((50, 2)), 0.01)
    assert np.isnan(lag) and np.isnan(corr)
    out = resample([0.0, 1.0, 3.0], np.array([[0.0], [1.0], [5.0]]), [0.5, 2.0, 4.0])
    np.testing.assert_allclose(out[:, 0], [0.5, 3.0, 5.0])


def test_tracking_lag_online_from_irregular_stamps():
    rng = np.random.default_rng(1)
    est = TrackingLag(window=3.0, dt=0.01, max_lag=0.5)
    assert est.estimate() is None
    lag = 0.15
    q = lambda s: np.array([0.4 * np.sin(2.1 * s), 0.3 * np.sin(3.3 * s + 1), 0.0])
    for s in np.cumsum(rng.uniform(0.025, 0.04, 200)):        # commands ~30 Hz, jittered
        est.add_command(s, q(s))
    for s in np.arange(0.0, 6.5, 0.01):                        # states at 100 Hz, lagging
        est.add_state(s, q(s - lag))
    got, corr = est.estimate()
    assert abs(got - lag) < 0.01 and corr > 0.95


def test_lookahead_s_from_budget_sums_and_clips():
    assert lookahead_s_from_budget(0.03, 0.15) == pytest.approx(0.18)
    assert lookahead_s_from_budget(None, 0.2) == pytest.approx(0.2)
    assert lookahead_s_from_budget(0.5, 2.0, max_lookahead_s=1.0) == 1.0
    assert lookahead_s_from_budget(-0.2, None) == 0.0


def test_wrist_lag_of_a_replay_on_the_run_clock():
    """analysis.wrist_lag: the demonstrator's bag stamps are put on the run's clock by the
    observations' delivery, then the robot's recorded hands are cross-correlated with them."""
    from types import SimpleNamespace as NS
    from builtin_interfaces.msg import Time
    from interaction_learning import analysis
    from interaction_ros.topics import NAO_JOINT_STATES, OBSERVED, bag_topic
    from interaction_ros.stamps import ns_to_stamp
    bag_t0, run_t0, lag = 1_000 * 10**9, 5_000 * 10**9, 0.18
    hands = lambda s: np.array([np.sin(2.3 * s), np.cos(1.7 * s), 0.2 * np.sin(4.1 * s), 0, 0, 0.1])
    demo_t = np.arange(0, 5, 1 / 30)
    demo = NS(demonstrator_stamps_ns=(bag_t0 + demo_t * 1e9).astype(np.int64),
              demonstrator=np.stack([hands(s) for s in demo_t]))

    def msg(stamp_ns, pos=()):
        return NS(header=NS(stamp=ns_to_stamp(int(stamp_ns), Time)), position=list(pos))
    # observations every 0.1 s, delivered 2 ms after the replay put the frame out
    obs = [(run_t0 + int(s * 1e9) + 2_000_000, msg(bag_t0 + s * 1e9)) for s in np.arange(0, 5, 0.1)]
    states = [(run_t0 + int(s * 1e9), msg(run_t0 + s * 1e9, hands(s - lag))) for s in np.arange(0, 5, 0.01)]
    data = {bag_topic(OBSERVED): obs, bag_topic(NAO_JOINT_STATES): states}
    out = analysis.wrist_lag(data, [("x", "trial", run_t0 * 1e-9, run_t0 * 1e-9 + 5)], lambda b: demo,
                             lambda js: np.reshape(js.position, (2, 3)), lambda a: a.reshape(2, 3))
    assert abs(out["trial"]["wrist_lag_ms"] - 1e3 * lag + 2) < 4 and out["trial"]["wrist_lag_corr"] > 0.95
