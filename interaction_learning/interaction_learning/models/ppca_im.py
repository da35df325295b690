"""PPCA-IM: temporal embedding + probabilistic PCA with missing values (paper section III-A).

Paper: "Learning Responsive Robot Behavior by Imitation" (PPCA-IM). Notation: A is the controlled
agent's joint angles (T x Da), B the opponent's (T x Db). Data are stored as rows here (S x D),
the paper stores them as columns; the equations below are written for rows.

What is implemented (and where it departs from the paper's text):

* Temporal embedding, eq. (1): ``b*_t = [b_t, b_{t-1}, ..., b_{t-tau}]`` for ``t >= tau``
  (0-based), so a trial of T frames gives ``T - tau`` embedded rows.
* ``Z = [a_t, b*_t]``, eq. (2), one row per time step, D = Da + Db (tau + 1), modelled by a
  PPCA fitted with the paper's missing-value EM (:mod:`.ppca`).

Anticipation (beyond the paper, whose first future-work item is predicting the partner): a
linear state-space model in the latent space, AR(1) ``y_{t+1} = F y_t + g + e`` fitted by least
squares on the training trials' latent trajectories (``latent_dynamics_``, stored in the model
file); the response k frames ahead is ``mu_h + C_h^T (F^k y_t + sum_{j<k} F^j g)`` with the
propagated covariance added to its variance, and the partner forecast reads the same latent out
through the embedding's newest frame. (Extrapolating the latent at constant velocity is the
evaluation's ``const_velocity`` baseline: the response is linear in the latent, so the two are
the same thing; see doc/anticipation.md for which is better.)

Prediction of the hidden part (the controlled agent) from the observed part (the embedding):

* ``method="posterior"`` (fast default): with C, sigma^2 and mu fixed after training, the
  closed-form Gaussian posterior ``y | z_o ~ N(M_o^-1 C_o (z_o - mu_o), sigma^2 M_o^-1)`` with
  ``M_o = sigma^2 I + C_o C_o^T``; the hidden part's mean is ``mu_h + C_h^T E[y]`` and its
  variance ``sigma^2 + diag(C_h^T Cov[y] C_h)``. Precomputed, so one frame is a few mat-vecs.
* ``method="em"`` (paper-faithful): the paper's missing-value EM for the query with its hidden
  part missing. With C and sigma^2 fixed after training it reduces to a q-dimensional
  iteration in latent space (microseconds per frame, warm-started from the previous frame)
  whose fixed point is exactly the closed-form posterior mean above; ``"em_refit"`` is the
  literal version that appends the query to the training data and re-estimates C and sigma^2
  too (seconds per frame; differs by one row's O(1/S) influence). See ``predict_em``.
"""
from __future__ import annotations

import warnings

import numpy as np

from .base import Param, PerBehaviorModel, check_trials, store_params
from .codecs import ppca_im_arrays, read_ppca_im
from .ppca_online import NO_DYNAMICS, EmbeddingWindow, PPCAOnline, PPCAStepper, latent_ahead
from .ppca import PARAMS as _PPCA_PARAMS, PPCA, as_2d_float

__all__ = ["TemporalEmbedding", "EmbeddingWindow", "PPCA", "PPCAInteractionModel", "PPCAIM",
           "PPCAStepper", "PARAMS"]

_P = {p.name: p for p in _PPCA_PARAMS}
# Every hyper-parameter of PPCA-IM, its one default (the classes below and the CLIs read them).
PARAMS = (
    Param("tau", 20, "int", "temporal embedding: partner frames of history per row (paper: 20 at 10 Hz)",
          low=0),
    _P["n_components"], _P["variance_retained"], _P["max_iter"], _P["tol"], _P["scale"],
    Param("shared_model", False, "bool", "one model over all behaviours' trials instead of one per "
          "behaviour (no selection)"),
    Param("store_training_data", False, "bool", "keep the completed training matrix in the model "
          "(only the paper-faithful EM prediction needs it; large)"),
    _P["random_state"],
)
_D = {p.name: p.default for p in PARAMS}


class TemporalEmbedding:
    """Paper eq. (1): stack each frame with its ``tau`` predecessors, newest first.

    ``transform(B)`` maps a (T, Db) trial to (T - tau, Db (tau + 1)) rows
    ``[b_t, b_{t-1}, ..., b_{t-tau}]`` for t = tau .. T-1.
    """

    def __init__(self, tau: int = _D["tau"]):
        if int(tau) != tau or tau < 0:
            raise ValueError(f"tau must be a non-negative integer, got {tau!r}")
        self.tau = int(tau)

    def transform(self, B) -> np.ndarray:
        B = as_2d_float(B, "B", allow_nan=True)
        T = B.shape[0]
        if T <= self.tau:
            raise ValueError(f"a trial of {T} frames is too short for tau={self.tau}")
        # Column block k holds b_{t-k}: a strided view per lag, concatenated once.
        return np.concatenate([B[self.tau - k: T - k] for k in range(self.tau + 1)], axis=1)

    def output_dim(self, n_features: int) -> int:
        return n_features * (self.tau + 1)


