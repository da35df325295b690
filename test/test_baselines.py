"""Baselines on synthetic data where the right answer is known."""
import numpy as np
import pytest

from interaction_learning.baselines import (BASELINES, GaussianMixtureRegression, InteractionProMP,
                                            MeanPose, NearestNeighbour, RidgeEmbedding, gmm_em,
                                            primed_embedding)


def _linear_demos(rng, n_trials=4, T=60):
    """A is an exact linear map of the partner's current and previous frame."""
    W0, W1 = rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
    demos = {"x": []}
    for _ in range(n_trials):
        B = np.cumsum(rng.normal(scale=0.3, size=(T, 3)), axis=0)
        Bprev = np.vstack([B[:1], B[:-1]])           # primed history: frame 0 repeated
        demos["x"].append((B @ W0 + Bprev @ W1, B))
    return demos, W0, W1


def test_primed_embedding_repeats_the_first_frame():
    B = np.arange(8.0).reshape(4, 2)
    Z = primed_embedding(B, 2)
    assert Z.shape == (4, 6)
    np.testing.assert_array_equal(Z[0], [0, 1, 0, 1, 0, 1])
    np.testing.assert_array_equal(Z[3], [6, 7, 4, 5, 2, 3])


def test_ridge_recovers_a_linear_map():
    rng = np.random.default_rng(1)
    demos, W0, W1 = _linear_demos(rng)
    m = RidgeEmbedding(tau=1, alpha=1e-8).fit(demos)
    B = np.cumsum(rng.normal(scale=0.3, size=(40, 3)), axis=0)
    A = B @ W0 + np.vstack([B[:1], B[:-1]]) @ W1
    np.testing.assert_allclose(m.predict(B), A, atol=1e-5)


def test_gmr_recovers_a_linear_map():
    rng = np.random.default_rng(2)
    demos, W0, W1 = _linear_demos(rng)
    m = GaussianMixtureRegression(tau=1, n_components=2, n_pca=6, reg_covar=1e-9).fit(demos)
    B = np.cumsum(rng.normal(scale=0.3, size=(40, 3)), axis=0)
    A = B @ W0 + np.vstack([B[:1], B[:-1]]) @ W1
    np.testing.assert_allclose(m.predict(B), A, atol=1e-3)


def test_gmm_em_never_decreases_the_likelihood_and_is_seeded():
    rng = np.random.default_rng(3)
    X = np.vstack([rng.normal(size=(100, 2)), rng.normal(size=(100, 2)) + 5.0])
    w, mu, S, hist = gmm_em(X, 2, reg_covar=1e-6, n_iter=50, tol=0.0, random_state=0)
    assert np.all(np.diff(hist) >= -1e-8 * np.abs(hist[:-1]))
    assert sorted(np.round(mu[:, 0]).tolist()) == [0.0, 5.0]
    np.testing.assert_array_equal(gmm_em(X, 2, random_state=0)[1], gmm_em(X, 2, random_state=0)[1])


def test_nearest_neighbour_and_mean_pose():
    rng = np.random.default_rng(4)
    demos, _, _ = _linear_demos(rng, n_trials=2)
    A, B = demos["x"][0]
    np.testing.assert_allclose(NearestNeighbour(tau=2).fit(demos).predict(B), A)
    mean = np.concatenate([a for a, _ in demos["x"]]).mean(axis=0)
    np.testing.assert_allclose(MeanPose().fit(demos).predict(B[:5]), np.tile(mean, (5, 1)))


def _warped(kind, T, pre, post, amp=1.0, noise=0.005, rng=None):
    """Behaviour ``kind``'s template over phase, played in T frames after ``pre`` rest frames."""
    z = np.linspace(0.0, 1.0, T)
    if kind == 0:
        b = np.stack([np.sin(np.pi * z), 0.3 * np.sin(2 * np.pi * z)], 1) * amp
        a = np.stack([0.8 * np.sin(np.pi * z) * amp, z], 1)
    else:
        b = np.stack([-np.sin(np.pi * z), np.sin(np.pi * z) ** 2], 1) * amp
        a = np.stack([-np.sin(np.pi * z), 1.0 - z], 1) * amp
    pad = lambda x: np.vstack([np.repeat(x[:1], pre, 0), x, np.repeat(x[-1:], post, 0)])  # noqa
    A, B = pad(a), pad(b)
    if rng is not None:
        A, B = A + rng.normal(0, noise, A.shape), B + rng.normal(0, noise, B.shape)
    return A, B


def test_promp_estimates_onset_and_speed_of_a_time_warped_trajectory():
    rng = np.random.default_rng(5)
    demos = {f"k{k}": [_warped(k, int(rng.integers(30, 50)), 0, 0, rng.uniform(0.8, 1.2), rng=rng)
                       for _ in range(8)] for k in (0, 1)}
    m = InteractionProMP(onset_step=1).fit(demos)
    for k in (0, 1):
        A, B = _warped(k, 44, 7, 4, 1.05)            # slower than the mean, late onset
        a, ll, z, onset, dur = m.run_behavior(B, k)
        assert abs(onset[-1] - 7) <= 2 and abs(dur[-1] - 44) / 44 < 0.12
        assert np.sqrt(np.mean((a[20:] - A[20:]) ** 2)) < 0.08
        ans, sel, lls, phase = m.predict_behavior(B)
        assert np.all(sel[20:] == k)                  # recognised from mid-movement on
        assert ans.shape == A.shape and lls.shape == (len(B), 2)


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_every_baseline_answers_every_frame_causally(name):
    rng = np.random.default_rng(6)
    demos = {f"k{k}": [_warped(k, int(rng.integers(25, 35)), 3, 3, rng=rng) for _ in range(4)]
             for k in (0, 1)}
    kw = {"tau": 5} if name in ("nn", "ridge", "gmr") else {}
    m = BASELINES[name](**kw).fit(demos)
    _, B = _warped(1, 30, 4, 2, rng=rng)
    full = m.predict(B)
    assert full.shape == (len(B), 2)
    for t in (1, 9, 23):                               # frame t uses only B[:t+1]
        np.testing.assert_allclose(m.predict(B[:t + 1]), full[:t + 1], atol=1e-9)


def test_bad_input_names_the_trial():
    with pytest.raises(ValueError, match="behaviour 'w' trial 1"):
        RidgeEmbedding().fit({"w": [(np.zeros((5, 2)), np.zeros((5, 3))),
                                    (np.zeros((4, 2)), np.zeros((5, 3)))]})
    with pytest.raises(ValueError, match="NaN"):
        MeanPose().fit({"w": [(np.full((5, 2), np.nan), np.zeros((5, 3)))]})
    m = MeanPose().fit({"w": [(np.zeros((5, 2)), np.zeros((5, 3)))]})
    with pytest.raises(ValueError, match=r"B must be \(frames, 3\)"):
        m.predict(np.zeros((5, 4)))
    with pytest.raises(RuntimeError, match="not fitted"):
        InteractionProMP().predict(np.zeros((5, 3)))
