"""PM-IM's states as stages of the behaviour (init='time', topology='left_right'): the time
cut, the banded transitions Baum-Welch keeps, the online filter equal to the batch one, the
model file round trip, and behaviour selection with chains that reach their end."""
import numpy as np
import pytest

from interaction_learning.library import InteractionLibrary
from interaction_learning.model_io import ModelFileError, load_library, save_library
from interaction_learning.models.pm_im import (PMIM, ForwardFilter, PathMapHMM, _floored_distribution,
                                               left_right_band, time_responsibilities)
from interaction_learning.synthetic import demos

LR = dict(init="time", topology="left_right")


def test_the_time_cut_gives_every_state_weight_from_every_trial():
    W = time_responsibilities([5, 3, 8], 4)
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    for part in np.split(W, [5, 8]):                 # each trial covers every segment once
        np.testing.assert_allclose(part.sum(axis=0), len(part) / 4)
        assert np.all(np.diff(np.argmax(part, axis=1)) >= 0)
    np.testing.assert_array_equal(time_responsibilities([4], 4), np.eye(4))   # L = N: one-hot
    np.testing.assert_allclose(time_responsibilities([2], 4), [[.5, .5, 0, 0], [0, 0, .5, .5]])


def test_the_band():
    band = left_right_band(5, 2)
    assert band[0].tolist() == [True, True, True, False, False]
    assert band[3].tolist() == [False, False, False, True, True]
    assert band[4].tolist() == [False] * 4 + [True]          # the last stage keeps to itself
    assert not np.any(np.tril(band, -1))


