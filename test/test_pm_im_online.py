"""PM-IM online step: the fast emissions (float32, the low-rank form of floored covariances)
against the exact float64 quadratic form (densities, filtered log-likelihoods, responses,
behaviour selections on the sample bags and on NuiSI)."""
import json

import numpy as np
import pytest

from conftest import MARTIAL_ARTS, REPO
from interaction_learning.dataset import load_training_set
from interaction_learning.models import pm_im, pm_im_online
from interaction_learning.models.pm_im import ForwardFilter, PathMapHMM
from interaction_learning.models.quadratic_emission import (LowRankEmission, QuadraticFormEmission,
                                                            full_covariance_emission)
from interaction_learning.synthetic import demos


@pytest.mark.parametrize("ctype", ["full", "diag"])
def test_quadratic_form_equals_the_gaussian_density(ctype):
    data = demos(1, 2, seed=2, T=50, da=9, db=12)["b0"]
    m = PathMapHMM(n_states=10, covariance_type=ctype, n_iter=5, random_state=0).fit(data)
    em = m.emission_b_
    B = data[1][1]
    exact = em.log_prob(B)
    q64 = QuadraticFormEmission(em.means, em.precisions, em.log_norm, dtype=np.float64)
    q32 = QuadraticFormEmission(em.means, em.precisions, em.log_norm, dtype=np.float32)
    got64 = np.array([q64(b).copy() for b in B])
    got32 = np.array([q32(b).copy() for b in B])
    np.testing.assert_allclose(got64, exact, rtol=1e-9, atol=1e-8)
    # float32: bounded relative to the size of the terms (the density spans many nats).
    scale = np.abs(exact).max()
    assert np.abs(got32 - exact).max() < 1e-5 * scale
    assert q32.bytes_per_frame * 2 == q64.bytes_per_frame
    # From covariances directly: the same densities.
    qc = QuadraticFormEmission.from_covariances(em.means, m.covars_b_, dtype=np.float64)
    np.testing.assert_allclose(np.array([qc(b).copy() for b in B]), exact, rtol=1e-9, atol=1e-8)


def test_expanding_around_the_mean_state_keeps_float32_accurate():
    """Frames far from the origin (e.g. positions of a person 3 m away): the raw expansion at
    0 cancels large terms in float32, the centred one does not."""
    data = demos(1, 2, seed=2, T=50, da=9, db=12)["b0"]
    data = [(a, b + 3.0) for a, b in data]
    m = PathMapHMM(n_states=10, n_iter=5, random_state=0).fit(data)
    em = m.emission_b_
    B = data[1][1]
    exact = em.log_prob(B)
    centred = QuadraticFormEmission(em.means, em.precisions, em.log_norm)
    raw = QuadraticFormEmission(em.means, em.precisions, em.log_norm, center=np.zeros(12))
    err_c = np.abs(np.array([centred(b).copy() for b in B]) - exact).max()
    err_r = np.abs(np.array([raw(b).copy() for b in B]) - exact).max()
    assert err_c < 0.1 * err_r, (err_c, err_r)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="precisions"):
        QuadraticFormEmission(np.zeros((3, 2)), np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="dtype"):
        QuadraticFormEmission(np.zeros((3, 2)), np.ones((3, 2)), np.zeros(3), dtype=np.float16)


@pytest.fixture(scope="module")
def martial_arts():
    """The sample martial-arts bags: 12 behaviours, their train and held-out trials at 10 Hz."""
    ma = MARTIAL_ARTS
    entries = json.loads((REPO / "bags" / "manifest.json").read_text())["bags"]
    train = [(e["behavior"], REPO / "bags" / e["path"]) for e in entries
             if e["task"] == "martial_arts" and e["split"] == "train"]
    held = [(e["behavior"], REPO / "bags" / e["path"]) for e in entries
            if e["task"] == "martial_arts" and e["split"] == "held_out"]
    assert ma.is_dir() and len(train) == 36 and len(held) == 12
    return load_training_set(labelled=train).demos, load_training_set(labelled=held).demos


