"""PM-IM: forward pass vs brute force, Baum-Welch monotone, parameter recovery, hmmlearn
agreement, the paper's operating point, online filtering vs batch."""
import itertools
import logging

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from interaction_learning.models.pm_im import ForwardFilter, PathMapHMM, kmeans
from interaction_learning.synthetic import demos


def _tiny_model(covariance_type="full"):
    rng = np.random.default_rng(0)
    m = PathMapHMM(n_states=3, covariance_type=covariance_type)
    m.startprob_ = np.array([0.5, 0.3, 0.2])
    m.transmat_ = np.array([[0.7, 0.2, 0.1], [0.1, 0.8, 0.1], [0.3, 0.3, 0.4]])
    m.means_a_ = rng.normal(size=(3, 2))
    m.means_b_ = rng.normal(size=(3, 2))
    if covariance_type == "full":
        def spd():
            L = rng.normal(size=(2, 2)) * 0.3
            return L @ L.T + 0.2 * np.eye(2)
        m.covars_a_ = np.stack([spd() for _ in range(3)])
        m.covars_b_ = np.stack([spd() for _ in range(3)])
    else:
        m.covars_a_ = rng.uniform(0.2, 0.6, size=(3, 2))
        m.covars_b_ = rng.uniform(0.2, 0.6, size=(3, 2))
    m.n_features_a_ = m.n_features_b_ = 2
    m._set_emissions()
    return m


def _full_cov(c, ctype):
    return c if ctype == "full" else np.diag(c)


@pytest.mark.parametrize("ctype", ["full", "diag"])
def test_forward_equals_brute_force(ctype):
    m = _tiny_model(ctype)
    rng = np.random.default_rng(1)
    A, B = rng.normal(size=(4, 2)), rng.normal(size=(4, 2))
    total = 0.0
    for path in itertools.product(range(3), repeat=4):
        p = m.startprob_[path[0]]
        for t, s in enumerate(path):
            if t:
                p *= m.transmat_[path[t - 1], s]
            p *= multivariate_normal(m.means_a_[s], _full_cov(m.covars_a_[s], ctype)).pdf(A[t])
            p *= multivariate_normal(m.means_b_[s], _full_cov(m.covars_b_[s], ctype)).pdf(B[t])
        total += p
    assert m.score(A, B) == pytest.approx(np.log(total), rel=1e-10)


def test_long_sequence_never_underflows():
    m = _tiny_model()
    rng = np.random.default_rng(2)
    B = rng.normal(size=(20000, 2)) * 5.0
    ll = m.score_opponent(B)
    assert np.isfinite(ll) and ll < 0


