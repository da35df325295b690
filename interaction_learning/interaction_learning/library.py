"""Behaviour libraries: one interaction model per behaviour, run in parallel, selected by
likelihood (paper eq. 4), for both PPCA-IM and PM-IM behind one ``predict`` / ``online`` API.

Selection (paper eq. 4 picks the model with the highest likelihood of the opponent's
observations). Here the evidence of behaviour h at frame t is the log-likelihood of the recent
window of ``window`` frames, ``sum_{k=t-window+1..t} log p(b_k | b_<k, h)`` for PM-IM (the
forward filter's per-frame increments) and ``sum_k log p(b*_k | h)`` for PPCA-IM (the density of
each frame's temporal embedding). The selected behaviour changes only when another one beats it
by more than ``hysteresis`` nats, so near ties do not flip-flop.
"""
from __future__ import annotations

import time

import numpy as np

from .models.pm_im import ForwardFilter, PathMapHMM
from .models.ppca_im import EmbeddingWindow, PPCAInteractionModel, TemporalEmbedding

__all__ = ["InteractionLibrary", "OnlinePredictor", "BehaviorSelector", "select_n_states"]

ALGORITHMS = ("ppca", "pmim")


class BehaviorSelector:
    """Argmax with hysteresis over per-behaviour scores."""

    def __init__(self, hysteresis: float = 2.0):
        if not hysteresis >= 0:
            raise ValueError(f"hysteresis must be >= 0, got {hysteresis!r}")
        self.hysteresis = float(hysteresis)
        self.current = -1

    def reset(self) -> None:
        self.current = -1

    def update(self, scores: np.ndarray) -> int:
        best = int(np.argmax(scores))
        if self.current < 0 or scores[best] > scores[self.current] + self.hysteresis:
            self.current = best
        return self.current


