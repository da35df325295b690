"""HMM-PPCA-IM: EM monotone, online == offline, model arrays round trip and validation,
determinism, recovery of known phases and couplings, short data."""
import numpy as np
import pytest

from interaction_learning.models import get_algorithm
from interaction_learning.models.hmm_ppca_im import HMMPPCAIM, partner_features
from interaction_learning.synthetic import demos as synthetic_demos


def _phased_trials(n_trials, rng, T=40, da=3, db=4, noise=0.05):
    """Three phases of random length; in phase k, b = m_k + noise and a = K_k b + c_k."""
    means = np.array([[0, 0, 0, 0], [2, -1, 1, 0], [0, 2, -2, 1]], float)[:, :db]
    K = rng.normal(size=(3, da, db))
    c = rng.normal(size=(3, da))
    trials, phases = [], []
    for _ in range(n_trials):
        cuts = np.sort(rng.integers(8, T - 8, size=2))
        ph = np.searchsorted(cuts, np.arange(T), side="right")
        B = means[ph] + rng.normal(size=(T, db)) * 0.3
        A = np.einsum("tad,td->ta", K[ph], B) + c[ph] + rng.normal(size=(T, da)) * noise
        trials.append((A, B))
        phases.append(ph)
    return trials, phases, (K, c)


def test_registered():
    assert get_algorithm("hmm_ppca_im") is HMMPPCAIM
    assert HMMPPCAIM.title == "HMM-PPCA-IM"


@pytest.mark.parametrize("topology", ["left_right", "ergodic"])
def test_em_objective_never_decreases(topology):
    demos = synthetic_demos(n_behaviors=3, n_trials=5, seed=3)
    m = HMMPPCAIM(n_states=6, n_components=2, topology=topology, n_iter=25, tol=0.0).fit(demos)
    for name, hist in m.log_likelihood_.items():
        assert len(hist) > 3
        gains = np.diff(hist)
        assert np.all(gains >= -1e-9 * np.abs(hist[1:])), (name, gains.min())


def test_converged_only_on_small_nonnegative_gain():
    demos = synthetic_demos(n_behaviors=2, n_trials=4, seed=1)
    m = HMMPPCAIM(n_states=4, n_components=2, n_iter=200, tol=1e-3).fit(demos)
    assert m.converged_
    for hist in m.log_likelihood_.values():
        assert 0.0 <= (hist[-1] - hist[-2]) / 240 < 1e-3


@pytest.mark.parametrize("response_model,smoothing", [("ppca", 0.0), ("state_mean", 0.0),
                                                      ("linear", 0.0), ("state_mean", 0.5),
                                                      ("linear", 0.3)])
