"""HMM-PPCA-IM: a hidden Markov model whose states carry PPCA-IM models (the paper's proposal).

Paper: "Learning Responsive Robot Behavior by Imitation", section IV-E and V: "it would be
interesting to combine the approaches presented in this paper by using a HMM with PPCA-IM models
as emissions. In such a case, the HMM can be used to realize a spacetime linearization of the
training data, while the PPCA-IM can take on the role of modelling the correlations in the
movements of the interaction partners in a particular temporal context." This module builds it:

* One HMM per behaviour (the paper's libraries; each gives its own likelihood for selection).
  State s of behaviour h emits ``z_t = [a_t, b*_t]`` (controlled agent, partner features) from a
  PPCA (Tipping & Bishop): ``z = W_s y + mu_s + eps``, ``y ~ N(0, I_q)``, ``eps ~ N(0, sigma_s^2 I)``,
  so ``z | s ~ N(mu_s, W_s W_s^T + sigma_s^2 I)``: the HMM gives the phase, the state's PPCA the
  correlation between the two people in that phase (paper eq. 2 with the state as the temporal
  context).
* Partner features ``b*_t = [b_t, b_t - b_{t-d}, ..., b_t - b_{t-nd}]`` (``velocity_lag`` d,
  ``n_lags`` n; default d = 2, n = 3: 0.6 s of history at 10 Hz; n = 1 is a velocity, d = 0 the
  frame alone). This departs from the paper's 20-frame temporal embedding (eq. 1): the HMM
  state already carries the temporal context, so a short, subsampled embedding is enough to say
  where in the phase the partner is and where it is going; a 20-frame window would need far more
  data per state. History is primed: before n d frames exist the first frame is repeated.
* Every column is standardised by its training mean and standard deviation (floored at
  ``1e-6`` of the mean variance), so the isotropic noise ``sigma_s^2`` and ``reg_covar`` are
  relative to each dimension's spread: the model is the same in radians, metres or millimetres.
* Training: Baum-Welch (paper ref. [20], as PM-IM). The M-step for the emissions is the
  responsibility-weighted PPCA of Tipping & Bishop's mixture of PPCA in closed form: with the
  state's weighted mean mu_s and covariance S_s, ``W_s = U_q (L_q - sigma^2 I)^1/2`` and
  ``sigma_s^2`` the mean of the discarded eigenvalues. Where the paper is silent:
  - a fixed prior keeps states with few frames proper: the M-step fits the PPCA to
    ``S'_s = (N_s S_s + nu r I) / (N_s + nu)`` (r = ``reg_covar``, nu = 1 frame), which is the
    exact maximiser of the log-likelihood plus ``-nu/2 (log|C_s| + r tr C_s^-1)`` per state;
    transitions and start probabilities get Dirichlet pseudo-counts ``transition_floor`` on the
    allowed entries. The monitored objective (``log_likelihood_``: log-likelihood plus these log
    priors) is therefore non-decreasing at every iteration (EM for a MAP estimate); ``converged_``
    is set only on a non-negative gain below ``tol`` nats per frame. No re-seeding (it would break
    monotonicity): the prior keeps empty states finite instead.
  - ``topology="left_right"`` (default): each state goes to itself or the next, and the last to
    the first (so repeated interactions in a continuous stream are followed); initialised by
    cutting every trial into n equal-time segments. ``"ergodic"``: all transitions, K-means
    initialisation (k-means++ seeded by ``random_state``).
  - ``n_states=None`` adapts to the data: about one state per ``frames_per_state`` frames of
    the median trial, in [2, 12] (capped, with a warning, by the shortest trial for left-to-right
    models); ``n_components=None`` uses q = min(3, D - 1).
* Online (``stepper``): the forward filter of every behaviour with the partner's marginal
  ``b* | s ~ N(mu_b, W_b W_b^T + sigma^2 I)`` evaluated by Woodbury/low rank (O(q D_b) per
  state: one stacked GEMV for all states of all behaviours, float64). Per frame it returns
  ``log p(b*_t | b*_<t, h)`` per behaviour (the library's selection sums these). With
  ``response_model="ppca"`` the response of
  behaviour h is the filtered-posterior-weighted conditional mean ``sum_s w_s E[a | b*, s]`` with
  ``E[a | b*, s] = mu_a + W_a M_b^-1 W_b^T (b* - mu_b)`` (``M_b = W_b^T W_b + sigma^2 I``) and the
  per-dimension variance by the law of total variance over states.
* Default response (``response_model="linear"``, ``coupling_ridge`` 1000,
  ``response_smoothing`` 0.3): per state a responsibility-weighted *ridge* regression
  ``a = K_s b* + c_s`` fitted after EM on the standardised features (the HMM and its likelihoods
  are unchanged), with a penalty of ``coupling_ridge`` frames on K_s, so that a state's
  coupling is shrunk towards its mean of a unless many frames support it; the response is
  ``sum_s w_s (K_s b*_t + c_s)`` with the weights w the filtered posterior smoothed over
  frames (``w_t = s w_{t-1} + (1 - s) alpha_t``: the filtered posterior jumps between adjacent
  states from frame to frame; the smoothing costs about one frame of lag). How the responses
  compare on the real recordings, and the command that measures it: doc/evaluation.md, "What was
  tried for hmm_ppca_im". The full PPCA coupling ``W_a M_b^-1 W_b^T (b* - mu_b)``
  and the unshrunk regression over-fit: with 100+ partner features and a few hundred frames
  per state they make spurious loadings (within a phase the follower's free hand moves
  independently of the partner). ``response_model="ppca"`` is the paper's full proposal (the
  PPCA conditional per state): prefer it with many demonstrations per behaviour;
  ``"state_mean"``: no coupling, the posterior-weighted state means of a (the phase alone).

* Anticipation (beyond the paper; its first future-work item is predicting the partner): the
  response ``k`` frames ahead weights the states by the response weights propagated through
  the behaviour's transitions, ``w_t A^k``, each state still answering with its coupling to the
  partner's features now (``K_s b*_t + c_s``: the partner's future features are not known;
  the coupling is shrunk towards the state's mean anyway). The partner's forecast propagates
  the filtered posterior step by step and mixes the states' partner means (PPCA mean) and
  variances (``W W^T + sigma^2``).

Data: ``fit({behaviour: [(A, B), ...]})`` with A (T, Da) the controlled agent and B (T, Db) the
partner, float64, at the model rate.
"""
from __future__ import annotations

