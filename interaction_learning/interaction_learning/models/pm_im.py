"""PM-IM: the path-map HMM of the paper (section III-B), trained by K-means + Baum-Welch.

Each hidden state s emits two Gaussians, one per agent: p_A(a | s) for the controlled agent and
p_B(b | s) for the opponent; a and b are conditionally independent given s (paper Fig. 5), so
training is a standard Gaussian HMM on [a, b] with a block-diagonal covariance per state.

Implemented as the paper says: K-means initialisation on [a, b], then EM (Baum-Welch, Rabiner
[20]) over several sequences. Where the paper is silent:

* Forward-backward: the scaled passes of :mod:`.hmm` (any length, no underflow).
* Covariance floor, relative to the data: ``Lambda = reg_covar * v * I`` with ``v`` the mean
  per-dimension variance of the training frames (in a library: of all behaviours' frames, so
  that every behaviour has the same floor and their likelihoods stay comparable). Unit-free:
  angles in rad and positions in metres get the same relative floor (default 1: on the sample
  angle data this is the 0.1 rad the project always used; a fixed 1e-2 would be a 10 cm floor on
  positions). At the paper's operating point (55-70 states, ~120 frames, 54-D agents) most
  states own one or two frames; an unfloored full covariance is singular (that is where
  hmmlearn's GaussianHMM returns NaN).
* Baum-Welch is exactly monotone in the objective it reports (``log_likelihood_``): the
  log-likelihood of the HMM whose emissions are ``N(x; mu_s, Sigma_s) exp(-tr(Lambda
  Sigma_s^-1) / 2)``, the expected log-density of each frame jittered by N(0, Lambda). Its M-step
  maximiser is the floored covariance ``S + Lambda`` exactly (the plain log-likelihood with
  ``S + Lambda`` is not monotone). Start and transition rows are the maximisers under
  ``p >= transition_floor / N`` ("water-filling"; for ``left_right`` inside the band), so every
  state stays reachable. ``converged_`` only on a gain in ``[-round-off, tol)``; a larger
  decrease, which would be a bug, restores the previous parameters and warns.
  ``score``/``filter``/``predict`` use the plain Gaussians.
* States as stages of the behaviour (``init="time"``, a departure; the paper's is
  ``"kmeans"``): K-means states are clusters of poses, and across people of other poses the
  filter jumps between them. With ``"time"`` each training trial is cut uniformly in time into N
  segments (:func:`time_responsibilities`: a frame's weight for a state is its overlap with the
  state's segment, so every state has frames even from trials shorter than N), the emissions
  start as those frames' moments and the transitions as stage to next stage; Baum-Welch then
  re-times them. The cut is over all the frames the model sees, rest included: the trials carry
  no active range to the model, and the rest before and after the interaction is what the
  first and the last stages learn, their self-loops absorbing a longer or shorter rest (how
  well, on the development sets: doc/new_partners.md, "Timed by the phase").
* ``topology="left_right"`` (a departure; needs ``init="time"``): the transitions only from
  stage i to i..i+``max_jump`` (:func:`left_right_band`), start probabilities as in the ergodic
  model (estimated, floored over every state, so a partner met mid-behaviour can still be
  followed). Baum-Welch keeps the band: the M-step's water-filling runs inside it (the floor
  applies there only, zeros stay zero). The last stage self-loops with probability 1, so a chain
  at its end keeps a finite likelihood and the behaviours stay comparable in eq. 4. With the
  default ``"ergodic"`` topology the time init keeps every transition at least the floor: the
  stages' order is a strong preference, not a constraint.
* States are re-seeded only at initialisation (a K-means cluster left empty starts at a random
  training frame with the floor as covariance). During EM a state whose expected occupancy falls
  below ``min_occupancy`` frames keeps its emission parameters (a partial M-step: still monotone)
  instead of being estimated from almost no data; it can pick up frames again later.

At run time only the opponent is observed: ``ForwardFilter`` (:mod:`.pm_im_online`) updates the
filtered state posterior with p_B alone (one O(N^2) step per frame, causal); the response is the
controlled agent's emission mean under that posterior (``response="mean"``, continuous), the most likely
state's mean (``"map"``, the paper's), or ``"map_interp"`` (the two most likely states' means
weighted by their posterior, the paper's "interpolation"), with a per-joint variance.

Anticipation (beyond the paper, whose first future-work item is predicting the partner): the
response ``k`` frames ahead uses the filtered posterior propagated through the transitions,
``alpha_t A^k`` (the HMM's own prediction of the state k frames on, given the partner so far;
``A^k`` computed once per k), in place of ``alpha_t``; the partner's forecast over a horizon is
the same propagation step by step with the partner's emissions (mean and total variance).
"""
from __future__ import annotations