class InteractionLibrary:
    """A library of interaction models, one per behaviour (or one over all for PPCA-IM).

    Parameters
    ----------
    algorithm : "ppca" (PPCA-IM) or "pmim" (PM-IM).
    tau, n_components, variance_retained : PPCA-IM (see :class:`PPCAInteractionModel`).
    n_states : PM-IM states: an int, or a dict behaviour -> int.
    covariance_type, reg_covar, n_iter, response : PM-IM (see :class:`PathMapHMM`).
    shared_model : PPCA-IM only: one model over all behaviours' trials (no selection needed).
    window, hysteresis : behaviour selection (see module docstring).
    max_iter, tol : PPCA EM limits.
    random_state : seed; verbose : progress output.

    Fitted: ``behaviors_`` (list), ``models_`` (list, same order), ``n_features_a_``,
    ``n_features_b_``, ``n_trials_`` and ``n_frames_`` per behaviour, ``fit_seconds_``.
    """

    def __init__(self, algorithm="pmim", tau=20, n_components=None, variance_retained=0.95,
                 n_states=60, covariance_type="full", reg_covar=1e-2, n_iter=50, response="mean",
                 shared_model=False, window=10, hysteresis=2.0, max_iter=500, tol=1e-5,
                 random_state=0, verbose=False):
        self.algorithm = algorithm
        self.tau = tau
        self.n_components = n_components
        self.variance_retained = variance_retained
        self.n_states = n_states
        self.covariance_type = covariance_type
        self.reg_covar = reg_covar
        self.n_iter = n_iter
        self.response = response
        self.shared_model = shared_model
        self.window = window
        self.hysteresis = hysteresis
        self.max_iter = max_iter
        self.tol = tol
        self.random_state = random_state
        self.verbose = verbose

    # -- construction ----------------------------------------------------------------------
    def _new_model(self, behavior: str):
        if self.algorithm == "ppca":
            return PPCAInteractionModel(self.tau, self.n_components, self.variance_retained,
                                        self.max_iter, self.tol, random_state=self.random_state)
        n = self.n_states[behavior] if isinstance(self.n_states, dict) else self.n_states
        return PathMapHMM(n_states=n, covariance_type=self.covariance_type, reg_covar=self.reg_covar,
                          n_iter=self.n_iter, response=self.response,
                          random_state=self.random_state, verbose=self.verbose)

    def _validate(self):
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {self.algorithm!r}")
        if int(self.window) != self.window or self.window < 1:
            raise ValueError(f"window must be a positive integer, got {self.window!r}")
        if self.shared_model and self.algorithm != "ppca":
            raise ValueError("shared_model is a PPCA-IM option (PM-IM is one HMM per behaviour)")

    def fit(self, demos) -> "InteractionLibrary":
        """``demos``: mapping behaviour name -> list of (A, B) trials."""
        self._validate()
        demos = {str(k): list(v) for k, v in dict(demos).items()}
        if not demos:
            raise ValueError("no behaviours given")
        for name, trials in demos.items():
            if not trials:
                raise ValueError(f"behaviour {name!r} has no trials")
        t0 = time.perf_counter()
        if self.shared_model:
            groups = {"all": [t for trials in demos.values() for t in trials]}
        else:
            groups = demos
        self.behaviors_, self.models_ = [], []
        self.n_trials_, self.n_frames_ = {}, {}
        for i, (name, trials) in enumerate(groups.items()):
            if self.verbose:
                print(f"[train] {self.algorithm} behaviour {i + 1}/{len(groups)} {name!r}: "
                      f"{len(trials)} trials, {sum(len(a) for a, _ in trials)} frames", flush=True)
            t1 = time.perf_counter()
            model = self._new_model(name).fit(trials)
            if self.verbose:
                what = (f"latent dims {model.ppca_.n_components_}, {model.ppca_.n_iter_} EM iterations"
                        if self.algorithm == "ppca" else
                        f"{model.n_states} states, {model.n_iter_} EM iterations, "
                        f"log-likelihood {model.log_likelihood_[-1]:.1f}")
                print(f"[train]   done in {time.perf_counter() - t1:.2f} s ({what})", flush=True)
            self.behaviors_.append(name)
            self.models_.append(model)
            self.n_trials_[name] = len(trials)
            self.n_frames_[name] = int(sum(len(a) for a, _ in trials))
        m0 = self.models_[0]
        self.n_features_a_, self.n_features_b_ = m0.n_features_a_, m0.n_features_b_
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    @classmethod
    def from_models(cls, behaviors, models, **params) -> "InteractionLibrary":
        """Assemble a library from fitted models (used when loading a model file)."""
        lib = cls(**params)
        lib._validate()
        lib.behaviors_, lib.models_ = list(behaviors), list(models)
        lib.n_features_a_ = models[0].n_features_a_
        lib.n_features_b_ = models[0].n_features_b_
        return lib

    # -- batch inference -------------------------------------------------------------------
    def _check_fitted(self):
        if not hasattr(self, "models_"):
            raise RuntimeError("this InteractionLibrary is not fitted yet: call fit() first")

    def warmup_frames(self) -> int:
        """Frames consumed before the first response (tau for PPCA-IM, 0 for PM-IM)."""
        return int(self.tau) if self.algorithm == "ppca" else 0

    def predict(self, B, behavior: str | None = None):
        """Offline run over one opponent trial B (T, Db), identical to feeding ``online()``
        frame by frame. Returns dict with ``mean`` (T', Da), ``variance`` (T', Da),
        ``log_likelihoods`` (T', H) window evidence, ``selected`` (T',) behaviour indices,
        where T' = T - warmup_frames()."""
        self._check_fitted()
        online = self.online(behavior=behavior)
        B = np.asarray(B, dtype=np.float64)
        out_mean, out_var, out_ll, out_sel = [], [], [], []
        for b in B:
            r = online.step(b)
            if r is None:
                continue
            out_mean.append(r.mean.copy())
            out_var.append(r.variance.copy())
            out_ll.append(r.log_likelihoods.copy())
            out_sel.append(r.selected)
        return {"mean": np.array(out_mean), "variance": np.array(out_var),
                "log_likelihoods": np.array(out_ll), "selected": np.array(out_sel, dtype=int)}

    def online(self, behavior: str | None = None) -> "OnlinePredictor":
        self._check_fitted()
        return OnlinePredictor(self, behavior)


class _Result:
    __slots__ = ("mean", "variance", "log_likelihoods", "selected")

    def __init__(self, mean, variance, log_likelihoods, selected):
        self.mean, self.variance = mean, variance
        self.log_likelihoods, self.selected = log_likelihoods, selected