def _compare_fast_with_exact(models, trials, names):
    """Default ForwardFilter (float32, low rank) against the exact float64 quadratic form over
    ``trials`` [(true behaviour, B)]: (fast filter, worst log-lik error relative to 0.01 nat +
    1e-6 |ll|, worst response mean and variance errors over all behaviours, selection flips of
    the accumulated evidence, frames)."""
    exact = ForwardFilter(models, emission_dtype=np.float64, emission_rank_tol=None)
    fast = ForwardFilter(models)
    worst_inc = worst_mean = worst_var = 0.0
    flips = frames = 0
    for _, B in trials:
        exact.reset()
        fast.reset()
        ev_e = np.zeros(len(names))
        ev_f = np.zeros(len(names))
        for b in B:
            ie = exact.step(b).copy()
            i_f = fast.step(b).copy()
            # float32 error is relative: frames far from every state of a behaviour have
            # log-likelihoods of -1e5 nats; near ones (those that decide) a few nats.
            worst_inc = max(worst_inc, (np.abs(ie - i_f) / (0.01 + 1e-6 * np.abs(ie))).max())
            ev_e += ie
            ev_f += i_f
            flips += int(np.argmax(ev_e) != np.argmax(ev_f))
            for h in range(len(names)):
                (me, ve), (mf, vf) = exact.response(h), fast.response(h)
                worst_mean = max(worst_mean, np.abs(me - mf).max())
                worst_var = max(worst_var, np.abs(ve - vf).max())
            frames += 1
    return fast, worst_inc, worst_mean, worst_var, flips, frames


@pytest.mark.parametrize("ctype", ["full", "diag"])
def test_float32_online_step_matches_float64_on_the_sample_bags(martial_arts, ctype):
    train, held = martial_arts
    names = sorted(train)
    models = [PathMapHMM(n_states=20, covariance_type=ctype, n_iter=15, random_state=0).fit(train[n])
              for n in names]
    trials = [(n, B) for n in names for _, B in held[n]]
    fast, worst_inc, worst_mean, worst_var, flips, frames = _compare_fast_with_exact(models, trials, names)
    assert fast.emission.dtype == np.float32
    assert frames > 100 and flips == 0          # the same behaviour selected at every frame
    assert worst_inc < 1.0, worst_inc           # |error| < 0.01 nat + 1e-6 |log-likelihood|
    assert worst_mean < 1e-3, worst_mean        # rad, any behaviour (also hopeless ones)
    assert worst_var < 1e-3, worst_var          # rad^2
    print(f"\n{ctype}: default vs exact float64 over {frames} held-out frames: "
          f"log-lik error {worst_inc:.2f} x (0.01 nat + 1e-6 |ll|), response {worst_mean:.2e} rad, variance {worst_var:.2e}")


def test_library_predictions_do_not_flip_with_float32(martial_arts, monkeypatch):
    """The whole library (window evidence + hysteresis selection) on the held-out bags."""
    from functools import partial
    from interaction_learning import library as library_module
    from interaction_learning.library import InteractionLibrary
    train, held = martial_arts
    lib = InteractionLibrary("pm_im", n_states=20, n_iter=15, random_state=0).fit(train)
    runs = {}
    original = pm_im.ForwardFilter
    for dtype in (np.float32, np.float64):
        patched = partial(original, emission_dtype=dtype,
                          emission_rank_tol=1e-8 if dtype == np.float32 else None)
        for module in (library_module, pm_im, pm_im_online):     # whichever builds the filters
            if hasattr(module, "ForwardFilter"):
                monkeypatch.setattr(module, "ForwardFilter", patched)
        runs[dtype] = [lib.predict(B) for name in sorted(held) for _, B in held[name]]
    for r32, r64 in zip(runs[np.float32], runs[np.float64]):
        np.testing.assert_array_equal(r32["selected"], r64["selected"])
        np.testing.assert_allclose(r32["mean"], r64["mean"], atol=1e-3)
        np.testing.assert_allclose(r32["log_likelihoods"], r64["log_likelihoods"], rtol=2e-6, atol=0.05)


def _few_frames_per_state(seed=2, n_states=30):
    """The paper's regime (most states own one or two frames): floored, low-rank covariances."""
    data = demos(1, 2, seed=seed, T=50, da=9, db=12)["b0"]
    return data, PathMapHMM(n_states=n_states, n_iter=30, random_state=0).fit(data)