def test_online_equals_offline(response_model, smoothing):
    demos = synthetic_demos(n_behaviors=3, n_trials=4, seed=0)
    m = HMMPPCAIM(n_states=5, velocity_lag=2, n_lags=3, response_model=response_model,
                  response_smoothing=smoothing).fit(demos)
    B = demos["b1"][0][1]
    off = m.predict(B)
    st = m.stepper()
    for t, b in enumerate(B):
        ll = st.step(b)
        np.testing.assert_allclose(ll, off["log_likelihoods"][t], rtol=1e-10, atol=1e-9)
        for h in range(3):
            mean, var = st.response(h)
            np.testing.assert_allclose(mean, off["mean"][t, h], rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(var, off["variance"][t, h], rtol=1e-9, atol=1e-12)
    assert off["log_likelihoods"].shape == (len(B), 3)      # answers every frame
    st.reset()                                              # reset restarts the history
    np.testing.assert_allclose(st.step(B[0]), off["log_likelihoods"][0], rtol=1e-10)


def test_response_smoothing_weights_the_state_means_by_the_smoothed_posterior():
    demos = synthetic_demos(n_behaviors=2, n_trials=4, seed=8)
    m = HMMPPCAIM(n_states=5, response_model="state_mean").fit(demos)
    B = demos["b0"][0][1]
    raw = m.predict(B)
    m.set_runtime_params(response_smoothing=0.6)         # read by predict and the stepper only
    sm = m.predict(B)
    np.testing.assert_array_equal(sm["posterior"], raw["posterior"])
    np.testing.assert_array_equal(sm["log_likelihoods"], raw["log_likelihoods"])
    w = raw["posterior"].copy()
    for t in range(1, len(w)):
        w[t] = 0.6 * w[t - 1] + 0.4 * raw["posterior"][t]
    n0 = int(m.n_states_[0])
    expect = w[:, :n0] @ m.online_view().resp_mu[:n0]
    np.testing.assert_allclose(sm["mean"][:, 0], expect, rtol=1e-10, atol=1e-12)
    # smoother: smaller frame-to-frame jumps than the filtered answer
    assert np.abs(np.diff(sm["mean"][:, 0], axis=0)).sum() < \
        np.abs(np.diff(raw["mean"][:, 0], axis=0)).sum()


def test_coupling_ridge_shrinks_the_linear_response_to_the_state_means():
    rng = np.random.default_rng(5)
    trials, _, _ = _phased_trials(10, rng)
    B = trials[0][1]
    kw = dict(n_states=3, n_components=3, velocity_lag=0, response_smoothing=0.0)
    state_mean = HMMPPCAIM(response_model="state_mean", **kw).fit({"x": trials}).predict(B)["mean"]
    err = {}
    for ridge in (0.0, 1e9):
        m = HMMPPCAIM(response_model="linear", coupling_ridge=ridge, **kw).fit({"x": trials})
        err[ridge] = np.sqrt(np.mean((m.predict(B)["mean"][:, 0] - trials[0][0]) ** 2))
        if ridge > 1:
            np.testing.assert_allclose(m.predict(B)["mean"], state_mean, atol=0.05 * B.std())
    assert err[0.0] < 0.3 * err[1e9]       # the real coupling is linear: least squares finds it


def test_partner_features_primed():
    B = np.arange(12.0).reshape(6, 2)
    X = partner_features(B, 2)
    np.testing.assert_array_equal(X[:, :2], B)
    np.testing.assert_array_equal(X[0, 2:], [0, 0])
    np.testing.assert_array_equal(X[1, 2:], B[1] - B[0])
    np.testing.assert_array_equal(X[4, 2:], B[4] - B[2])
    X = partner_features(B, 1, 3)
    assert X.shape == (6, 8)
    np.testing.assert_array_equal(X[4, 2:], np.concatenate([B[4] - B[3], B[4] - B[2], B[4] - B[1]]))
    np.testing.assert_array_equal(X[1, 2:], np.concatenate([B[1] - B[0]] * 3))


def test_recovers_known_phases_and_couplings():
    rng = np.random.default_rng(5)
    trials, phases, (K, c) = _phased_trials(12, rng)
    m = HMMPPCAIM(n_states=3, n_components=3, velocity_lag=0, response_model="ppca").fit(
        {"x": trials[:10]})
    for (A, B), ph in zip(trials[10:], phases[10:]):
        out = m.predict(B)
        state = np.argmax(out["posterior"], axis=1)
        assert np.mean(state == ph) > 0.9                     # left-to-right: same order
        # Away from the switches the response follows the phase's own linear map.
        inner = np.ones(len(ph), bool)
        sw = np.flatnonzero(np.diff(ph)) + 1
        for s in sw:
            inner[max(s - 2, 0): s + 2] = False
        err = out["mean"][inner, 0] - A[inner]
        assert np.sqrt(np.mean(err ** 2)) < 0.25 * A.std()


def test_round_trip_and_validation():
    demos = synthetic_demos(n_behaviors=2, n_trials=3, seed=2)
    for response_model in ("ppca", "state_mean", "linear"):
        m = HMMPPCAIM(n_states=4, response_model=response_model).fit(demos)
        arrays, info = m.to_arrays()
        assert all(isinstance(a, np.ndarray) and a.dtype != object for a in arrays.values())
        m2 = HMMPPCAIM.from_arrays(m.get_params(), arrays, info, 6, 6)
        B = demos["b0"][1][1]
        a, b = m.predict(B), m2.predict(B)
        for k in ("log_likelihoods", "mean", "variance"):
            np.testing.assert_array_equal(a[k], b[k])
    arrays, info = HMMPPCAIM(n_states=4).fit(demos).to_arrays()
    params = HMMPPCAIM(n_states=4).get_params()

    def bad(name, value, match):
        broken = dict(arrays)
        broken[name] = value
        with pytest.raises(ValueError, match=match):
            HMMPPCAIM.from_arrays(params, broken, info, 6, 6)

    bad("means", np.full_like(arrays["means"], np.nan), "'means' contains NaN")
    bad("means", arrays["means"][:, :3], "'means' has shape")
    bad("noise_variance", -arrays["noise_variance"], "'noise_variance' must be positive")
    T = arrays["transmat"].copy()
    T[0, -1] = 0.5
    bad("transmat", T, "transmat")
    bad("n_states", arrays["n_states"].astype(float), "'n_states' must be integer")
    with pytest.raises(ValueError, match="'startprob' is missing"):
        HMMPPCAIM.from_arrays(params, {k: v for k, v in arrays.items() if k != "startprob"},
                              info, 6, 6)
    with pytest.raises(ValueError, match="behaviors"):
        HMMPPCAIM.from_arrays(params, arrays, {"behaviors": []}, 6, 6)


def test_deterministic_with_seed():
    demos = synthetic_demos(n_behaviors=2, n_trials=3, seed=4)
    a = HMMPPCAIM(n_states=4, topology="ergodic", random_state=7).fit(demos).to_arrays()[0]
    b = HMMPPCAIM(n_states=4, topology="ergodic", random_state=7).fit(demos).to_arrays()[0]
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_short_data_caps_states_with_a_warning():
    rng = np.random.default_rng(0)
    trials = [(rng.normal(size=(6, 2)), rng.normal(size=(6, 3))) for _ in range(2)]
    lines = []
    m = HMMPPCAIM(n_states=30).fit({"short": trials}, progress=lines.append)
    assert m.n_states_[0] == 6
    assert any("warning" in s for s in lines)
    assert m.predict(trials[0][1])["mean"].shape == (6, 1, 2)


def test_bad_input_names_the_trial():
    with pytest.raises(ValueError, match="behaviour 'x' trial 1"):
        HMMPPCAIM().fit({"x": [(np.zeros((5, 2)), np.zeros((5, 2))),
                               (np.zeros((5, 2)), np.full((5, 2), np.nan))]})
    with pytest.raises(ValueError, match="n_states"):
        HMMPPCAIM(n_states=0).fit({"x": [(np.zeros((5, 2)), np.zeros((5, 2)))]})


def test_model_file_round_trip(tmp_path):
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import ModelFileError, load_library, save_library
    demos = synthetic_demos(n_behaviors=3, n_trials=3, seed=6)
    lib = InteractionLibrary("hmm_ppca_im", n_states=4).fit(demos)
    path = tmp_path / "m.npz"
    save_library(path, lib, [f"a{i}" for i in range(6)], [f"b{i}" for i in range(6)], 10.0)
    lib2, meta = load_library(path)
    assert meta["algorithm"] == "hmm_ppca_im" and lib2.behaviors_ == ["b0", "b1", "b2"]
    B = demos["b2"][0][1]
    a, b = lib.predict(B), lib2.predict(B)
    for k in ("mean", "variance", "log_likelihoods", "selected"):
        np.testing.assert_array_equal(a[k], b[k])
    assert np.mean(a["selected"][10:40] == 2) > 0.9
    # a corrupted array is refused with the file and the array named
    data = dict(np.load(path, allow_pickle=False))
    data["hmm_ppca_im/noise_variance"] = np.zeros_like(data["hmm_ppca_im/noise_variance"])
    bad = tmp_path / "bad.npz"
    np.savez(bad, **data)
    with pytest.raises(ModelFileError, match="bad.npz.*noise_variance"):
        load_library(bad)


def test_nuisi_recognises_and_beats_the_mean_pose():
    """Real data: two NuiSI v1 interactions, every third repetition held out."""
    from conftest import shared_path
    from interaction_learning.importers import nuisi
    folder = shared_path("mocap", "nuisi", "v1")
    trials = [t for t in nuisi.load_v1(str(folder)) if t.behavior in ("highfive", "wave")]
    train, test = {}, []
    count = {}
    for t in trials:
        i = count[t.behavior] = count.get(t.behavior, -1) + 1
        (test.append(t) if i % 3 == 0 else train.setdefault(t.behavior, []).append(t.features()))
    m = HMMPPCAIM().fit(train)
    names = list(m.behaviors_)
    mean_pose = np.concatenate([A for v in train.values() for A, _ in v]).mean(axis=0)
    err, err_mean, correct, frames = 0.0, 0.0, 0, 0
    for t in test:
        A, B = t.features()
        out = m.predict(B)
        a0, a1 = t.active
        h = names.index(t.behavior)
        evidence = np.cumsum(out["log_likelihoods"], axis=0)[a0:a1]
        correct += int(np.sum(np.argmax(evidence, axis=1) == h))
        frames += a1 - a0
        err += np.sum((out["mean"][a0:a1, h] - A[a0:a1]) ** 2)
        err_mean += np.sum((mean_pose - A[a0:a1]) ** 2)
    assert correct / frames > 0.9
    assert err < 0.7 * err_mean