class OnlinePredictor:
    """Per-frame inference over a whole library. ``step(b)`` absorbs one opponent frame and
    returns the response (None during warm-up); ``reset()`` forgets the history (e.g. on
    tracking loss). All behaviours are evaluated with stacked matrices (see the models)."""

    def __init__(self, library: InteractionLibrary, behavior: str | None = None):
        self.library = library
        self.behaviors = list(library.behaviors_)
        H = len(self.behaviors)
        if behavior is not None and behavior not in self.behaviors:
            raise ValueError(f"unknown behaviour {behavior!r}; the library has {self.behaviors}")
        self.fixed = None if behavior is None else self.behaviors.index(behavior)
        self.selector = BehaviorSelector(library.hysteresis)
        self._ring = np.zeros((int(library.window), H))
        self._ring_sum = np.zeros(H)
        self._ring_pos = 0
        self._n = 0
        if library.algorithm == "ppca":
            self._init_ppca()
        else:
            self._init_pmim()
        self.reset()

    # PPCA-IM: one mat-vec over the stacked latent projections of all behaviours.
    def _init_ppca(self):
        lib = self.library
        conds = [m.conditional_ for m in lib.models_]
        self._window = EmbeddingWindow(lib.tau, lib.n_features_b_)
        q = [c.proj.shape[0] for c in conds]
        self._q_slices = np.cumsum([0] + q)
        P = [c.proj * c.inv_scale_o[None, :] for c in conds]
        self._P = np.ascontiguousarray(np.vstack(P))                       # (sum q, Do)
        self._P_mu = np.concatenate([p @ c.mean_o for p, c in zip(P, conds)])
        w2 = np.vstack([c.inv_scale_o ** 2 for c in conds])                # (H, Do)
        self._mu_w2_mu = np.array([np.sum(c.inv_scale_o ** 2 * c.mean_o ** 2) for c in conds])
        self._w2_mu_vec = np.ascontiguousarray(w2 * np.vstack([c.mean_o for c in conds]))
        self._w2 = np.ascontiguousarray(w2)
        self._conds = conds

    def _step_ppca(self, b):
        z = self._window.push(b)
        if not self._window.ready:
            return None
        Y = self._P @ z - self._P_mu
        sq = self._w2 @ (z * z) - 2.0 * (self._w2_mu_vec @ z) + self._mu_w2_mu
        H = len(self._conds)
        ll = np.empty(H)
        for h, c in enumerate(self._conds):
            y = Y[self._q_slices[h]: self._q_slices[h + 1]]
            quad = (sq[h] - (c.back @ y) @ y) / c.noise_variance
            ll[h] = c.logdet_const - 0.5 * quad
        sel = self._evidence(ll)
        c = self._conds[sel]
        y = Y[self._q_slices[sel]: self._q_slices[sel + 1]]
        return _Result(c.mean_h + c.loadings_h @ y, c.variance_h, self._ring_sum.copy(), sel)

    # PM-IM: batched forward filters (grouped by state count).
    def _init_pmim(self):
        lib = self.library
        groups = {}
        for h, m in enumerate(lib.models_):
            groups.setdefault(m.n_states, []).append(h)
        self._filters = [(np.array(idx), ForwardFilter([lib.models_[h] for h in idx]))
                         for idx in groups.values()]
        self._where = {}
        for g, (idx, _) in enumerate(self._filters):
            for j, h in enumerate(idx):
                self._where[int(h)] = (g, j)
        self._inc = np.empty(len(lib.models_))

    def _step_pmim(self, b):
        for idx, f in self._filters:
            self._inc[idx] = f.step(b)
        sel = self._evidence(self._inc)
        g, j = self._where[sel]
        mean, var = self._filters[g][1].response(j, self.library.response)
        return _Result(mean, var, self._ring_sum.copy(), sel)

    def _evidence(self, inc: np.ndarray) -> int:
        """Window sum of per-frame log-likelihoods, then the (hysteresis) selection."""
        self._ring_sum += inc - self._ring[self._ring_pos]
        self._ring[self._ring_pos] = inc
        self._ring_pos = (self._ring_pos + 1) % self._ring.shape[0]
        self._n += 1
        if self._n % 1000 == 0:  # re-sum now and then so rounding never accumulates
            self._ring_sum = self._ring.sum(axis=0)
        if self.fixed is not None:
            return self.fixed
        return self.selector.update(self._ring_sum)

    def reset(self) -> None:
        self._ring[:] = 0.0
        self._ring_sum[:] = 0.0
        self._ring_pos = 0
        self._n = 0
        self.selector.reset()
        if self.library.algorithm == "ppca":
            self._window.reset()
        else:
            for _, f in self._filters:
                f.reset()

    def step(self, b):
        b = np.asarray(b, dtype=np.float64)
        if b.shape != (self.library.n_features_b_,):
            raise ValueError(f"frame must have {self.library.n_features_b_} angles, got shape {b.shape}")
        if self.library.algorithm == "ppca":
            return self._step_ppca(b)
        return self._step_pmim(b)


def select_n_states(trials, candidates, n_folds=None, random_state=0, **hmm_params):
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
            train = [t for i, t in enumerate(trials) if i not in set(fold)]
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