class PPCAInteractionModel:
    """PPCA-IM for one behaviour (or one model over all): fit on trials of (A, B), predict A
    from B's recent window.

    Parameters: ``tau`` (paper: 20 at 10 Hz), ``n_components`` (None: 95 % variance),
    ``variance_retained``, ``max_iter``, ``tol``, ``scale``, ``random_state``.
    Fitted: ``ppca_`` (:class:`PPCA` on Z = [A, B*]), ``conditional_`` (A given B*),
    ``n_features_a_``, ``n_features_b_``, ``n_frames_``.
    """

    def __init__(self, tau=_D["tau"], n_components=_D["n_components"],
                 variance_retained=_D["variance_retained"], max_iter=_D["max_iter"], tol=_D["tol"],
                 scale=_D["scale"], random_state=_D["random_state"]):
        store_params(self, locals())

    def _stack(self, trials):
        emb = TemporalEmbedding(self.tau)
        rows = []
        trials, da, db = check_trials(trials, allow_nan=True)
        for A, B in trials:
            rows.append(np.concatenate([A[self.tau:], emb.transform(B)], axis=1))
        return np.concatenate(rows, axis=0), da, db

    def fit(self, trials) -> "PPCAInteractionModel":
        """``trials``: iterable of (A, B) pairs, A (T, Da) controlled agent, B (T, Db) opponent."""
        trials = list(trials)
        Z, da, db = self._stack(trials)
        self.ppca_ = PPCA(self.n_components, self.variance_retained, self.max_iter, self.tol,
                          self.scale, self.random_state).fit(Z)
        self.n_features_a_, self.n_features_b_ = da, db
        self.n_frames_ = Z.shape[0]
        self._make_conditional()
        self.fit_latent_dynamics(trials)
        return self

    def fit_latent_dynamics(self, trials, ridge: float = 1e-6) -> "PPCAInteractionModel":
        """The latent state-space model of the anticipation (see :class:`PPCAIM`): AR(1)
        ``y_{t+1} = F y_t + g + e``, ``e ~ N(0, Q)``, fitted by (ridge-stabilised) least squares
        on the latent trajectories E[y | b*_t] of the training trials (pairs with a missing
        value are left out). Sets ``latent_dynamics_`` = (F, g, Q)."""
        X, Y = [], []
        for _, B in trials:
            B = np.asarray(B, dtype=np.float64)
            if len(B) <= self.tau + 1:
                continue
            L = self.conditional_.latent(TemporalEmbedding(self.tau).transform(B))
            ok = np.all(np.isfinite(L), axis=1)
            ok = ok[:-1] & ok[1:]
            X.append(L[:-1][ok])
            Y.append(L[1:][ok])
        q = self.conditional_.proj.shape[0]
        X = np.concatenate(X) if X else np.zeros((0, q))
        Y = np.concatenate(Y) if Y else np.zeros((0, q))
        if len(X) < q + 2:     # too short to fit: a latent that stays where it is
            self.latent_dynamics_ = (np.eye(q), np.zeros(q), np.zeros((q, q)))
            return self
        X1 = np.concatenate([X, np.ones((len(X), 1))], axis=1)
        G = X1.T @ X1 + ridge * len(X) * np.diag(np.r_[np.ones(q), 0.0])
        coef = np.linalg.solve(G, X1.T @ Y)                     # (q + 1, q)
        res = Y - X1 @ coef
        self.latent_dynamics_ = (np.ascontiguousarray(coef[:q].T), coef[q].copy(),
                                 res.T @ res / len(res))
        self._ahead = {}
        return self

    def ahead(self, k: int):
        """(F^k, c_k, Q_k): the latent k frames on is ``F^k y + c_k`` with covariance Q_k (the
        AR(1) model iterated; cached per k). ValueError when the model has no latent dynamics
        (a file written before they existed)."""
        dyn = getattr(self, "latent_dynamics_", None)
        if dyn is None:
            raise ValueError(NO_DYNAMICS)
        cache = self.__dict__.setdefault("_ahead", {})
        out = cache.get(k)
        if out is None:
            out = cache[k] = latent_ahead(dyn, k)
        return out

    def _make_conditional(self):
        da = self.n_features_a_
        D = self.ppca_.n_features_in_
        self.conditional_ = self.ppca_.conditional(np.arange(da, D), np.arange(da))

    def predict(self, B, method: str = "posterior", return_variance: bool = False):
        """Controlled agent's angles for every frame t >= tau of the opponent trial B.

        Returns (T - tau, Da) [and the per-joint variance (Da,)]. ``method="em"`` runs the
        paper's missing-value EM per frame with C and sigma^2 fixed (:meth:`predict_em`,
        warm-started from the previous frame's latent); ``"em_refit"`` the literal
        append-and-refit EM (slow; needs the training data).
        """
        self._check_fitted()
        Zo = TemporalEmbedding(self.tau).transform(self._check_b(B))
        if method == "posterior":
            mean, var = self.conditional_.predict(Zo)
        elif method in ("em", "em_refit"):
            mean = np.empty((len(Zo), self.n_features_a_))
            y = None
            for t, z in enumerate(Zo):
                if method == "em":
                    mean[t], y = self.predict_em(z, y0=y, return_latent=True)
                else:
                    mean[t] = self.predict_em(z, refit=True)
            var = self.conditional_.variance_h
        else:
            raise ValueError(f"method must be 'posterior', 'em' or 'em_refit', got {method!r}")
        return (mean, var) if return_variance else mean

    def _em_operators(self):
        """(a_proj, K) of the one-row EM in latent space (scaled units), computed once:
        y <- a_proj zc_o + K y with a_proj = sigma^-2 Sigma C_o, K = sigma^-2 Sigma C_h C_h^T."""
        ops = getattr(self, "_em_ops", None)
        if ops is None:
            p = self.ppca_
            C, s2, da = p.components_, p.noise_variance_, self.n_features_a_
            q = C.shape[0]
            Sigma = np.linalg.inv(np.eye(q) + (C @ C.T) / s2)
            Ch = C[:, :da]
            ops = self._em_ops = (Sigma @ C[:, da:] / s2, Sigma @ (Ch @ Ch.T) / s2)
        return ops

    def predict_em(self, z_observed: np.ndarray, max_iter: int = 200, tol: float = 1e-10,
                   y0: np.ndarray | None = None, refit: bool = False,
                   return_latent: bool = False):
        """The paper's missing-value EM prediction for one embedded observation (Do,).

        The paper appends the query z = [z_h missing, z_o] to the training data, starts z_h at
        zero (the mean, after centring) and iterates EM. ``refit=False`` (default, usable
        online) keeps C, sigma^2 and the mean at their fitted values: the EM then touches only
        the appended row, and its E-step / missing-value update (paper eq. 3) become the
        q-dimensional iteration ``y <- sigma^-2 Sigma (C_o zc_o + C_h C_h^T y)``, ``z_h = mu_h +
        C_h^T y``, with Sigma = (I + sigma^-2 C C^T)^-1. It converges geometrically to the
        closed-form posterior mean M_o^-1 C_o zc_o (``method="posterior"``): the fixed point
        solves (I + sigma^-2 C_o C_o^T) y = sigma^-2 C_o zc_o. Each iteration is a q x q
        mat-vec; ``y0`` warm-starts it (e.g. the previous frame's latent, ``return_latent``
        gives it), ``tol`` bounds the relative latent change. ``refit=True`` is the literal
        version: all training rows plus the query, C and sigma^2 re-estimated every iteration
        (warm-started from the fitted ones); it differs from the fixed-parameter answer by the
        O(1/S) influence of one row on C and sigma^2, costs a full EM over the training data per
        frame (seconds at 424 x 528), and needs the training data (store_training_data=True).
        """
        self._check_fitted()
        p = self.ppca_
        da = self.n_features_a_
        z_o = np.asarray(z_observed, dtype=np.float64)
        if refit:
            if not hasattr(p, "completed_"):
                raise RuntimeError("the refitting EM prediction needs the training data, which this "
                                   "model was saved without (train with store_training_data=True)")
            z = np.concatenate([p.mean_[:da], z_o])
            Zs = np.vstack([p.completed_, z]) / p.scale_
            missing = np.zeros(Zs.shape, dtype=bool)
            missing[-1, :da] = True
            # The training rows' own missing entries stay as completed at fit time.
            Zs, _, _, _, _ = PPCA._em(Zs, missing, p.components_.copy(), p.noise_variance_,
                                      max_iter, min(self.tol, 1e-9))
            out = Zs[-1, :da] * p.scale_[:da]
            return (out, None) if return_latent else out
        a_proj, K = self._em_operators()
        a = a_proj @ ((z_o - p.mean_[da:]) / p.scale_[da:])
        # The paper's start (z_h at the mean) gives y = a after the first E-step.
        y = a if y0 is None else np.asarray(y0, dtype=np.float64)
        for _ in range(int(max_iter)):
            y_new = a + K @ y
            done = np.linalg.norm(y_new - y) <= tol * (np.linalg.norm(y_new) + 1e-300)
            y = y_new
            if done:
                break
        out = p.mean_[:da] + (p.components_[:, :da].T @ y) * p.scale_[:da]
        return (out, y) if return_latent else out

    def score_samples(self, B) -> np.ndarray:
        """log p(b*_t) under this behaviour's model for every t >= tau."""
        self._check_fitted()
        Zo = TemporalEmbedding(self.tau).transform(self._check_b(B))
        return self.conditional_.log_density(Zo)

    def latent(self, B) -> np.ndarray:
        """Latent trajectory E[y | b*_t] of an opponent trial (paper Fig. 3/4)."""
        self._check_fitted()
        return self.conditional_.latent(TemporalEmbedding(self.tau).transform(self._check_b(B)))

    def _check_b(self, B):
        B = as_2d_float(B, "B")
        if B.shape[1] != self.n_features_b_:
            raise ValueError(f"B has {B.shape[1]} joints-angles per frame, the model {self.n_features_b_}")
        return B

    def _check_fitted(self):
        if not hasattr(self, "ppca_"):
            raise RuntimeError("this PPCAInteractionModel is not fitted yet: call fit() first")