def test_low_rank_emission_equals_the_gaussian_density():
    data, m = _few_frames_per_state()
    em = m.emission_b_
    B = np.concatenate([data[1][1], data[1][1] + 0.5])       # near and far from the states
    exact = em.log_prob(B)
    # rank_tol 0: only the exact zeros are dropped; the same densities to round-off.
    lr0 = LowRankEmission(em.means, m.covars_b_, rank_tol=0, dtype=np.float64)
    np.testing.assert_allclose(np.array([lr0(b).copy() for b in B]), exact, rtol=1e-9, atol=1e-8)
    assert lr0.ranks.max() <= 11                               # the floor's own direction goes
    for tol in (1e-8, 1e-4, 1e-2):
        lr = LowRankEmission(em.means, m.covars_b_, rank_tol=tol, dtype=np.float64)
        got = np.array([lr(b).copy() for b in B])
        bound = np.array([lr.error_bound(b) for b in B])
        # never above the exact density, below it by at most the stated bound
        assert np.all(exact - got >= -1e-9), (exact - got).min()
        assert np.all(exact - got <= bound + 1e-9), (exact - got - bound).max()
        assert np.all(bound <= tol * 0.5 * np.sum((B[:, None] - em.means[None]) ** 2, axis=2)
                      / np.linalg.eigvalsh(m.covars_b_)[None, :, 0] + 1e-12)
    lr32 = LowRankEmission(em.means, m.covars_b_, rank_tol=1e-8)
    assert lr32.dtype == np.float32
    got32 = np.array([lr32(b).copy() for b in B])
    assert np.abs(got32 - exact).max() < 1e-5 * np.abs(exact).max()


def _floored_gaussians(ranks, D=12, floor=0.05, seed=0):
    """Means and covariances ``floor I + U_s U_s^T`` with U_s of rank ``ranks[s]``, exact log
    densities by solve."""
    rng = np.random.default_rng(seed)
    means = rng.normal(size=(len(ranks), D))
    covs = np.array([floor * np.eye(D) + (lambda U: U @ U.T)(rng.normal(size=(D, r)) * 0.3)
                     for r in ranks])
    prec = np.linalg.inv(covs)
    log_norm = -0.5 * (D * np.log(2 * np.pi) + np.linalg.slogdet(covs)[1])

    def exact(X):
        diff = X[:, None, :] - means[None]
        return log_norm[None] - 0.5 * np.einsum("tsd,sde,tse->ts", diff, prec, diff)
    return means, covs, prec, log_norm, exact


def test_the_cheaper_form_is_chosen_per_state():
    ranks = [0, 1, 2, 3, 1, 12, 11, 2]                 # two states own many frames (full rank)
    means, covs, prec, log_norm, exact = _floored_gaussians(ranks)
    X = means[[0, 3, 5]] + np.random.default_rng(1).normal(size=(3, 12)) * 0.3
    mixed = full_covariance_emission(means, covs, prec, log_norm, dtype=np.float64, rank_tol=1e-8)
    assert isinstance(mixed, LowRankEmission)
    assert list(np.flatnonzero(~mixed.low_rank)) == [5, 6]      # as quadratic forms
    assert list(mixed.ranks) == [min(r, 11) for r in ranks]   # the smallest direction is the floor
    quad_all = QuadraticFormEmission(means, prec, log_norm, dtype=np.float64)
    assert mixed.bytes_per_frame < 0.6 * quad_all.bytes_per_frame
    got = np.array([mixed(x).copy() for x in X])
    np.testing.assert_allclose(got, exact(X), rtol=1e-9, atol=1e-8)
    mixed32 = full_covariance_emission(means, covs, prec, log_norm)
    got32 = np.array([mixed32(x).copy() for x in X])
    assert np.abs(got32 - exact(X)).max() < 1e-5 * np.abs(exact(X)).max()
    # Every state as a quadratic form (quadratic_above=-1): the same densities.
    allq = LowRankEmission(means, covs, dtype=np.float64, quadratic_above=-1)
    assert not allq.low_rank.any()
    np.testing.assert_allclose(np.array([allq(x).copy() for x in X]), exact(X), rtol=1e-9, atol=1e-8)
    # rank_tol None: the quadratic form everywhere; no full-rank state: the low-rank form alone.
    assert isinstance(full_covariance_emission(means, covs, prec, log_norm, rank_tol=None),
                      QuadraticFormEmission)
    keep = [0, 1, 2, 3, 4, 7]
    only_low = full_covariance_emission(means[keep], covs[keep], prec[keep], log_norm[keep])
    assert isinstance(only_low, LowRankEmission) and only_low.low_rank.all()
    assert only_low.dtype == np.float32
    ref = exact(X)[:, keep]
    assert np.abs(np.array([only_low(x).copy() for x in X]) - ref).max() < 1e-5 * np.abs(ref).max()