import time

import numpy as np

from .base import InteractionModel, Param, check_demos
from .codecs import hmm_ppca_im_arrays, read_behaviors, read_hmm_ppca_im
from .hmm import counts_from_responsibilities, e_step_log, run_em
from .hmm_ppca_online import HMMPPCAOnline, HMMPPCAStepper, partner_features
from .numerics import LOG_2PI, check_random_state, kmeans, ppca_from_cov, ppca_terms

__all__ = ["HMMPPCAIM", "HMMPPCAStepper", "partner_features"]

_PRIOR_FRAMES = 1.0            # nu: weight of the covariance prior, in frames
_TOPOLOGIES = ("left_right", "ergodic")
_RESPONSES = ("ppca", "state_mean", "linear")


def _ppca_log_density(Z, mu, W, sigma2):
    """log N(z; mu, W W^T + sigma2 I) per row of Z (T, D), by Woodbury."""
    P, _, logdet = ppca_terms(W, sigma2)
    d = Z - mu
    u = d @ W                                   # (T, q)
    y = d @ P.T
    quad = (np.einsum("td,td->t", d, d) - np.einsum("tq,tq->t", u, y)) / sigma2
    return -0.5 * (Z.shape[1] * LOG_2PI + logdet + quad)


class _BehaviourHMM:
    """Baum-Welch for one behaviour's HMM with PPCA emissions, in standardised units."""

    def __init__(self, n_states, q, topology, reg_covar, transition_floor, n_iter, tol, rng):
        self.n, self.q, self.topology = n_states, q, topology
        self.r, self.c = reg_covar, transition_floor
        self.n_iter, self.tol, self.rng = n_iter, tol, rng

    def _mask(self):
        n = self.n
        if self.topology == "ergodic":
            return np.ones((n, n), dtype=bool)
        m = np.eye(n, dtype=bool) | np.eye(n, k=1, dtype=bool)
        m[n - 1, 0] = True
        return m

    def _log_emissions(self, Z):
        return np.stack([_ppca_log_density(Z, self.mu[s], self.W[s], self.s2[s])
                         for s in range(self.n)], axis=1)

    def _m_step_emissions(self, Z, G):
        D = Z.shape[1]
        Ns = G.sum(axis=0)
        for s in range(self.n):
            if Ns[s] > 1e-10:
                self.mu[s] = G[:, s] @ Z / Ns[s]
            d = Z - self.mu[s]
            S = (d * G[:, s:s + 1]).T @ d
            S = (S + _PRIOR_FRAMES * self.r * np.eye(D)) / (Ns[s] + _PRIOR_FRAMES)
            self.W[s], self.s2[s] = ppca_from_cov(S, self.q)

    def _m_step_transitions(self, start_counts, trans_counts):
        mask = self._mask()
        pc = np.where(mask, trans_counts + self.c, 0.0)
        self.A = pc / pc.sum(axis=1, keepdims=True)
        sp = start_counts + self.c
        self.pi = sp / sp.sum()

    def _log_prior(self):
        D = self.mu.shape[1]
        lp = 0.0
        for s in range(self.n):
            P, _, logdet = ppca_terms(self.W[s], self.s2[s])
            # tr(C^-1) = (D - tr(W P)) / s2 (Woodbury)
            tr_inv = (D - np.sum(self.W[s] * P.T)) / self.s2[s]
            lp += -0.5 * _PRIOR_FRAMES * (logdet + self.r * tr_inv)
        with np.errstate(divide="ignore"):
            lp += self.c * (np.sum(np.log(self.A[self._mask()])) + np.sum(np.log(self.pi)))
        return float(lp)

    def _e_step(self, Zs):
        """Forward-backward in log space for all trials at once (:func:`~.hmm.e_step_log`)."""
        mask = self._mask()
        with np.errstate(divide="ignore"):
            logA = np.where(mask, np.log(np.where(mask, self.A, 1.0)), -np.inf)
            logpi = np.log(self.pi)
        return e_step_log(self._log_emissions(np.concatenate(Zs)), [len(z) for z in Zs], logpi, logA)

    def fit(self, Zs, progress=None, label=""):
        n, q = self.n, self.q
        Z = np.concatenate(Zs)
        D = Z.shape[1]
        # initial responsibilities
        if self.topology == "left_right":
            G = np.concatenate([np.eye(n)[np.minimum((np.arange(len(z)) * n) // len(z), n - 1)]
                                for z in Zs])
        else:
            G = np.eye(n)[kmeans(Z, n, self.rng, n_iter=50)]
        self.mu = np.zeros((n, D))
        self.W = np.zeros((n, D, q))
        self.s2 = np.ones(n)
        self._m_step_emissions(Z, G)
        self._m_step_transitions(*counts_from_responsibilities(G, [len(z) for z in Zs]))

        def e_step():
            ll, G, starts, trans = self._e_step(Zs)
            return ll + self._log_prior(), (ll, G, starts, trans)   # objective of the current parameters

        def m_step(stats):
            _, G, starts, trans = stats
            self._m_step_emissions(Z, G)
            self._m_step_transitions(starts, trans)

        def report(it, obj, stats):
            if progress is not None:
                progress(f"[train] {label} EM iteration {it + 1}: log-likelihood {stats[0]:.1f} "
                         f"(objective {obj:.1f})")

        hist, converged, stats = run_em(e_step, m_step, self.n_iter, self.tol, frames=len(Z),
                                        report=report)
        G = stats[1]
        self.log_likelihood_ = np.asarray(hist)
        self.n_iter_ = len(hist)
        self.converged_ = converged
        self.gamma_ = G
        return self


class HMMPPCAIM(InteractionModel):
    __doc__ = __doc__

    name = "hmm_ppca_im"
    title = "HMM-PPCA-IM"
    PARAMS = (
        Param("n_states", None, "int_or_none",
              "HMM states per behaviour (None: about one per frames_per_state frames of the "
              "median trial, in [2, 12])", low=1),
        Param("frames_per_state", 3.0, "float",
              "frames of the median trial per state when n_states is None", low=0.5),
        Param("n_components", None, "int_or_none",
              "latent dimensions q of each state's PPCA (None: min(3, D - 1))", low=1),
        Param("velocity_lag", 2, "int",
              "frames between the partner's history samples (0: the frame alone)", low=0, high=100),
        Param("n_lags", 3, "int",
              "partner features [b_t, b_t - b_{t-k lag}, k = 1..n_lags] (1: a velocity); the "
              "default spans 0.6 s at 10 Hz", low=0, high=50),
        Param("topology", "left_right", "str",
              "transitions: left_right (self, next, last->first) or ergodic", choices=_TOPOLOGIES),
        Param("response_model", "linear", "str",
              "response per state: the PPCA conditional E[a | b*, s], the state's mean of a "
              "(no coupling), or a weighted ridge regression b* -> a",
              choices=_RESPONSES),
        Param("coupling_ridge", 1000.0, "float",
              "response_model=linear: ridge penalty on each state's coupling b* -> a, in frames "
              "of standardised partner features (shrinks the coupling towards the state mean; "
              "0: least squares)", low=0.0),
        Param("response_smoothing", 0.3, "float",
              "the response's state weights are the filtered posterior smoothed over frames, "
              "w_t = s w_{t-1} + (1 - s) alpha_t (0: the filtered posterior itself)",
              low=0.0, high=0.99, runtime=True),
        Param("standardize", "dimension", "str",
              "column scaling before the PPCAs: one scale per block (the agent, the partner, "
              "the partner's velocity) or per dimension", choices=("block", "dimension")),
        Param("reg_covar", 1e-2, "float",
              "covariance prior, relative to each dimension's variance", low=0.0),
        Param("transition_floor", 1e-2, "float",
              "Dirichlet pseudo-count on allowed transitions and starts", low=0.0),
        Param("n_iter", 30, "int", "maximum Baum-Welch iterations", low=1),
        Param("tol", 1e-4, "float", "stop on a non-negative gain below this, nats per frame",
              low=0.0),
        Param("random_state", 0, "int", "seed (K-means initialisation of ergodic models)", low=0),
    )

    # -- fitting -----------------------------------------------------------------------------
    def _sizes(self, trials, D, progress):
        lengths = np.array([len(a) for a, _ in trials])
        total = int(lengths.sum())
        if self.n_states is None:
            n = int(np.clip(round(np.median(lengths) / self.frames_per_state), 2, 12))
        else:
            n = int(self.n_states)
        n_max = max(1, min(total // 2, int(np.min(lengths)) if self.topology == "left_right" else total))
        if n > n_max:
            if progress is not None:
                progress(f"[train] warning: {n} states from {total} frames (shortest trial "
                         f"{int(lengths.min())}) is too many; using {n_max}")
            n = n_max
        q = min(3, D - 1) if self.n_components is None else int(self.n_components)
        if q > D - 1:
            if progress is not None:
                progress(f"[train] warning: n_components {q} >= {D} features; using {D - 1}")
            q = D - 1
        return n, max(q, 1)

    def fit(self, demos, progress=None) -> "HMMPPCAIM":
        self.validate_params()
        demos, da, db = check_demos(demos)
        lag = int(self.velocity_lag)
        t0 = time.perf_counter()
        # global standardisation (one scale for all behaviours: one input transform online)
        Zall = np.concatenate([np.concatenate([A, partner_features(B, lag, int(self.n_lags))], axis=1)
                               for trials in demos.values() for A, B in trials])
        offset = Zall.mean(axis=0)
        var = Zall.var(axis=0)
        if self.standardize == "block":
            # one scale per block (a, b, velocity of b): keeps each person's geometry
            bounds = [0, da, da + db, Zall.shape[1]]
            for lo, hi in zip(bounds[:-1], bounds[1:]):
                if hi > lo:
                    var[lo:hi] = var[lo:hi].mean()
        scale = np.sqrt(np.maximum(var, 1e-6 * max(float(var.mean()), 1e-300)))
        D = Zall.shape[1]
        rng = check_random_state(self.random_state)
        hmms = []
        for i, (name, trials) in enumerate(demos.items()):
            n, q = self._sizes(trials, D, progress)
            if progress is not None:
                progress(f"[train] hmm_ppca_im behaviour {i + 1}/{len(demos)} {name!r}: "
                         f"{len(trials)} trials, {sum(len(a) for a, _ in trials)} frames, "
                         f"{n} states, q={q}")
            Zs = [(np.concatenate([A, partner_features(B, lag, int(self.n_lags))], axis=1) - offset) / scale
                  for A, B in trials]
            hmm = _BehaviourHMM(n, q, self.topology, self.reg_covar, self.transition_floor,
                                self.n_iter, self.tol, rng).fit(Zs, progress, name)
            if self.response_model == "linear":
                hmm.coef = self._fit_linear(Zs, hmm.gamma_, da)
            hmms.append(hmm)
        self._set_fitted(list(demos), da, db, offset, scale, hmms)
        self.log_likelihood_ = {b: h.log_likelihood_ for b, h in zip(self.behaviors_, hmms)}
        self.n_iter_ = {b: h.n_iter_ for b, h in zip(self.behaviors_, hmms)}
        self.converged_ = all(h.converged_ for h in hmms)
        self.fit_seconds_ = time.perf_counter() - t0
        if progress is not None:
            progress(f"[train] hmm_ppca_im done in {self.fit_seconds_:.2f} s")
        return self

    def _fit_linear(self, Zs, G, da):
        """Per state, responsibility-weighted ridge a = K b* + c (standardised units):
        returns (n, da, Db* + 1) coefficients [K, c] and (n, da) residual variances."""
        Z = np.concatenate(Zs)
        X = np.concatenate([Z[:, da:], np.ones((len(Z), 1))], axis=1)
        Y = Z[:, :da]
        n = G.shape[1]
        coef = np.empty((n, da, X.shape[1]))
        rvar = np.empty((n, da))
        ridge = np.eye(X.shape[1]) * max(float(self.coupling_ridge), 1e-6)
        ridge[-1, -1] = 0.0                                  # the intercept is not shrunk
        for s in range(n):
            w = G[:, s]
            Xw = X * w[:, None]
            K = np.linalg.solve(Xw.T @ X + ridge + 1e-9 * np.eye(X.shape[1]), Xw.T @ Y).T
            coef[s] = K
            res = Y - X @ K.T
            rvar[s] = (w @ res ** 2 + _PRIOR_FRAMES * self.reg_covar) / (w.sum() + _PRIOR_FRAMES)
        return coef, rvar

    def _set_fitted(self, behaviors, da, db, offset, scale, hmms):
        self.behaviors_ = list(behaviors)
        self.n_features_a_, self.n_features_b_ = int(da), int(db)
        self.offset_, self.scale_ = offset, scale
        self.n_states_ = np.array([h.n for h in hmms], dtype=np.int64)
        S = int(self.n_states_.sum())
        q = max(h.q for h in hmms)
        D = offset.shape[0]
        self.means_ = np.concatenate([h.mu for h in hmms])
        W = np.zeros((S, D, q))
        o = 0
        for h in hmms:
            W[o:o + h.n, :, :h.q] = h.W
            o += h.n
        self.components_ = W
        self.noise_variance_ = np.concatenate([h.s2 for h in hmms])
        self.startprob_ = np.concatenate([h.pi for h in hmms])
        self.transmat_ = np.zeros((S, S))
        o = 0
        for h in hmms:
            self.transmat_[o:o + h.n, o:o + h.n] = h.A
            o += h.n
        if self.response_model == "linear":
            self.linear_coef_ = np.concatenate([h.coef[0] for h in hmms])
            self.linear_var_ = np.concatenate([h.coef[1] for h in hmms])
        self._precompute()

    # -- precomputation for inference ----------------------------------------------------------
    def _precompute(self):
        self._online = HMMPPCAOnline.from_model(self)

    def online_view(self) -> HMMPPCAOnline:
        """The frozen view of this fitted model that inference reads (built once per fit/load)."""
        self.check_fitted()
        return self._online

    # -- inference -----------------------------------------------------------------------------
    def features(self, B) -> np.ndarray:
        """Partner features b* of a trial B (T, Db) (primed, as online)."""
        return self.online_view().features(B)

    def predict(self, B):
        """Offline run over one partner trial B (T, Db), the same maths as the stepper:
        returns dict ``log_likelihoods`` (T, H) per-frame log p(b*_t | b*_<t, h), ``mean``
        (T, H, Da), ``variance`` (T, H, Da), ``posterior`` (T, S) filtered state posteriors."""
        return self.online_view().predict(B, self.response_smoothing)

    def stepper(self) -> HMMPPCAStepper:
        return HMMPPCAStepper(self.online_view(), self.response_smoothing)

    def replicate(self, n_behaviors: int) -> "HMMPPCAIM":
        """A model whose ``n_behaviors`` behaviours all copy behaviour 0's HMM (for latency
        benchmarks over many behaviours without training them all)."""
        self.check_fitted()
        arrays, _ = self.to_arrays()
        n0 = int(self.n_states_[0])
        out = dict(arrays, n_states=np.full(n_behaviors, n0, dtype=np.int64),
                   transmat=np.kron(np.eye(n_behaviors), self.transmat_[:n0, :n0]))
        for k in ("means", "components", "noise_variance", "startprob", "linear_coef", "linear_var"):
            if k in arrays:
                out[k] = np.concatenate([arrays[k][:n0]] * n_behaviors)
        return type(self).from_arrays(self.get_params(), out,
                                      {"behaviors": [f"b{i}" for i in range(n_behaviors)]},
                                      self.n_features_a_, self.n_features_b_)

    # -- model files ----------------------------------------------------------------------------
    def to_arrays(self):
        self.check_fitted()
        return hmm_ppca_im_arrays(self)

    @classmethod
    def from_arrays(cls, params, arrays, info, n_features_a, n_features_b):
        m = cls(**params)
        m.validate_params()
        behaviors = read_behaviors(info)
        da, db = int(n_features_a), int(n_features_b)
        if da < 1 or db < 1:
            raise ValueError(f"feature counts must be positive, got {da}, {db}")
        Dstar = db * (1 + (int(m.n_lags) if int(m.velocity_lag) > 0 else 0))
        r = read_hmm_ppca_im(arrays, behaviors, da, Dstar, m.response_model == "linear")
        for k, v in r.items():
            setattr(m, k + "_", v)
        m.behaviors_ = behaviors
        m.n_features_a_, m.n_features_b_ = da, db
        m._precompute()
        return m
