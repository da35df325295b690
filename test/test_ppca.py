"""PPCA-IM: embedding, EM with missing values, subspace recovery, the two prediction paths."""
import numpy as np
import pytest
from scipy.linalg import subspace_angles

from interaction_learning.models.ppca_im import PPCA, EmbeddingWindow, PPCAInteractionModel, TemporalEmbedding
from interaction_learning.synthetic import demos


def _low_rank(seed=0, S=600, D=20, q=3, noise=0.05):
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(q, D))
    Z = rng.normal(size=(S, q)) @ W + noise * rng.normal(size=(S, D)) + rng.normal(size=D)
    return Z, W


def test_temporal_embedding_eq1():
    B = np.arange(12, dtype=float).reshape(6, 2)
    E = TemporalEmbedding(tau=2).transform(B)
    assert E.shape == (4, 6)
    # row for t=2: [b_2, b_1, b_0]
    np.testing.assert_array_equal(E[0], [4, 5, 2, 3, 0, 1])
    np.testing.assert_array_equal(E[-1], [10, 11, 8, 9, 6, 7])
    with pytest.raises(ValueError, match="too short"):
        TemporalEmbedding(tau=6).transform(B)


def test_embedding_window_matches_batch():
    rng = np.random.default_rng(3)
    B = rng.normal(size=(30, 4))
    batch = TemporalEmbedding(5).transform(B)
    w = EmbeddingWindow(5, 4)
    rows = [w.push(b).copy() for b in B]
    np.testing.assert_array_equal(np.array(rows[5:]), batch)


def test_recovers_known_subspace_and_objective_is_monotone():
    Z, W = _low_rank()
    p = PPCA(n_components=3, random_state=1).fit(Z)
    angles = subspace_angles(W.T, p.components_.T)
    assert np.max(angles) < 0.02, angles
    assert abs(p.noise_variance_ - 0.05 ** 2) < 0.3 * 0.05 ** 2
    assert p.converged_
    assert np.all(np.diff(p.log_likelihood_) >= -1e-8 * np.abs(p.log_likelihood_[1:]))
    assert np.all(np.diff(p.objective_) <= 1e-8 * np.abs(p.objective_[1:]))


def test_95_percent_rule_picks_true_dimension():
    Z, _ = _low_rank(q=4, noise=0.02)
    assert PPCA(random_state=0).fit(Z).n_components_ == 4


def test_reconstructs_masked_entries():
    Z, _ = _low_rank(seed=2)
    rng = np.random.default_rng(5)
    mask = rng.random(Z.shape) < 0.1
    Zm = Z.copy()
    Zm[mask] = np.nan
    p = PPCA(n_components=3, random_state=0).fit(Zm)
    err = np.sqrt(np.mean((p.completed_[mask] - Z[mask]) ** 2))
    baseline = np.sqrt(np.mean((np.nanmean(Zm, axis=0)[np.nonzero(mask)[1]] - Z[mask]) ** 2))
    assert err < 0.1 * baseline, (err, baseline)
    assert np.all(np.isfinite(p.completed_))


def test_deterministic_with_seed():
    Z, _ = _low_rank()
    a = PPCA(n_components=3, random_state=7).fit(Z)
    b = PPCA(n_components=3, random_state=7).fit(Z)
    np.testing.assert_array_equal(a.components_, b.components_)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="2-D"):
        PPCA().fit(np.zeros(5))
    with pytest.raises(ValueError, match="no observed value"):
        PPCA().fit(np.array([[1.0, np.nan], [2.0, np.nan], [3.0, np.nan]]))
    with pytest.raises(ValueError, match="inf"):
        PPCA().fit(np.array([[1.0, np.inf], [2.0, 1.0]]))
    with pytest.raises(RuntimeError, match="not fitted"):
        PPCA().transform(np.zeros((2, 2)))


@pytest.fixture(scope="module")
def interaction_data():
    return demos(n_behaviors=1, n_trials=6, seed=11, T=50, da=6, db=6)["b0"]