import warnings

import numpy as np

from .base import Param, PerBehaviorModel, check_trials, store_params
from .codecs import path_map_arrays, read_path_map
from .hmm import counts_from_responsibilities, e_step_scaling, forward_scaling, run_em, viterbi
from .numerics import check_random_state, kmeans
from .pm_im_online import RESPONSES, ForwardFilter, PMIMStepper, posterior_response
from .quadratic_emission import GaussianEmission

__all__ = ["PathMapHMM", "GaussianEmission", "ForwardFilter", "kmeans", "PMIM", "PMIMStepper",
           "select_n_states", "left_right_band", "time_responsibilities", "PARAMS", "INITS",
           "TOPOLOGIES"]


INITS = ("kmeans", "time")
TOPOLOGIES = ("ergodic", "left_right")

# Every hyper-parameter of PM-IM, its one default (PathMapHMM, PMIM and the CLIs read them).
PARAMS = (
    Param("n_states", 30, "int_or_list", "hidden states per behaviour (paper: 55-70 for martial "
          "arts), or several (MIN:MAX[:STEP] or a,b,c) to choose per behaviour by cross-validation",
          low=1, flag="states"),
    Param("covariance_type", "full", "str", "per-state covariance of each agent",
          choices=("full", "diag"), flag="covariance"),
    Param("reg_covar", 1.0, "float", "covariance floor as a fraction of the training data's mean "
          "per-dimension variance, the same for all behaviours (unit-free: rad or m alike; most "
          "states own few frames)", low=0.0),
    Param("n_iter", 50, "int", "Baum-Welch iteration limit", low=1, flag="iterations"),
    Param("tol", 1e-2, "float", "Baum-Welch stops when the log-likelihood gains less than this "
          "(negative: never)"),
    Param("min_occupancy", 1e-3, "float", "expected frames below which a state keeps its emission "
          "parameters during Baum-Welch", low=0.0),
    Param("transition_floor", 1e-6, "float", "lower bound on start and transition probabilities, "
          "times the number of states", low=0.0, high=0.5),
    Param("response", "mean", "str", "response rule: posterior mean, most likely state (paper) or "
          "the two most likely states interpolated", choices=RESPONSES, runtime=True),
    Param("cv_iterations", 20, "int", "Baum-Welch iterations per fold when cross-validating n_states",
          low=1),
    Param("random_state", 0, "int", "seed of the K-means initialisation", flag="seed"),
    Param("init", "kmeans", "str", "the initial states: clusters of poses by K-means on [a, b] "
          "(paper) or stages of the behaviour in time order (time: each trial cut into equal "
          "time segments, transitions from one stage to the next; what the command-line tools "
          "use with --features positions)", choices=INITS),
    Param("topology", "ergodic", "str", "the transitions: any state to any (ergodic; pm_im: "
          "the paper's, every one at least the floor) or forward along the stages (left_right; "
          "pm_im: up to max_jump stages at a time, needs init time)", choices=TOPOLOGIES),
    Param("max_jump", 2, "int", "left_right: the largest step forward along the stages in one "
          "frame (1: stay or next; 2: also skip one, for people faster than the training ones)",
          low=1),
)
_D = {p.name: p.default for p in PARAMS}


def _floored_weighted_covariances(X, W, means, floor):
    """Weighted scatters of X (T, D) with weights W (T, N) around ``means`` (N, D), plus
    diag(floor): one batched GEMM over centred frames (no 3-operand einsum)."""
    Wn = W / W.sum(axis=0)                                   # normalised weights (T, N)
    Xc = X[None] - means[:, None, :]                         # (N, T, D)
    S = np.swapaxes(Xc * Wn.T[:, :, None], 1, 2) @ Xc          # (N, D, D)
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    idx = np.arange(X.shape[1])
    S[:, idx, idx] += floor
    return S