def test_online_filter_equals_batch_forward():
    m = PathMapHMM(n_states=8, random_state=0).fit(demos(1, 3, seed=3, T=40)["b0"])
    _, B = demos(1, 1, seed=4, T=40)["b0"][0]
    post, logc = m.filter(B)
    f = ForwardFilter([m, m], emission_dtype=np.float64, emission_rank_tol=None)   # the exact path;
    # float32 and the low-rank form: test_pm_im_online.py
    for t, b in enumerate(B):
        inc = f.step(b)
        np.testing.assert_allclose(inc, [logc[t]] * 2, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(f.alpha[0], post[t], atol=1e-10)
    mean, var = f.response(0)
    bmean, bvar = m.response_from_posterior(post[-1:])
    np.testing.assert_allclose(mean, bmean[0])
    np.testing.assert_allclose(var, bvar[0])


def test_baum_welch_likelihood_never_decreases():
    m = PathMapHMM(n_states=6, n_iter=30, tol=-1, random_state=0).fit(demos(1, 4, seed=5, T=50)["b0"])
    ll = m.log_likelihood_
    assert len(ll) == 30
    assert np.all(np.diff(ll) >= -1e-6 * np.abs(ll[1:])), np.diff(ll)


def test_recovers_parameters_of_a_known_hmm():
    rng = np.random.default_rng(0)
    true = PathMapHMM(n_states=3, covariance_type="diag")
    true.startprob_ = np.array([1.0, 0.0, 0.0])
    true.transmat_ = np.array([[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.1, 0.0, 0.9]])
    true.means_a_ = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
    true.means_b_ = np.array([[-3.0, 0.0], [0.0, -3.0], [3.0, 3.0]])
    true.covars_a_ = np.full((3, 2), 0.1)
    true.covars_b_ = np.full((3, 2), 0.2)
    trials = []
    for _ in range(10):
        s = 0
        A, B = [], []
        for t in range(200):
            if t:
                s = rng.choice(3, p=true.transmat_[s])
            A.append(rng.normal(true.means_a_[s], np.sqrt(true.covars_a_[s])))
            B.append(rng.normal(true.means_b_[s], np.sqrt(true.covars_b_[s])))
        trials.append((np.array(A), np.array(B)))
    m = PathMapHMM(n_states=3, covariance_type="diag", reg_covar=1e-4, n_iter=100,
                   random_state=0).fit(trials)
    order = [int(np.argmin(np.linalg.norm(m.means_a_ - mu, axis=1))) for mu in true.means_a_]
    assert sorted(order) == [0, 1, 2]
    np.testing.assert_allclose(m.means_a_[order], true.means_a_, atol=0.05)
    np.testing.assert_allclose(m.means_b_[order], true.means_b_, atol=0.05)
    np.testing.assert_allclose(m.covars_b_[order], true.covars_b_, rtol=0.15)
    np.testing.assert_allclose(m.transmat_[np.ix_(order, order)], true.transmat_, atol=0.03)


@pytest.mark.parametrize("ctype", ["full", "diag"])
def test_log_likelihood_equals_hmmlearn(ctype):
    hmm = pytest.importorskip("hmmlearn.hmm")
    m = _tiny_model(ctype)
    h = hmm.GaussianHMM(n_components=3, covariance_type="full")
    h.startprob_ = m.startprob_
    h.transmat_ = m.transmat_
    h.means_ = np.concatenate([m.means_a_, m.means_b_], axis=1)
    cov = np.zeros((3, 4, 4))
    for s in range(3):
        cov[s, :2, :2] = _full_cov(m.covars_a_[s], ctype)
        cov[s, 2:, 2:] = _full_cov(m.covars_b_[s], ctype)
    h.covars_ = cov
    rng = np.random.default_rng(9)
    A, B = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    assert m.score(A, B) == pytest.approx(h.score(np.concatenate([A, B], axis=1)), rel=1e-9)


def test_paper_operating_point_trains_where_hmmlearn_fails():
    """60 states, ~120 frames of 54-D agents: hmmlearn's GaussianHMM breaks, ours stays finite."""
    hmm = pytest.importorskip("hmmlearn.hmm")
    data = demos(1, 2, seed=0, T=60, da=54, db=54)["b0"]
    X = np.concatenate([np.concatenate([a, b], axis=1) for a, b in data])
    logging.getLogger("hmmlearn").setLevel(logging.CRITICAL)
    with np.errstate(all="ignore"):
        try:
            h = hmm.GaussianHMM(n_components=60, covariance_type="full", n_iter=10,
                                random_state=0).fit(X, [60, 60])
            theirs = h.score(X, [60, 60])
        except (ValueError, np.linalg.LinAlgError):
            theirs = np.nan
    assert not np.isfinite(theirs), "hmmlearn unexpectedly works here: update this regression test"
    m = PathMapHMM(n_states=60, n_iter=10, random_state=0).fit(data)
    assert np.all(np.isfinite(m.log_likelihood_))
    for arr in (m.startprob_, m.transmat_, m.means_a_, m.covars_a_, m.means_b_, m.covars_b_):
        assert np.all(np.isfinite(arr))
    mean, var = m.predict(data[0][1], return_variance=True)
    assert np.all(np.isfinite(mean)) and np.all(var >= 0)
    # It also learned something: the training trial's response is reproduced.
    assert np.sqrt(np.mean((mean - data[0][0]) ** 2)) < 0.5 * np.std(data[0][0])


def test_collapsing_states_are_reseeded_not_nan():
    # Far more states than distinct points: many states collapse.
    A = np.repeat(np.eye(3), 10, axis=0)
    B = np.repeat(np.eye(3), 10, axis=0)
    m = PathMapHMM(n_states=10, n_iter=5, random_state=0).fit([(A, B)])
    assert np.all(np.isfinite(m.log_likelihood_))
    assert np.all(np.isfinite(m.transmat_))


def test_viterbi_and_responses():
    data = demos(1, 3, seed=6, T=40)["b0"]
    m = PathMapHMM(n_states=8, random_state=0).fit(data)
    A, B = data[0]
    path, logp = m.viterbi(B)
    assert path.shape == (40,) and np.isfinite(logp)
    assert logp <= m.score_opponent(B) + 1e-9
    for response in ("mean", "map", "map_interp"):
        mean, var = m.predict(B, response=response, return_variance=True)
        assert mean.shape == A.shape and np.all(var >= 0)
        assert np.sqrt(np.mean((mean - A) ** 2)) < 0.5 * np.std(A), response


def test_kmeans_is_deterministic():
    X = np.random.default_rng(0).normal(size=(100, 3))
    a = kmeans(X, 5, np.random.default_rng(1))
    b = kmeans(X, 5, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a)) == 5