def test_posterior_and_paper_em_agree_on_held_out(interaction_data):
    """Fast closed-form posterior vs the paper's append-and-iterate EM, on held-out frames."""
    model = PPCAInteractionModel(tau=5, n_components=3, random_state=0).fit(interaction_data[:5])
    A, B = interaction_data[5]
    fast = model.predict(B)
    Zo = TemporalEmbedding(5).transform(B)
    frames = np.arange(0, len(Zo), 5)
    em = np.stack([model.predict_em(Zo[i], max_iter=300, refit=True) for i in frames])
    scale = np.std(A)
    # Stated tolerance: within 5 % of the controlled agent's angle spread.
    assert np.max(np.abs(em - fast[frames])) < 0.05 * scale
    # Both actually predict the held-out response (relative error well below the spread).
    assert np.sqrt(np.mean((fast - A[5:]) ** 2)) < 0.35 * scale


def test_training_with_tracking_dropouts(interaction_data):
    rng = np.random.default_rng(0)
    holes = []
    for A, B in interaction_data[:5]:
        B = B.copy()
        B[rng.random(B.shape) < 0.05] = np.nan
        holes.append((A, B))
    clean = PPCAInteractionModel(tau=5, n_components=3).fit(interaction_data[:5])
    dirty = PPCAInteractionModel(tau=5, n_components=3).fit(holes)
    A, B = interaction_data[5]
    e_clean = np.sqrt(np.mean((clean.predict(B) - A[5:]) ** 2))
    e_dirty = np.sqrt(np.mean((dirty.predict(B) - A[5:]) ** 2))
    assert np.isfinite(e_dirty) and e_dirty < 1.5 * e_clean + 0.01


def test_predict_variance_positive(interaction_data):
    model = PPCAInteractionModel(tau=3, n_components=2).fit(interaction_data[:3])
    mean, var = model.predict(interaction_data[4][1], return_variance=True)
    assert mean.shape == (47, 6) and var.shape == (6,)
    assert np.all(var > model.ppca_.noise_variance_ * 0.999)


def test_online_em_is_the_closed_form_posterior_and_cheap(interaction_data):
    """With C and sigma^2 fixed the paper's one-row EM is a latent-space iteration whose fixed
    point is the closed-form posterior; warm starts from the previous frame converge faster."""
    import time
    model = PPCAInteractionModel(tau=5, n_components=3, random_state=0).fit(interaction_data[:5])
    A, B = interaction_data[5]
    fast = model.predict(B)
    em = model.predict(B, method="em")
    np.testing.assert_allclose(em, fast, atol=1e-8 * np.abs(fast).max())
    Zo = TemporalEmbedding(5).transform(B)
    cold = [model.predict_em(z, max_iter=1, tol=0.0) for z in Zo]     # one iteration: not there yet
    assert np.max(np.abs(np.array(cold) - fast)) > 1e-6
    y = None
    t0 = time.perf_counter()
    for z in Zo:
        _, y = model.predict_em(z, y0=y, return_latent=True)
    per_frame = (time.perf_counter() - t0) / len(Zo)
    assert per_frame < 5e-3                                            # far from seconds per frame


def test_refitting_em_needs_the_training_data(interaction_data):
    model = PPCAInteractionModel(tau=5, n_components=3, random_state=0).fit(interaction_data[:5])
    Zo = TemporalEmbedding(5).transform(interaction_data[5][1])
    fixed = model.predict_em(Zo[3])
    refit = model.predict_em(Zo[3], refit=True, max_iter=300)
    assert np.max(np.abs(refit - fixed)) < 0.05 * np.std(interaction_data[5][0])
    del model.ppca_.completed_
    with pytest.raises(RuntimeError, match="store_training_data=True"):
        model.predict_em(Zo[3], refit=True)
    model.predict_em(Zo[3])                                            # the online EM does not