class PPCAIM(PerBehaviorModel):
    """PPCA-IM (paper III-A) as a library algorithm: one :class:`PPCAInteractionModel` per
    behaviour (or one shared over all, ``shared_model``), stepped together by
    :class:`PPCAStepper`. The run-time embedding is primed with the first frame, so it answers
    from frame 0; training uses the paper's embedded rows t >= tau only."""

    name = "ppca_im"
    title = "PPCA-IM"
    PARAMS = PARAMS

    def _groups(self, demos):
        # Short data (e.g. a 2.5 s recording): the default tau is lowered so every trial still
        # gives two embedded rows, with a warning, and the value used is kept (the model file
        # records it); a tau the user chose that the data cannot give is an error.
        n, i, T = min(((n, i, len(a)) for n, trials in demos.items()
                       for i, (a, _) in enumerate(trials)), key=lambda x: x[2])
        if T <= int(self.tau) and self.tau != _D["tau"]:   # a tau the user chose: say so
            raise ValueError(f"behaviour {n!r} trial {i} has {T} frames, too short for tau={self.tau}")
        if T <= int(self.tau) + 1:
            cap = max(T - 2, 0)
            warnings.warn(f"PPCA-IM: behaviour {n!r} trial {i} has {T} frames, too short for "
                          f"tau={self.tau}; using tau={cap}", UserWarning, stacklevel=3)
            self.tau = cap
        if self.shared_model:
            return {"all": [t for trials in demos.values() for t in trials]}
        return demos

    def _new_estimator(self, behavior, trials):
        return PPCAInteractionModel(self.tau, self.n_components, self.variance_retained,
                                    self.max_iter, self.tol, self.scale, self.random_state)

    def describe_behavior(self, h):
        p = self.estimators_[h].ppca_
        return f"latent dims {p.n_components_}, {p.n_iter_} EM iterations"

    def online_view(self) -> PPCAOnline:
        """The frozen view of this fitted model that the stepper reads."""
        self.check_fitted()
        return PPCAOnline.from_estimators(self.behaviors_, self.estimators_, int(self.tau),
                                          self.n_features_b_)

    def stepper(self) -> PPCAStepper:
        return PPCAStepper(self.online_view())

    def _estimator_arrays(self, i, m):
        return ppca_im_arrays(m, self.store_training_data)

    def _estimator_from_arrays(self, i, arrays, entry, da, db):
        tau = int(self.tau)
        r = read_ppca_im(arrays, i, entry, tau, da, db)
        comp = r["components"]
        q = comp.shape[0]
        p = PPCA(q, self.variance_retained, self.max_iter, self.tol, self.scale, self.random_state)
        p.mean_, p.scale_, p.components_ = r["mean"], r["scale"], comp
        if r["completed"] is not None:
            p.completed_ = r["completed"]
        p.noise_variance_ = r["noise_variance"]
        p.n_components_, p.n_features_in_ = q, comp.shape[1]
        p.n_iter_, p.converged_ = r["n_iter"], r["converged"]
        p._precompute()
        m = PPCAInteractionModel(tau, q, self.variance_retained, self.max_iter, self.tol,
                                 self.scale, self.random_state)
        m.ppca_, m.n_features_a_, m.n_features_b_ = p, da, db
        m.n_frames_ = r["frames"]
        m._make_conditional()
        if r["latent_dynamics"] is not None:
            m.latent_dynamics_ = r["latent_dynamics"]
        return m
