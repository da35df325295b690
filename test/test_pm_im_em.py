"""PM-IM Baum-Welch: monotone log-likelihood (real positions in metres and the paper's operating
point), converged_ only on a small non-negative gain, a covariance floor relative to the data,
and the exact constrained M-step pieces (eigenvalue clip, floored distributions)."""
import numpy as np
import pytest

from conftest import shared_path
from interaction_learning.models import pm_im
from interaction_learning.models.pm_im import PathMapHMM
from interaction_learning.synthetic import demos


def _nuisi_positions(n_trials=4):
    """The NuiSI v1 handshake, both people's 10 joints in metres (their own sensor frames),
    the slower stream paired with the other's nearest frame in time, cut into trials."""
    loaded = [np.load(shared_path("mocap", "nuisi", "v1", f"handshake2_agent{k}.npz"),
                      allow_pickle=False) for k in (1, 2)]
    t1, p1 = loaded[0]["t"], loaded[0]["pos"].reshape(len(loaded[0]["t"]), -1)
    t2, p2 = loaded[1]["t"], loaded[1]["pos"].reshape(len(loaded[1]["t"]), -1)
    idx = np.clip(np.searchsorted(t1, t2), 0, len(t1) - 1)
    A, B = p1[idx], p2
    cuts = np.array_split(np.arange(len(B)), n_trials)
    return [(A[c], B[c]) for c in cuts]


def _assert_monotone(ll):
    gains = np.diff(ll)
    assert np.all(gains >= -1e-10 * np.abs(ll[1:])), gains.min()


@pytest.mark.parametrize("ctype,n_states", [("full", 10), ("full", 30), ("diag", 30)])
def test_em_never_decreases_on_real_positions(ctype, n_states):
    trials = _nuisi_positions()
    m = PathMapHMM(n_states=n_states, covariance_type=ctype, n_iter=25, tol=-1,
                   random_state=0).fit(trials)
    assert len(m.log_likelihood_) == 25
    _assert_monotone(m.log_likelihood_)
    assert m.log_likelihood_[-1] >= m.log_likelihood_[0]


@pytest.mark.parametrize("ctype", ["full", "diag"])
def test_em_never_decreases_at_the_paper_operating_point(ctype):
    data = demos(1, 2, seed=0, T=60, da=54, db=54)["b0"]
    m = PathMapHMM(n_states=60, covariance_type=ctype, n_iter=25, tol=-1, random_state=0).fit(data)
    _assert_monotone(m.log_likelihood_)


def test_converged_only_on_a_small_non_negative_gain():
    trials = _nuisi_positions()
    m = PathMapHMM(n_states=10, n_iter=200, tol=1e-3, random_state=0).fit(trials)
    assert m.converged_
    gain = m.log_likelihood_[-1] - m.log_likelihood_[-2]
    assert -1e-10 * abs(m.log_likelihood_[-1]) <= gain < 1e-3
    _assert_monotone(m.log_likelihood_)
    # Too few iterations to converge: converged_ stays False.
    short = PathMapHMM(n_states=10, n_iter=3, tol=1e-3, random_state=0).fit(trials)
    assert not short.converged_ and short.n_iter_ == 3


def test_a_decrease_restores_the_previous_parameters(monkeypatch):
    """If an M-step ever made things worse (here: forced), the fit keeps the better model,
    warns, and does not call it converged."""
    trials = _nuisi_positions()
    real = PathMapHMM._m_step
    calls = {"n": 0}

    def spoiled(self, X, W, *args, **kwargs):
        real(self, X, W, *args, **kwargs)
        calls["n"] += 1
        if calls["n"] == 4:      # the 3rd EM M-step moves the means away
            self.means_b_ = self.means_b_ + 0.05
            self._set_emissions()
    monkeypatch.setattr(PathMapHMM, "_m_step", spoiled)
    with pytest.warns(RuntimeWarning, match="went down"):
        m = PathMapHMM(n_states=10, n_iter=20, tol=-1, random_state=0).fit(trials)
    assert not m.converged_ and m.n_iter_ == 3
    _assert_monotone(m.log_likelihood_)
    # The model kept is the one after the 2nd EM M-step (the spoiled one was dropped).
    monkeypatch.setattr(PathMapHMM, "_m_step", real)
    ref = PathMapHMM(n_states=10, n_iter=2, tol=-1, random_state=0).fit(trials)
    np.testing.assert_allclose(m.means_b_, ref.means_b_)


def test_covariance_floor_is_relative_to_the_data():
    trials = _nuisi_positions()
    reg = PathMapHMM().reg_covar
    m = PathMapHMM(n_states=20, n_iter=10, random_state=0).fit(trials)
    X = np.concatenate([np.concatenate([a, b], axis=1) for a, b in trials])
    v = X.var(axis=0).mean()
    for floor, cov in ((m.covar_floor_a_, m.covars_a_), (m.covar_floor_b_, m.covars_b_)):
        np.testing.assert_allclose(floor, reg * v)
        # Positions in metres: a fraction of the joints' spread (5 cm here), not 10 cm.
        assert np.sqrt(floor).max() < 0.07
        # Every covariance holds the floor on its diagonal (S + Lambda, S PSD).
        r = 1.0 / np.sqrt(floor)
        assert np.linalg.eigvalsh(cov * r[:, None] * r[None, :]).min() >= 1.0 - 1e-9