def _floored_distribution(counts: np.ndarray, eps: float,
                          allowed: np.ndarray | None = None) -> np.ndarray:
    """Rows p maximising sum_j c_j log p_j subject to p_j >= eps, sum_j p_j = 1 (water-filling:
    p_j = max(c_j / mu, eps)); an all-zero row becomes uniform. ``allowed`` (boolean, the shape
    of ``counts``): the entries outside it are 0 and stay 0, the floor and the uniform row are
    over the allowed entries only (a banded transition matrix keeps its band)."""
    counts = np.asarray(counts, dtype=np.float64)
    R, N = counts.shape
    if allowed is not None:
        counts = np.where(allowed, counts, 0.0)
    total = counts.sum(axis=1, keepdims=True)
    empty = total[:, 0] <= 0
    clamped = np.zeros(counts.shape, dtype=bool)
    for _ in range(N):
        free = np.where(clamped, 0.0, counts)
        mass = 1.0 - eps * clamped.sum(axis=1, keepdims=True)
        p = np.where(clamped, eps, free * mass / np.maximum(free.sum(axis=1, keepdims=True), 1e-300))
        new = (p < eps) & ~clamped
        if allowed is not None:
            new &= allowed
        if not new.any():
            break
        clamped |= new
    if allowed is None:
        p[empty] = 1.0 / N
    else:
        p[empty] = allowed[empty] / allowed[empty].sum(axis=1, keepdims=True)
    return p


def _check_topology(init, topology):
    if topology == "left_right" and init != "time":
        raise ValueError("topology 'left_right' needs init 'time' (K-means clusters have no "
                         f"order along the behaviour), got init {init!r}")


def left_right_band(n_states: int, max_jump: int) -> np.ndarray:
    """The allowed transitions (N, N) of the left_right topology: from stage i to i..i+max_jump
    (the last stage only to itself: a chain at its end stays there, with a finite likelihood)."""
    step = np.arange(n_states)[None, :] - np.arange(n_states)[:, None]
    return (step >= 0) & (step <= int(max_jump))


def time_responsibilities(lengths, n_states: int) -> np.ndarray:
    """Each trial cut uniformly in time into ``n_states`` segments: frame t of a trial of L
    frames covers [t/L, (t+1)/L) of its duration, state s the segment [s/N, (s+1)/N), and the
    frame's weight for the state is the overlap times L ((sum L, N), rows summing to 1). Every
    state gets weight from every trial, also from trials shorter than N frames."""
    g = np.arange(n_states + 1) / n_states
    out = []
    for L in lengths:
        f = np.arange(L + 1) / L
        lo = np.maximum(f[:-1, None], g[None, :-1])
        hi = np.minimum(f[1:, None], g[None, 1:])
        out.append(np.clip(hi - lo, 0.0, None) * L)
    return np.concatenate(out)