def test_bad_input():
    with pytest.raises(ValueError, match="NaN"):
        PathMapHMM(n_states=2).fit([(np.full((5, 2), np.nan), np.zeros((5, 2)))])
    with pytest.raises(ValueError, match="frames"):
        PathMapHMM(n_states=2).fit([(np.zeros((5, 2)), np.zeros((4, 2)))])
    with pytest.raises(ValueError, match="cannot make"):
        PathMapHMM(n_states=10).fit([(np.zeros((5, 2)), np.zeros((5, 2)))])
    with pytest.raises(ValueError, match="covariance_type"):
        PathMapHMM(covariance_type="spherical").fit([(np.zeros((5, 2)), np.zeros((5, 2)))])


# -- the shared HMM layer: its two implementations are the same maths ------------------------
def test_scaled_and_log_space_e_steps_agree():
    """hmm.e_step_scaling (PM-IM's) and hmm.e_step_log (HMM-PPCA-IM's, all sequences padded at
    once) give the same log-likelihood, responsibilities and expected counts, on sequences of
    different lengths with emissions far apart (the scaled pass must not underflow)."""
    from interaction_learning.models import hmm
    rng = np.random.default_rng(3)
    N, lengths = 4, [7, 1, 12]
    A = rng.dirichlet(np.ones(N), size=N)
    pi = rng.dirichlet(np.ones(N))
    log_b = rng.normal(scale=30.0, size=(sum(lengths), N)) - 500.0
    with np.errstate(divide="ignore"):
        ls, lt = np.log(pi), np.log(A)
    ll1, G1, s1, t1 = hmm.e_step_scaling(log_b, lengths, pi, A, ls, lt)
    ll2, G2, s2, t2 = hmm.e_step_log(log_b, lengths, ls, lt)
    assert abs(ll1 - ll2) <= 1e-10 * abs(ll1)
    for x, y in ((G1, G2), (s1, s2), (t1, t2)):
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12)
    # and both equal the brute-force sum over all 4^7 state paths of the first sequence
    from scipy.special import logsumexp
    paths = np.array(list(itertools.product(range(N), repeat=7)))
    lp = ls[paths[:, 0]] + lt[paths[:, :-1], paths[:, 1:]].sum(axis=1) + log_b[np.arange(7), paths].sum(axis=1)
    seq = hmm.forward_scaling(log_b[:7], pi, A, ls, lt)[1]
    np.testing.assert_allclose(seq.sum(), logsumexp(lp), rtol=1e-12)


def test_run_em_restores_the_previous_parameters_on_a_drop():
    """With snapshot/restore the EM loop refuses a drop beyond round-off: warns, restores the
    parameters of the last E-step that improved, stops; a small non-negative gain converges."""
    from interaction_learning.models import hmm
    objectives = iter([-10.0, -5.0, -7.0, -1.0])
    params = {"p": 0}
    restored = []

    def e_step():
        return next(objectives), None

    def m_step(_):
        params["p"] += 1

    with pytest.warns(RuntimeWarning, match="log-likelihood went down by 2"):
        hist, converged, _ = hmm.run_em(e_step, m_step, 10, 1e-3, snapshot=lambda: dict(params),
                                        restore=restored.append, name="test",
                                        objective="log-likelihood")
    assert list(hist) == [-10.0, -5.0] and not converged and restored == [{"p": 1}]
    objectives = iter([-10.0, -5.0, -5.0 + 1e-4])
    hist, converged, _ = hmm.run_em(e_step, m_step, 10, 1e-3, frames=1.0)
    assert converged and len(hist) == 3