def test_one_floor_for_all_behaviours_of_a_library():
    """Per-behaviour floors would make the behaviours' likelihoods incomparable."""
    from interaction_learning.models.pm_im import PMIM
    d = demos(2, 2, seed=3, T=40, da=6, db=5)
    d = {"small": [(a * 0.1, b * 0.1) for a, b in d["b0"]], "large": d["b1"]}
    model = PMIM(n_states=4, n_iter=5).fit(d)
    floors = [e.covar_floor_b_[0] for e in model.estimators_]
    assert floors[0] == floors[1]
    X = np.concatenate([np.concatenate([a, b], axis=1) for t in d.values() for a, b in t])
    assert floors[0] == pytest.approx(model.reg_covar * X.var(axis=0).mean())


def test_fit_is_scale_equivariant():
    """Angles in rad or positions in m, the same fit up to units: the floor scales with the data."""
    trials = _nuisi_positions()
    c = 0.01
    m1 = PathMapHMM(n_states=8, n_iter=15, tol=-1, random_state=0).fit(trials)
    m2 = PathMapHMM(n_states=8, n_iter=15, tol=-1, random_state=0).fit(
        [(a * c, b * c) for a, b in trials])
    np.testing.assert_allclose(m2.means_a_, c * m1.means_a_, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(m2.covars_b_, c * c * m1.covars_b_, rtol=1e-5, atol=1e-14)
    np.testing.assert_allclose(m2.transmat_, m1.transmat_, atol=1e-6)
    D = trials[0][0].shape[1] + trials[0][1].shape[1]
    T = sum(len(a) for a, _ in trials)
    np.testing.assert_allclose(m2.log_likelihood_, m1.log_likelihood_ - T * D * np.log(c), rtol=1e-8)


def test_floored_distribution_is_the_constrained_maximiser():
    counts = np.array([[5.0, 1e-9, 0.0, 2.0], [0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
    eps = 0.01
    p = pm_im._floored_distribution(counts, eps)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert np.all(p >= eps - 1e-15)
    np.testing.assert_allclose(p[1], 0.25)
    np.testing.assert_allclose(p[2], 0.25)
    free = p[0] > eps + 1e-12
    ratio = p[0][free] / counts[0][free]
    np.testing.assert_allclose(ratio, ratio[0])               # p_j = c_j / mu where free
    assert np.all(counts[0][~free] / ratio[0] <= eps + 1e-12)  # clamped where c_j / mu < eps
    # No other feasible row scores higher.
    rng = np.random.default_rng(1)
    f = lambda q: np.sum(counts[0] * np.log(q))
    for _ in range(500):
        q = eps + (1 - 4 * eps) * rng.dirichlet(np.ones(4))
        assert f(q) <= f(p[0]) + 1e-12


# -- the fast EM kernels equal the direct formulas ------------------------------------------
from studies.model_speed import direct_formula_kernels  # noqa: E402

_reference_covariances, _reference_log_prob = direct_formula_kernels()


@pytest.mark.parametrize("n_states,T", [(12, 30), (3, 80)])   # few and many frames per state
def test_fast_covariances_equal_the_direct_formula(n_states, T):
    rng = np.random.default_rng(0)
    D = 7
    X = rng.normal(size=(T, D)) * rng.uniform(0.1, 2.0, D) + rng.normal(size=D)
    W = rng.dirichlet(np.full(n_states, 0.05), size=T)          # peaked responsibilities
    W[:, 0] = 0.0
    W[3, 0] = 1e-3                                               # one state owns a sliver of a frame
    means = (W.T @ X) / W.sum(axis=0)[:, None]
    floor = 0.01 * X.var(axis=0)
    fast = pm_im._floored_weighted_covariances(X, W, means, floor)
    ref = _reference_covariances(X, W, means, floor)
    np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


def test_fast_em_equals_the_direct_formulas(monkeypatch):
    data = demos(1, 2, seed=1, T=30, da=6, db=5)["b0"]
    fast = PathMapHMM(n_states=12, n_iter=8, tol=-1, random_state=0).fit(data)
    monkeypatch.setattr(pm_im, "_floored_weighted_covariances", _reference_covariances)
    monkeypatch.setattr(pm_im.GaussianEmission, "log_prob", _reference_log_prob)
    ref = PathMapHMM(n_states=12, n_iter=8, tol=-1, random_state=0).fit(data)
    np.testing.assert_allclose(fast.log_likelihood_, ref.log_likelihood_, rtol=1e-12)
    for k in ("startprob_", "transmat_", "means_a_", "means_b_", "covars_a_", "covars_b_"):
        a, b = getattr(fast, k), getattr(ref, k)
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * np.abs(b).max(), err_msg=k)
    _, B = data[0]
    np.testing.assert_allclose(fast.emission_b_.log_prob(B), _reference_log_prob(fast.emission_b_, B),
                               rtol=1e-11)