class PathMapHMM:
    """Path-map HMM (PM-IM) for one behaviour.

    Parameters
    ----------
    n_states : number of hidden states N (paper: 55-70 for martial arts).
    covariance_type : "full" or "diag" (per agent, per state).
    reg_covar : covariance floor relative to the data: ``reg_covar`` times the mean
        per-dimension variance (``data_variance``, default: of the training frames) is added to
        every covariance's diagonal (see module docstring).
    n_iter, tol : Baum-Welch limits; converged when the total log-likelihood gains less than
        ``tol`` (and not less than -round-off); a negative ``tol`` never converges.
    min_occupancy : expected frames below which a state keeps its emission parameters.
    transition_floor : lower bound on start and transition probabilities, times N.
    response : "mean" | "map" | "map_interp" (see module docstring).
    random_state : seed of the K-means initialisation.
    verbose : print the log-likelihood per iteration.
    data_variance : the variance the floor is relative to (a library passes all behaviours').

    Fitted: ``startprob_`` (N,), ``transmat_`` (N, N), ``means_a_``/``covars_a_``,
    ``means_b_``/``covars_b_``, ``n_features_a_``, ``n_features_b_``, ``log_likelihood_``
    (per iteration, non-decreasing), ``n_iter_``, ``converged_``, ``n_reseeded_`` (states
    re-seeded at initialisation), ``covar_floor_a_``/``covar_floor_b_`` (the floors Lambda, per
    dimension).
    """

    def __init__(self, n_states=_D["n_states"], covariance_type=_D["covariance_type"],
                 reg_covar=_D["reg_covar"], n_iter=_D["n_iter"], tol=_D["tol"],
                 min_occupancy=_D["min_occupancy"], transition_floor=_D["transition_floor"],
                 response=_D["response"], random_state=_D["random_state"], verbose=False,
                 data_variance=None, init=_D["init"], topology=_D["topology"],
                 max_jump=_D["max_jump"]):
        store_params(self, locals())

    # -- validation ------------------------------------------------------------------------
    def _validate_params(self):
        if int(self.n_states) != self.n_states or self.n_states < 1:
            raise ValueError(f"n_states must be a positive integer, got {self.n_states!r}")
        if self.covariance_type not in ("full", "diag"):
            raise ValueError(f"covariance_type must be 'full' or 'diag', got {self.covariance_type!r}")
        if not self.reg_covar > 0:
            raise ValueError(f"reg_covar must be positive, got {self.reg_covar!r}")
        if self.response not in RESPONSES:
            raise ValueError(f"response must be one of {RESPONSES}, got {self.response!r}")
        if not 0 <= self.transition_floor < 1:
            raise ValueError(f"transition_floor must be in [0, 1), got {self.transition_floor!r}")
        if self.init not in INITS:
            raise ValueError(f"init must be one of {INITS}, got {self.init!r}")
        if self.topology not in TOPOLOGIES:
            raise ValueError(f"topology must be one of {TOPOLOGIES}, got {self.topology!r}")
        _check_topology(self.init, self.topology)
        if int(self.max_jump) != self.max_jump or self.max_jump < 1:
            raise ValueError(f"max_jump must be a positive integer, got {self.max_jump!r}")

    def _allowed_transitions(self):
        """The transitions the topology allows (N, N), None for ergodic (all)."""
        if self.topology == "ergodic":
            return None
        return left_right_band(int(self.n_states), int(self.max_jump))

    @staticmethod
    def _check_trials(trials):
        return check_trials(trials, why=" (PM-IM needs complete frames)")

    # -- emissions -------------------------------------------------------------------------
    def _set_emissions(self):
        self.emission_a_ = GaussianEmission(self.means_a_, self.covars_a_, self.covariance_type)
        self.emission_b_ = GaussianEmission(self.means_b_, self.covars_b_, self.covariance_type)
        with np.errstate(divide="ignore"):
            self._log_start = np.log(self.startprob_)
            self._log_trans = np.log(self.transmat_)

    def _estimate_covars(self, X, W, means, floor):
        """M-step covariances S + diag(floor): the exact maximiser of the floored objective (module
        docstring) for X (T, D) with weights W (T, N) around ``means`` (N, D)."""
        Nk = W.sum(axis=0)
        if self.covariance_type == "full":
            return _floored_weighted_covariances(X, W, means, floor)
        S = (W.T @ (X ** 2)) / Nk[:, None] - means ** 2
        return np.maximum(S, 0.0) + floor[None, :]

    # -- fitting ---------------------------------------------------------------------------
    def fit(self, trials) -> "PathMapHMM":
        """``trials``: iterable of (A, B), A (T, Da) controlled agent, B (T, Db) opponent."""
        self._validate_params()
        trials, da, db = self._check_trials(list(trials))
        A = np.concatenate([t[0] for t in trials])
        B = np.concatenate([t[1] for t in trials])
        lengths = np.array([len(t[0]) for t in trials])
        X = np.concatenate([A, B], axis=1)
        N = int(self.n_states)
        rng = check_random_state(self.random_state)
        self.n_features_a_, self.n_features_b_ = da, db

        v = self.data_variance
        if v is None:
            v = float(X.var(axis=0).mean()) if X.size else 0.0
        floor = np.full(X.shape[1], float(self.reg_covar) * (v if v > 0 else 1.0))
        self.covar_floor_a_, self.covar_floor_b_ = floor[:da], floor[da:]

        self.n_reseeded_ = 0
        self._band = self._allowed_transitions()
        if self.init == "time":
            # Stages by time: each trial cut into N equal segments (state s = segment s).
            W = time_responsibilities(lengths, N)
            start_counts, trans_counts = counts_from_responsibilities(W, lengths)
        else:
            # K-means on [a, b] (paper) -> responsibilities -> initial parameters.
            labels = kmeans(X, N, rng)
            W = np.zeros((X.shape[0], N))
            W[np.arange(X.shape[0]), labels] = 1.0
            starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
            start_counts = np.bincount(labels[starts], minlength=N).astype(float)
            trans_counts = np.zeros((N, N))
            for s, L in zip(starts, lengths):
                np.add.at(trans_counts, (labels[s:s + L - 1], labels[s + 1:s + L]), 1.0)
        self._m_step(X, W, start_counts, trans_counts, rng, da, initial=True)

        def e_step():
            log_b = self._log_emission_joint(A, B) + self._floor_penalty()
            ll, W, start_counts, trans_counts = e_step_scaling(
                log_b, lengths, self.startprob_, self.transmat_, self._log_start, self._log_trans)
            return ll, (W, start_counts, trans_counts)

        def report(it, ll, _):
            if self.verbose and (it % 10 == 0 or it + 1 == self.n_iter):
                print(f"  [PM-IM] iter {it + 1:3d}  log-likelihood {ll:14.3f}", flush=True)

        history, self.converged_, _ = run_em(
            e_step, lambda st: self._m_step(X, st[0], st[1], st[2], rng, da), self.n_iter, self.tol,
            snapshot=self._get_params, restore=self._set_params, report=report,
            name="PM-IM Baum-Welch", objective="log-likelihood")
        self.log_likelihood_ = np.asarray(history)
        self.n_iter_ = len(history)
        return self

    _PARAM_NAMES = ("startprob_", "transmat_", "means_a_", "means_b_", "covars_a_", "covars_b_")

    def _get_params(self):
        return {k: getattr(self, k) for k in self._PARAM_NAMES}

    def _set_params(self, params):
        for k, v in params.items():
            setattr(self, k, v)
        self._set_emissions()

    def _floor_penalty(self):
        """Per state -tr(Lambda Sigma_s^-1) / 2 over both agents (N,): the training objective's
        emission is N(x; mu_s, Sigma_s) exp(-tr(Lambda Sigma_s^-1) / 2), the expected log-density
        of the frame jittered by N(0, Lambda); S + Lambda maximises it exactly."""
        out = 0.0
        for em, floor in ((self.emission_a_, self.covar_floor_a_), (self.emission_b_, self.covar_floor_b_)):
            if em.covariance_type == "full":
                prec_diag = np.einsum("nde,nde->nd", em.prec_chol, em.prec_chol)
            else:
                prec_diag = em.prec_chol ** 2
            out = out - 0.5 * prec_diag @ floor
        return out[None, :]

    def _log_emission_joint(self, A, B):
        return self.emission_a_.log_prob(A) + self.emission_b_.log_prob(B)

    def _m_step(self, X, W, start_counts, trans_counts, rng, da, initial=False):
        """Exact constrained maximiser of the expected complete-data log-likelihood (module
        docstring). ``initial``: after K-means, empty states are re-seeded at random frames;
        during EM, states below ``min_occupancy`` keep their emission parameters."""
        N = W.shape[1]
        Nk = W.sum(axis=0)
        dead = Nk < max(self.min_occupancy, 1e-12)
        if initial and dead.any():
            worst = rng.choice(X.shape[0], size=int(dead.sum()), replace=False)
            W = W.copy()
            W[:, dead] = 0.0
            W[worst, np.flatnonzero(dead)] = 1.0
            Nk = W.sum(axis=0)
            self.n_reseeded_ += int(dead.sum())
            dead[:] = False
        live = ~dead
        Wl = W[:, live]
        means = (Wl.T @ X) / Nk[live, None]
        Xa, Xb = X[:, :da], X[:, da:]
        ma, mb = means[:, :da], means[:, da:]
        ca = self._estimate_covars(Xa, Wl, ma, self.covar_floor_a_)
        cb = self._estimate_covars(Xb, Wl, mb, self.covar_floor_b_)
        for k, new in (("means_a_", ma), ("means_b_", mb), ("covars_a_", ca), ("covars_b_", cb)):
            if dead.any():           # the states below min_occupancy keep their parameters
                new, old = getattr(self, k).copy(), new
                new[live] = old
            setattr(self, k, new)
        eps = float(self.transition_floor) / N
        self.startprob_ = _floored_distribution(start_counts[None], eps)[0]
        self.transmat_ = _floored_distribution(trans_counts, eps, getattr(self, "_band", None))
        self._set_emissions()

    def _forward(self, log_b):
        """Scaled forward pass on one sequence (:func:`~.hmm.forward_scaling`)."""
        return forward_scaling(log_b, self.startprob_, self.transmat_, self._log_start, self._log_trans)

    # -- inference -------------------------------------------------------------------------
    def _check_fitted(self):
        if not hasattr(self, "transmat_"):
            raise RuntimeError("this PathMapHMM is not fitted yet: call fit() first")

    def _check_b(self, B):
        B = np.asarray(B, dtype=np.float64)
        if B.ndim != 2 or B.shape[1] != self.n_features_b_:
            raise ValueError(f"B must be (frames, {self.n_features_b_}), got {B.shape}")
        if not np.all(np.isfinite(B)):
            raise ValueError("B contains NaN or inf")
        return B

    def score(self, A, B) -> float:
        """log p(a_1..T, b_1..T) of one trial under the joint (both agents) model."""
        self._check_fitted()
        _, logc, _, _ = self._forward(self._log_emission_joint(np.asarray(A, float), self._check_b(B)))
        return float(logc.sum())

    def score_opponent(self, B) -> float:
        """log p(b_1..T) with the controlled agent marginalised out (paper eq. 4)."""
        self._check_fitted()
        _, logc, _, _ = self._forward(self.emission_b_.log_prob(self._check_b(B)))
        return float(logc.sum())

    def filter(self, B):
        """Causal filtered posteriors p(s_t | b_1..t) (T, N) and per-frame log p(b_t | b_<t)."""
        self._check_fitted()
        alpha, logc, _, _ = self._forward(self.emission_b_.log_prob(self._check_b(B)))
        return alpha, logc

    def viterbi(self, B):
        """Most likely state path given the opponent's frames (paper), and its log-probability."""
        self._check_fitted()
        return viterbi(self.emission_b_.log_prob(self._check_b(B)), self._log_start, self._log_trans)

    def response_from_posterior(self, post: np.ndarray, response: str | None = None):
        """Controlled agent's response (T, Da) and per-joint variance (T, Da) from state
        posteriors (T, N)."""
        mu = self.means_a_
        return posterior_response(post, response or self.response, mu,
                                  self.emission_a_.variances + mu ** 2)

    def predict(self, B, response: str | None = None, return_variance=False):
        """Controlled agent's angles for every frame of the opponent trial B (causal filter)."""
        post, _ = self.filter(B)
        mean, var = self.response_from_posterior(post, response)
        return (mean, var) if return_variance else mean