def test_floored_distribution_keeps_zeros_and_is_the_maximiser_inside_the_band():
    rng = np.random.default_rng(0)
    counts = rng.uniform(0, 5, (6, 6)) * (rng.uniform(size=(6, 6)) < 0.6)
    counts[2] = 0.0                                         # an empty row
    band = left_right_band(6, 2)
    eps = 0.01
    p = _floored_distribution(counts, eps, band)
    assert np.all(p[~band] == 0.0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert np.all(p[band] >= eps - 1e-15)
    np.testing.assert_allclose(p[2, band[2]], 1.0 / band[2].sum())
    for i in (0, 1, 3, 4, 5):          # the row restricted to the band: the unmasked maximiser
        sub = _floored_distribution(counts[i:i + 1, band[i]], eps)[0]
        np.testing.assert_allclose(p[i, band[i]], sub)
    # no mask: the function as before (all entries floored)
    np.testing.assert_array_equal(_floored_distribution(counts, eps),
                                  _floored_distribution(counts, eps, None))


@pytest.mark.parametrize("ctype", ["full", "diag"])
def test_left_right_baum_welch_keeps_the_band(ctype):
    trials = demos(1, 4, seed=3, T=40)["b0"]
    m = PathMapHMM(n_states=12, covariance_type=ctype, n_iter=30, tol=-1, max_jump=2, **LR).fit(trials)
    band = left_right_band(12, 2)
    assert np.all(m.transmat_[~band] == 0.0)                 # zeros stay zero, exactly
    assert np.all(m.transmat_[band] >= m.transition_floor / 12 - 1e-18)
    assert m.transmat_[-1, -1] == 1.0
    assert np.all(np.diff(m.log_likelihood_) >= -1e-9 * np.abs(m.log_likelihood_[1:]))
    assert m.n_reseeded_ == 0
    # the training trials go through the stages in order, from the first to the last
    path, _ = m.viterbi(trials[0][1])
    assert path[0] == 0 and path[-1] == 11 and np.all(np.diff(path) >= 0)
    # init=time, ergodic: the same start, every transition possible
    e = PathMapHMM(n_states=12, covariance_type=ctype, n_iter=30, init="time").fit(trials)
    assert np.all(e.transmat_ >= e.transition_floor / 12 - 1e-18)


def test_left_right_needs_the_time_init_and_a_positive_jump():
    trials = demos(1, 2, seed=3, T=30)["b0"]
    with pytest.raises(ValueError, match="left_right.*init 'time'"):
        PathMapHMM(n_states=4, topology="left_right").fit(trials)
    with pytest.raises(ValueError, match="max_jump"):
        PathMapHMM(n_states=4, max_jump=0, **LR).fit(trials)
    with pytest.raises(ValueError, match="init"):
        PathMapHMM(n_states=4, init="random").fit(trials)
    with pytest.raises(ValueError, match="left_right.*init 'time'"):
        PMIM(topology="left_right").validate_params()          # before any behaviour is fitted


def test_left_right_online_filter_equals_the_batch_one():
    m = PathMapHMM(n_states=10, random_state=0, **LR).fit(demos(1, 3, seed=3, T=40)["b0"])
    # a partner out of order (the trial reversed, then held): the chain ends in its last
    # stage and stays there, every step finite (the scaled pass's log-space fallback included)
    _, B = demos(1, 1, seed=4, T=40)["b0"][0]
    B = np.concatenate([B, B[::-1], np.repeat(B[-1:], 30, axis=0)])
    post, logc = m.filter(B)
    assert np.all(np.isfinite(logc))
    f = ForwardFilter([m, m], emission_dtype=np.float64, emission_rank_tol=None)
    for t, b in enumerate(B):
        inc = f.step(b)
        np.testing.assert_allclose(inc, [logc[t]] * 2, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(f.alpha[0], post[t], atol=1e-10)
    mean, var = f.response(0)
    bmean, bvar = m.response_from_posterior(post[-1:])
    np.testing.assert_allclose(mean, bmean[0])
    np.testing.assert_allclose(var, bvar[0])


def _library(**params):
    return InteractionLibrary(PMIM(n_states=8, n_iter=15, **params)).fit(demos(3, 4, seed=5, T=40))


@pytest.mark.parametrize("params", [LR, dict(init="time")], ids=["left_right", "time"])
def test_model_file_round_trip_is_bitwise(tmp_path, params):
    lib = _library(**params)
    path = tmp_path / "lr.npz"
    names = [f"j{i}" for i in range(6)]
    save_library(path, lib, names, names, 10.0)
    back, meta = load_library(path)
    assert meta["params"]["topology"] == params.get("topology", "ergodic")
    assert meta["params"]["init"] == "time"
    for a, b in zip(lib.model.estimators_, back.model.estimators_):
        for k in ("startprob_", "transmat_", "means_a_", "covars_a_", "means_b_", "covars_b_"):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
        assert (b.topology, b.init, b.max_jump) == (a.topology, a.init, a.max_jump)
    _, B = demos(3, 1, seed=9, T=40)["b1"][0]
    r1, r2 = lib.predict(B), back.predict(B)
    np.testing.assert_array_equal(r1["mean"], r2["mean"])
    np.testing.assert_array_equal(r1["selected"], r2["selected"])


def test_a_left_right_file_with_a_transition_outside_the_band_is_refused(tmp_path):
    import json
    lib = _library(**LR)
    names = [f"j{i}" for i in range(6)]
    path = tmp_path / "lr.npz"
    save_library(path, lib, names, names, 10.0)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    t = arrays["pm_im/b1/transmat"].copy()
    t[5, 1], t[5, 5] = 0.1, t[5, 5] - 0.1                   # a step back: still a distribution
    arrays["pm_im/b1/transmat"] = t
    meta = json.loads(bytes(arrays.pop("meta")).decode())
    bad = tmp_path / "bad.npz"
    np.savez_compressed(bad, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), **arrays)
    with pytest.raises(ModelFileError, match=r"b1/transmat.*outside the left_right band"):
        load_library(bad)


def test_online_response_equals_the_batch_predict_through_the_library():
    lib = _library(**LR)
    _, B = demos(3, 1, seed=9, T=40)["b2"][0]
    stepper = lib.model.stepper()
    for t, b in enumerate(B):
        stepper.step(b)
        for h, m in enumerate(lib.model.estimators_):
            mean, _ = stepper.response(h)
            # float32 partner emissions online (test_pm_im_online.py bounds them)
            np.testing.assert_allclose(mean, m.predict(B[:t + 1])[-1], atol=1e-5)


def test_selection_with_banded_chains_recognises_held_out_trials():
    """Eq. 4 compares the behaviours' partner likelihoods: a left_right chain that has reached
    its end (trials twice as long as trained) keeps a finite likelihood, and the behaviours
    stay comparable: every held-out trial is recognised."""
    lib = _library(**LR)
    held = demos(3, 2, seed=11, T=40)
    for k, name in enumerate(lib.model.behaviors_):
        for _, B in held[name]:
            B2 = np.concatenate([B, np.repeat(B[-1:], 40, axis=0)])
            scores = [m.score_opponent(B2) for m in lib.model.estimators_]
            assert np.all(np.isfinite(scores))
            assert int(np.argmax(scores)) == k
            sel = lib.predict(B2)["selected"]
            assert np.mean(sel[20:] == k) > 0.9