def test_low_rank_bad_arguments_are_named():
    with pytest.raises(ValueError, match="covariances"):
        LowRankEmission(np.zeros((3, 2)), np.ones((3, 2)))
    with pytest.raises(ValueError, match="positive definite"):
        LowRankEmission(np.zeros((1, 2)), -np.eye(2)[None])
    with pytest.raises(ValueError, match="rank_tol"):
        LowRankEmission(np.zeros((1, 2)), np.eye(2)[None], rank_tol=-1.0)


def test_low_rank_step_at_the_paper_operating_point_on_the_sample_bags(martial_arts):
    """12 behaviours x 70 states on the sample bags (~120 frames each): the default step uses
    the low-rank form for most states, 3x fewer bytes, and answers as the exact path does."""
    train, held = martial_arts
    names = sorted(train)
    models = [PathMapHMM(n_states=70, n_iter=15, random_state=0).fit(train[n]) for n in names]
    trials = [(n, B) for n in names for _, B in held[n]]
    fast, worst_inc, worst_mean, _, flips, frames = _compare_fast_with_exact(models, trials, names)
    quad_bytes = ForwardFilter(models, emission_rank_tol=None).emission.bytes_per_frame
    assert isinstance(fast.emission, LowRankEmission) and fast.emission.low_rank.mean() > 0.5
    assert fast.emission.bytes_per_frame < quad_bytes / 3, (fast.emission.bytes_per_frame, quad_bytes)
    assert frames > 100 and flips == 0
    assert worst_inc < 1.0, worst_inc              # |error| < 0.01 nat + 1e-6 |log-likelihood|
    assert worst_mean < 1e-3, worst_mean           # rad
    print(f"\n12 x 70 sample bags: {fast.emission.bytes_per_frame / 1e6:.2f} MB per frame "
          f"(quadratic form {quad_bytes / 1e6:.2f} MB), {frames} frames, log-lik error "
          f"{worst_inc:.3f} x (0.01 nat + 1e-6 |ll|), response {worst_mean:.1e} rad, 0 flips")


def test_low_rank_step_on_nuisi_positions():
    """Real depth-camera positions (NuiSI v1, 4 interactions, metres, 30-D partner): the default
    step against the exact path on the held-out repetitions (every third)."""
    from conftest import shared_path
    from interaction_learning.importers import nuisi
    folder = shared_path("mocap", "nuisi", "v1")
    train, test = {}, []
    count = {}
    for t in nuisi.load_v1(str(folder)):
        i = count[t.behavior] = count.get(t.behavior, -1) + 1
        A, B = t.features()
        (test.append((t.behavior, B)) if i % 3 == 0 else train.setdefault(t.behavior, []).append((A, B)))
    names = sorted(train)
    v = float(np.concatenate([np.concatenate([a, b], axis=1) for n in names for a, b in train[n]])
              .var(axis=0).mean())
    models = [PathMapHMM(n_states=30, n_iter=20, random_state=0, data_variance=v).fit(train[n])
              for n in names]
    fast, worst_inc, worst_mean, _, flips, frames = _compare_fast_with_exact(models, test, names)
    assert frames > 100 and flips == 0
    assert worst_inc < 1.0, worst_inc
    assert worst_mean < 1e-4, worst_mean           # m
    print(f"\nNuiSI: {type(fast.emission).__name__}, {frames} frames, log-lik error "
          f"{worst_inc:.3f} x (0.01 nat + 1e-6 |ll|), response {worst_mean:.1e} m, 0 flips")