def select_n_states(trials, candidates, n_folds=None, random_state=_D["random_state"], **hmm_params):
    """Number of PM-IM states by cross-validation on the training trials (paper): for each
    candidate, train on all but one fold of trials and score the held-out trials' joint
    log-likelihood per frame; returns (best, {candidate: mean held-out log-lik per frame})."""
    trials = list(trials)
    if len(trials) < 2:
        raise ValueError("cross-validation needs at least 2 trials")
    n_folds = min(n_folds or len(trials), len(trials))
    folds = np.array_split(np.arange(len(trials)), n_folds)
    scores = {}
    for n in candidates:
        total, frames = 0.0, 0
        for fold in folds:
            held = set(fold.tolist())
            train = [t for i, t in enumerate(trials) if i not in held]
            if sum(len(a) for a, _ in train) < n:
                total = -np.inf
                break
            m = PathMapHMM(n_states=n, random_state=random_state, **hmm_params).fit(train)
            for i in fold:
                A, B = trials[i]
                total += m.score(A, B)
                frames += len(A)
        scores[int(n)] = total / max(frames, 1)
    best = max(scores, key=scores.get)
    return best, scores


class PMIM(PerBehaviorModel):
    """PM-IM (paper III-B) as a library algorithm: one :class:`PathMapHMM` per behaviour, the
    state count per behaviour given or chosen by cross-validation (``n_states`` a list),
    stepped together by :class:`PMIMStepper`."""

    name = "pm_im"
    title = "PM-IM"
    PARAMS = PARAMS

    def _hmm_params(self):
        return dict(covariance_type=self.covariance_type, reg_covar=self.reg_covar, tol=self.tol,
                    min_occupancy=self.min_occupancy, transition_floor=self.transition_floor,
                    response=self.response, random_state=self.random_state,
                    data_variance=getattr(self, "data_variance_", None), init=self.init,
                    topology=self.topology, max_jump=self.max_jump)

    def validate_params(self) -> None:
        super().validate_params()
        _check_topology(self.init, self.topology)

    def fit(self, demos, progress=None):
        self.cv_scores_ = {}
        # One covariance floor for every behaviour (reg_covar x the mean per-dimension variance
        # of all behaviours' frames): per-behaviour floors would make the behaviours'
        # likelihoods incomparable and bias the selection.
        frames = [np.concatenate([np.asarray(a, float), np.asarray(b, float)], axis=1)
                  for trials in dict(demos).values() for a, b in trials]
        self.data_variance_ = float(np.concatenate(frames).var(axis=0).mean()) if frames else None
        return super().fit(demos, progress)

    def _new_estimator(self, behavior, trials):
        n = self.n_states
        # Short data: K-means needs a frame per state and a state's covariance a few; the default
        # state count is capped at half the behaviour's frames, with a warning.
        frames = int(sum(len(a) for a, _ in trials))
        fold_frames = frames - max(len(a) for a, _ in trials) if len(trials) > 1 else frames
        cap = max(1, (fold_frames if isinstance(n, list) and len(n) > 1 else frames) // 2)
        wanted = n if isinstance(n, list) else [n]
        if max(wanted) > cap and n == _D["n_states"]:   # only the default adapts; a chosen count
            # the data cannot give fails in K-means with the counts named
            kept = sorted({min(int(k), cap) for k in wanted})
            warnings.warn(f"PM-IM: behaviour {behavior!r} has {frames} training frames, too few "
                          f"for {max(wanted)} states; using {kept if len(kept) > 1 else kept[0]}",
                          UserWarning, stacklevel=3)
            n = kept if isinstance(n, list) else kept[0]
        if isinstance(n, list):
            if len(n) == 1:
                n = n[0]
            else:
                n, scores = select_n_states(trials, n, n_iter=min(self.n_iter, self.cv_iterations),
                                            **self._hmm_params())
                self.cv_scores_[behavior] = scores
        return PathMapHMM(n_states=int(n), n_iter=self.n_iter, **self._hmm_params())

    def describe_behavior(self, h):
        m = self.estimators_[h]
        cv = self.cv_scores_.get(self.behaviors_[h]) if hasattr(self, "cv_scores_") else None
        text = f"{m.n_states} states, {m.n_iter_} EM iterations, log-likelihood {m.log_likelihood_[-1]:.1f}"
        if cv:
            text += " (cross-validated; held-out log-lik/frame " + ", ".join(
                f"{k}: {v:.1f}" for k, v in cv.items()) + ")"
        return text

    def stepper(self) -> PMIMStepper:
        self.check_fitted()
        return PMIMStepper(self.behaviors_, self.estimators_, self.response)

    def to_arrays(self):
        arrays, info = super().to_arrays()
        if getattr(self, "cv_scores_", None):
            info["cv_scores"] = {b: {str(k): v for k, v in s.items()} for b, s in self.cv_scores_.items()}
        return arrays, info

    def _estimator_arrays(self, i, m):
        return path_map_arrays(m)

    @classmethod
    def from_arrays(cls, params, arrays, info, n_features_a, n_features_b):
        self = super().from_arrays(params, arrays, info, n_features_a, n_features_b)
        self.cv_scores_ = {}
        return self

    def _estimator_from_arrays(self, i, arrays, entry, da, db):
        r = read_path_map(arrays, i, entry, self.covariance_type, da, db)
        m = PathMapHMM(n_states=r["n_states"], n_iter=self.n_iter, **self._hmm_params())
        for k in ("transmat", "startprob", "means_a", "covars_a", "means_b", "covars_b"):
            setattr(m, k + "_", r[k])
        band = m._allowed_transitions()
        if band is not None and np.any(r["transmat"][~band] != 0):
            raise ValueError(f"array 'b{i}/transmat' has transitions outside the {m.topology} "
                             f"band (stay or up to {m.max_jump} stages forward)")
        m.n_features_a_, m.n_features_b_ = da, db
        m.n_iter_ = r["n_iter"]
        m.log_likelihood_ = np.array([r["log_likelihood"]])
        try:
            m._set_emissions()
        except np.linalg.LinAlgError:
            raise ValueError(f"behaviour {i}: a covariance of 'b{i}/covars_a' or "
                             f"'b{i}/covars_b' is not positive definite") from None
        return m
