"""Baselines for interaction learning: numpy estimators judged on the same splits as the models.

Every baseline is a scikit-learn style estimator: hyper-parameters in the constructor, fitted
state in attributes ending in ``_``, ``fit(demos)`` on ``{behaviour: [(A, B), ...]}`` (A (T, Da) the
controlled agent, B (T, Db) the observed partner, at the model rate) and ``predict(B)`` answering
*every* frame of B, causally: the answer for frame t uses only ``B[:t+1]``. Estimators on the
temporal embedding prime it by repeating the first frame until ``tau`` past frames exist (the
project's convention, :func:`primed_embedding`).

* :class:`MeanPose` (``mean``): the controlled agent's mean pose over all training frames.
* :class:`NearestNeighbour` (``nn``): the controlled agent's frame of the nearest training
  embedding (Euclidean), pooled over behaviours.
* :class:`RidgeEmbedding` (``ridge``): ridge regression from the (globally scaled) embedding to A.
* :class:`GaussianMixtureRegression` (``gmr``): a Gaussian mixture over [embedding, A] fitted by
  EM (k-means++ start, seeded), then E[A | embedding] (Calinon's GMR). The embedding is first
  reduced by PCA (``n_pca``): a full-covariance mixture over the raw 20-frame embedding (hundreds
  of dimensions) from a few thousand frames is singular; GMR in the literature always regresses
  from a low-dimensional input.
* :class:`InteractionProMP` (``promp``): Interaction ProMPs (Maeda et al., "Probabilistic movement
  primitives for coordination of multiple human-robot collaborative tasks", Auton. Robots 2017;
  Ewerton et al., "Learning multiple collaborative tasks with a mixture of Interaction ProMPs",
  ICRA 2015) with online onset and phase estimation (Maeda et al., "Phase estimation for fast
  action recognition and trajectory generation in human-robot collaboration", IJRR 2017). One
  ProMP per behaviour over both people; at run time, condition on the partner's observed prefix,
  answer the controlled agent at the current phase, and pick the behaviour whose ProMP explains
  the prefix best. It is the only baseline that recognises the behaviour
  (:meth:`InteractionProMP.predict_behavior`).

All answer every frame; none needs the behaviour label at run time except the ProMP, which infers
it. Input is validated at the boundary (:func:`check_demos`, ``_check_b``) with errors naming the
behaviour and trial.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

from .models.base import check_demos
from .models.numerics import LOG_2PI as _LOG_2PI, check_random_state as _check_random_state

__all__ = ["BASELINES", "Baseline", "MeanPose", "NearestNeighbour", "RidgeEmbedding",
           "GaussianMixtureRegression", "InteractionProMP", "check_demos", "primed_embedding",
           "gmm_em"]


# -- shared helpers ------------------------------------------------------------------------
def primed_embedding(B: np.ndarray, tau: int) -> np.ndarray:
    """(T, Db (tau + 1)) rows ``[b_t, b_{t-1}, ..., b_{t-tau}]`` for every t = 0..T-1, the
    missing history before frame 0 filled with frame 0 (paper eq. 1, primed)."""
    B = np.asarray(B, dtype=np.float64)
    tau = int(tau)
    T = B.shape[0]
    P = np.concatenate([np.repeat(B[:1], tau, axis=0), B], axis=0)
    return np.concatenate([P[tau - k: tau - k + T] for k in range(tau + 1)], axis=1)


class Baseline:
    """Common boundary checks. Subclasses implement ``_fit(demos)`` and ``_predict(B)``."""

    name = ""

    def fit(self, demos) -> "Baseline":
        demos, da, db = check_demos(demos)
        self.behaviors_ = list(demos)
        self.n_features_a_, self.n_features_b_ = da, db
        self._fit(demos)
        return self

    def predict(self, B) -> np.ndarray:
        """The controlled agent (T, Da) for every frame of the partner trial B (T, Db)."""
        return self._predict(self._check_b(B))

    def _check_b(self, B) -> np.ndarray:
        if not hasattr(self, "behaviors_"):
            raise RuntimeError(f"this {type(self).__name__} is not fitted yet: call fit() first")
        B = np.asarray(B, dtype=np.float64)
        if B.ndim != 2 or B.shape[1] != self.n_features_b_ or B.shape[0] < 1:
            raise ValueError(f"B must be (frames, {self.n_features_b_}), got shape {B.shape}")
        if not np.all(np.isfinite(B)):
            raise ValueError("B contains NaN or inf")
        return B

    def get_params(self) -> dict:
        return {k: v for k, v in vars(self).items() if not k.endswith("_") and not k.startswith("_")}


def _global_scale(X) -> float:
    """One scale for all input columns (their RMS standard deviation): penalties and floors then
    mean the same for angles and positions, while near-constant columns (a joint that never
    moves) are not blown up to unit variance as per-column standardisation would."""
    s = float(np.sqrt(np.mean(X.var(axis=0))))
    return s if s > 1e-12 else 1.0


def _pooled_embedding(demos, tau):
    X = np.concatenate([primed_embedding(B, tau) for trials in demos.values() for _, B in trials])
    Y = np.concatenate([A for trials in demos.values() for A, _ in trials])
    return X, Y


# -- mean pose, nearest neighbour, ridge ---------------------------------------------------
class MeanPose(Baseline):
    """The controlled agent's mean over all training frames of all behaviours."""

    name = "mean"

    def _fit(self, demos):
        self.mean_ = np.concatenate([A for t in demos.values() for A, _ in t]).mean(axis=0)

    def _predict(self, B):
        return np.repeat(self.mean_[None], B.shape[0], axis=0)


class NearestNeighbour(Baseline):
    """1-nearest neighbour on the primed temporal embedding (Euclidean), pooled over behaviours.

    ``tau``: embedding length in frames (paper: 20 at 10 Hz)."""

    name = "nn"

    def __init__(self, tau=20):
        self.tau = int(tau)

    def _fit(self, demos):
        self.X_, self.Y_ = _pooled_embedding(demos, self.tau)
        self._sq = np.einsum("nd,nd->n", self.X_, self.X_)

    def _predict(self, B):
        Z = primed_embedding(B, self.tau)
        out = np.empty((len(Z), self.Y_.shape[1]))
        step = max(1, int(4e6 // max(len(self.X_), 1)))      # bound the (frames x train) block
        for s in range(0, len(Z), step):
            d = self._sq[None, :] - 2.0 * Z[s:s + step] @ self.X_.T
            out[s:s + step] = self.Y_[np.argmin(d, axis=1)]
        return out


class RidgeEmbedding(Baseline):
    """Ridge regression from the primed embedding to A (closed form, centred).

    ``tau``: embedding length; ``alpha``: ridge penalty on the embedding divided by one global
    scale (its RMS column deviation), so it means the same for angles and positions."""

    name = "ridge"

    def __init__(self, tau=20, alpha=1.0):
        self.tau = int(tau)
        self.alpha = float(alpha)

    def _fit(self, demos):
        if not self.alpha >= 0:
            raise ValueError(f"alpha must be >= 0, got {self.alpha!r}")
        X, Y = _pooled_embedding(demos, self.tau)
        self.x_mean_, self.y_mean_ = X.mean(axis=0), Y.mean(axis=0)
        self.x_scale_ = _global_scale(X)
        Xc, Yc = (X - self.x_mean_) / self.x_scale_, Y - self.y_mean_
        alpha = max(self.alpha, 1e-10)
        if Xc.shape[0] < Xc.shape[1]:        # dual form with fewer samples than features
            K = Xc @ Xc.T + alpha * np.eye(Xc.shape[0])
            self.coef_ = Xc.T @ np.linalg.solve(K, Yc)
        else:
            self.coef_ = np.linalg.solve(Xc.T @ Xc + alpha * np.eye(Xc.shape[1]), Xc.T @ Yc)

    def _predict(self, B):
        Z = (primed_embedding(B, self.tau) - self.x_mean_) / self.x_scale_
        return self.y_mean_ + Z @ self.coef_


# -- Gaussian mixture regression -----------------------------------------------------------
def gmm_em(X, n_components, reg_covar=1e-3, n_iter=100, tol=1e-4, random_state=0):
    """Full-covariance Gaussian mixture by EM (k-means++ / Lloyd start). ``reg_covar`` is
    relative: ``reg_covar * var(X[:, d])`` is added to every component's diagonal, so the floor
    scales with the data. Returns (weights (K,), means (K, D), covars (K, D, D), log-likelihood
    history); the log-likelihood never decreases beyond round-off (plain EM)."""
    from .models.numerics import kmeans
    X = np.asarray(X, dtype=np.float64)
    N, D = X.shape
    K = int(min(n_components, N))
    rng = _check_random_state(random_state)
    labels = kmeans(X, K, rng)
    resp = np.zeros((N, K))
    resp[np.arange(N), labels] = 1.0
    floor = reg_covar * np.maximum(X.var(axis=0), 1e-12)
    hist = []
    for _ in range(int(n_iter)):
        weights, means, covars = _gmm_m_step(X, resp, floor)
        logp = _gmm_log_prob(X, means, covars) + np.log(weights)[None]
        mx = logp.max(axis=1, keepdims=True)
        lse = mx[:, 0] + np.log(np.exp(logp - mx).sum(axis=1))
        resp = np.exp(logp - lse[:, None])
        hist.append(float(lse.sum()))
        if len(hist) > 1 and abs(hist[-1] - hist[-2]) <= tol * abs(hist[-2]):
            break
    weights, means, covars = _gmm_m_step(X, resp, floor)
    return weights, means, covars, hist


def _gmm_m_step(X, resp, floor):
    nk = resp.sum(axis=0) + 1e-10
    means = (resp.T @ X) / nk[:, None]
    covars = np.empty((len(nk), X.shape[1], X.shape[1]))
    for k in range(len(nk)):
        Xc = X - means[k]
        covars[k] = (resp[:, k, None] * Xc).T @ Xc / nk[k]
        covars[k].flat[:: X.shape[1] + 1] += floor
    return nk / nk.sum(), means, covars


def _gmm_log_prob(X, means, covars):
    """log N(x_n; mu_k, S_k) as (N, K)."""
    N, D = X.shape
    out = np.empty((N, len(means)))
    for k in range(len(means)):
        L = np.linalg.cholesky(covars[k])
        Y = solve_triangular(L, (X - means[k]).T, lower=True, check_finite=False)
        out[:, k] = -0.5 * (D * _LOG_2PI + np.sum(Y * Y, axis=0)) - np.log(np.diag(L)).sum()
    return out


class GaussianMixtureRegression(Baseline):
    """GMR from the primed embedding to A, pooled over behaviours.

    The embedding is centred, divided by one global scale and reduced to ``n_pca`` principal
    components (departure: see
    the module docstring); a ``n_components`` full-covariance mixture over [x, A] is fitted by
    :func:`gmm_em` and the answer is ``sum_k w_k(x) (mu_a,k + S_ax,k S_xx,k^-1 (x - mu_x,k))`` with
    ``w_k(x)`` the components' responsibilities for x alone. ``reg_covar`` is relative to each
    dimension's variance."""

    name = "gmr"

    def __init__(self, tau=20, n_components=3, n_pca=10, reg_covar=1e-3, n_iter=100, tol=1e-4,
                 random_state=0):
        self.tau = int(tau)
        self.n_components = int(n_components)
        self.n_pca = int(n_pca)
        self.reg_covar = float(reg_covar)
        self.n_iter = int(n_iter)
        self.tol = float(tol)
        self.random_state = random_state

    def _fit(self, demos):
        if self.n_components < 1 or self.n_pca < 1:
            raise ValueError("n_components and n_pca must be >= 1")
        X, Y = _pooled_embedding(demos, self.tau)
        self.x_mean_ = X.mean(axis=0)
        self.x_scale_ = _global_scale(X)
        Xs = (X - self.x_mean_) / self.x_scale_
        # Principal axes from the Gram matrix (one GEMM + a symmetric eigensolver: much
        # cheaper than an SVD of the tall data matrix).
        evals, evecs = np.linalg.eigh(Xs.T @ Xs)
        q = min(self.n_pca, Xs.shape[1], Xs.shape[0])
        self.pca_ = evecs[:, ::-1][:, :q].T                         # (q, Dx)
        U = Xs @ self.pca_.T
        w, mu, S, hist = gmm_em(np.hstack([U, Y]), self.n_components, self.reg_covar,
                                self.n_iter, self.tol, self.random_state)
        self.weights_, self.means_, self.covars_, self.log_likelihood_ = w, mu, S, hist
        # Per component: regression E[a | u] = mu_a + R (u - mu_u) and the marginal over u.
        self.gain_ = np.stack([np.linalg.solve(S[k, :q, :q], S[k, :q, q:]).T
                               for k in range(len(w))])            # (K, Da, q)
        self._q = q

    def _predict(self, B):
        q = self._q
        U = ((primed_embedding(B, self.tau) - self.x_mean_) / self.x_scale_) @ self.pca_.T
        mu_u, mu_a = self.means_[:, :q], self.means_[:, q:]
        logp = _gmm_log_prob(U, mu_u, self.covars_[:, :q, :q]) + np.log(self.weights_)[None]
        r = np.exp(logp - logp.max(axis=1, keepdims=True))
        r /= r.sum(axis=1, keepdims=True)                          # (T, K)
        # (T, K, Da): every component's conditional mean for every frame, at once.
        cond = mu_a[None] + np.einsum("kaq,tkq->tka", self.gain_, U[:, None, :] - mu_u[None])
        return np.einsum("tk,tka->ta", r, cond)


# -- Interaction ProMPs --------------------------------------------------------------------
class InteractionProMP(Baseline):
    """Interaction ProMPs with online onset and phase estimation; one ProMP per behaviour.

    Training (per behaviour, following Maeda et al. 2017): every trial's joint trajectory
    ``[A, B]`` (T, Da + Db) is given the phase ``z = k / (T - 1)`` and fitted by ridge regression
    on ``n_basis`` normalised Gaussian basis functions of the phase (centres evenly on [0, 1],
    width ``basis_width`` in phase units, default one centre spacing), giving one weight vector
    per trial; the weights' mean and covariance form the ProMP. Observation noise per dimension
    is the trials' mean residual variance plus ``reg_covar`` times that dimension's variance.

    Run time (causal, vectorised over frames): a grid of hypotheses (onset ``o`` in frames, from
    ``-max_lead`` of the longest duration up to the end of the observed stream in steps of
    ``onset_step``; duration ``d`` in frames, ``n_speeds`` values spread geometrically over
    [``speed_range[0]`` x the shortest, ``speed_range[1]`` x the longest training trial]) maps
    frame k to phase ``clip((k - o) / d, 0, 1)`` (before the onset the partner is at the start
    pose, after the end at the end pose). For each hypothesis the partner's prefix ``B[:t+1]`` is
    a linear-Gaussian observation of the weights; conditioning gives the posterior over weights
    and the prefix's marginal likelihood in closed form, for every t at once through cumulative
    sums. At frame t the hypothesis with the highest marginal likelihood gives the phase and the
    posterior weights, and the answer is the controlled agent's mean at that phase. The behaviour
    is the ProMP whose best hypothesis explains the prefix best (Ewerton et al.'s mixture
    selection with equal priors; Maeda's phase estimation by maximum likelihood).

    Departures from the papers, all for speed or for data with few demonstrations:

    * The weight covariance is the demonstrations' empirical covariance restricted to its
      principal subspace of rank ``n_components`` (<= trials - 1; the full empirical covariance
      has that rank anyway). Weights outside that subspace stay at the mean, so conditioning is a
      ``n_components``-dimensional Bayesian linear regression instead of a solve in the full
      weight space (``n_basis (Da + Db)`` dimensions).
    * The phase is quantised to ``n_phase_bins`` values so every bin's observation matrices are
      precomputed.
    * Phase (onset and speed) is estimated jointly with the weights by maximising the *marginal*
      likelihood of the whole prefix (Maeda et al. score the observed prefix under the prior, then
      condition); behaviour recognition uses the same score.
    * Speed is constant within a trial (one duration per hypothesis; no local time warping).
    """

    name = "promp"

    def __init__(self, n_basis=12, basis_width=None, n_components=8, weight_reg=1e-6,
                 reg_covar=1e-2, n_speeds=9, speed_range=(0.7, 1.4), onset_step=2,
                 max_lead=0.3, n_phase_bins=101):
        self.n_basis = int(n_basis)
        self.basis_width = basis_width
        self.n_components = int(n_components)
        self.weight_reg = float(weight_reg)
        self.reg_covar = float(reg_covar)
        self.n_speeds = int(n_speeds)
        self.speed_range = tuple(float(s) for s in speed_range)
        self.onset_step = int(onset_step)
        self.max_lead = float(max_lead)
        self.n_phase_bins = int(n_phase_bins)

    def basis(self, z: np.ndarray) -> np.ndarray:
        """Normalised Gaussian basis (len(z), n_basis) at phases z in [0, 1]."""
        c = np.linspace(0.0, 1.0, self.n_basis)
        w = self.basis_width if self.basis_width is not None else 1.0 / max(self.n_basis - 1, 1)
        g = np.exp(-0.5 * ((np.asarray(z)[:, None] - c[None]) / w) ** 2)
        return g / g.sum(axis=1, keepdims=True)

    def _fit(self, demos):
        if self.n_basis < 2 or self.n_components < 1 or self.n_speeds < 1 or self.onset_step < 1:
            raise ValueError("n_basis >= 2, n_components >= 1, n_speeds >= 1 and onset_step >= 1 "
                             "are required")
        if not (0 < self.speed_range[0] <= self.speed_range[1]):
            raise ValueError(f"speed_range must be 0 < low <= high, got {self.speed_range}")
        da, db = self.n_features_a_, self.n_features_b_
        D = da + db
        nq = self.n_phase_bins
        Phi_q = self.basis(np.linspace(0.0, 1.0, nq))                 # (nq, nb)
        self.promps_ = []
        lengths = []
        allY = np.concatenate([np.hstack([A, B]) for t in demos.values() for A, B in t])
        var = np.maximum(allY.var(axis=0), 1e-12)
        for name, trials in demos.items():
            W, resid, n = [], np.zeros(D), 0
            for A, B in trials:
                Y = np.hstack([A, B])
                T = len(Y)
                lengths.append(T)
                Phi = self.basis(np.linspace(0.0, 1.0, T) if T > 1 else np.zeros(1))
                G = Phi.T @ Phi
                G.flat[:: self.n_basis + 1] += self.weight_reg * max(T, 1)
                Wt = np.linalg.solve(G, Phi.T @ Y)                      # (nb, D)
                resid += np.sum((Y - Phi @ Wt) ** 2, axis=0)
                n += T
                W.append(Wt.reshape(-1))
            W = np.array(W)                                             # (N, nb * D)
            mu = W.mean(axis=0)
            r = min(self.n_components, max(len(W) - 1, 0))
            if r > 0:
                _, s, Vt = np.linalg.svd(W - mu, full_matrices=False)
                V, lam = Vt[:r], np.maximum(s[:r] ** 2 / (len(W) - 1), 1e-12)
            else:   # a single demonstration: no spread, a null direction keeps shapes uniform
                V, lam = np.zeros((1, W.shape[1])), np.ones(1)
            noise = resid / max(n, 1) + self.reg_covar * var
            r = len(lam)
            mu_W = mu.reshape(self.n_basis, D)
            V_W = V.reshape(r, self.n_basis, D)
            prec_b = 1.0 / noise[da:]
            G_b = np.einsum("qj,rjd->qdr", Phi_q, V_W[:, :, da:])      # (nq, Db, r)
            self.promps_.append(dict(
                mean_a=Phi_q @ mu_W[:, :da], mean_b=Phi_q @ mu_W[:, da:],   # (nq, Da), (nq, Db)
                gain_a=np.einsum("qj,rjd->qdr", Phi_q, V_W[:, :, :da]),      # (nq, Da, r)
                gain_b=G_b, prec_b=prec_b,
                info_b=np.einsum("qdr,d,qds->qrs", G_b, prec_b, G_b),        # (nq, r, r)
                prior_prec=1.0 / lam, logdet_prior=float(np.log(lam).sum()),
                logdet_noise=float(np.sum(np.log(noise[da:]))),
                noise=noise, weights_mean=mu_W, weights_basis=V_W, weights_var=lam))
        lo, hi = self.speed_range
        self.durations_ = np.unique(np.geomspace(max(lo * min(lengths), 2.0),
                                                 max(hi * max(lengths), 2.0), self.n_speeds))
        self.trial_lengths_ = np.array(lengths)

    def _hypotheses(self, T):
        lead = int(np.ceil(self.max_lead * self.durations_.max()))
        onsets = np.arange(-lead, T, self.onset_step, dtype=np.float64)
        o, d = np.meshgrid(onsets, self.durations_, indexing="ij")
        return o.ravel(), d.ravel()

    def _run(self, B, h, chunk):
        """Best hypothesis per frame for behaviour h: (log-likelihood (T,), answer (T, Da),
        phase (T,), onset (T,), duration (T,))."""
        p = self.promps_[h]
        T = len(B)
        nq = self.n_phase_bins
        onsets, durs = self._hypotheses(T)
        k = np.arange(T, dtype=np.float64)
        best_ll = np.full(T, -np.inf)
        best_a = np.zeros((T, self.n_features_a_))
        best_z = np.zeros(T)
        best_o = np.zeros(T)
        best_d = np.zeros(T)
        eye_r = np.diag(p["prior_prec"])
        cnt = k + 1.0
        for s in range(0, len(onsets), chunk):
            o, d = onsets[s:s + chunk], durs[s:s + chunk]
            z = np.clip((k[None] - o[:, None]) / d[:, None], 0.0, 1.0)   # (n, T)
            q = np.rint(z * (nq - 1)).astype(np.intp)
            e = B[None] - p["mean_b"][q]                                 # (n, T, Db)
            pe = e * p["prec_b"]
            v = np.cumsum(np.einsum("ntdr,ntd->ntr", p["gain_b"][q], pe), axis=1)
            M = np.cumsum(p["info_b"][q], axis=1) + eye_r                # (n, T, r, r)
            c = np.cumsum(np.einsum("ntd,ntd->nt", e, pe), axis=1)
            L = np.linalg.cholesky(M)
            sol = np.linalg.solve(M, v[..., None])[..., 0]               # posterior mean of s
            logdet = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(axis=-1)
            ll = -0.5 * (cnt * (len(p["prec_b"]) * _LOG_2PI + p["logdet_noise"]) + c
                         - np.einsum("ntr,ntr->nt", v, sol) + logdet + p["logdet_prior"])
            i = np.argmax(ll, axis=0)                                    # (T,)
            llb = ll[i, np.arange(T)]
            better = llb > best_ll
            if better.any():
                t_ = np.flatnonzero(better)
                qi, si = q[i[t_], t_], sol[i[t_], t_]
                best_a[t_] = p["mean_a"][qi] + np.einsum("tar,tr->ta", p["gain_a"][qi], si)
                best_ll[t_], best_z[t_] = llb[t_], z[i[t_], t_]
                best_o[t_], best_d[t_] = o[i[t_]], d[i[t_]]
        return best_ll, best_a, best_z, best_o, best_d

    def _chunk(self, T):
        r = len(self.promps_[0]["prior_prec"]) if self.promps_ else 1
        per_hyp = T * (r * r * 3 + self.n_features_b_ * (r + 3))
        return max(1, int(3e6 // max(per_hyp, 1)))

    def predict_behavior(self, B):
        """(answers (T, Da), selected behaviour index per frame (T,), per-behaviour prefix
        log-likelihood (T, H), estimated phase of the selected ProMP (T,))."""
        B = self._check_b(B)
        T = len(B)
        chunk = self._chunk(T)
        runs = [self._run(B, h, chunk) for h in range(len(self.promps_))]
        ll = np.stack([r[0] for r in runs], axis=1)                      # (T, H)
        sel = np.argmax(ll, axis=1)
        ans = np.stack([r[1] for r in runs], axis=1)[np.arange(T), sel]
        phase = np.stack([r[2] for r in runs], axis=1)[np.arange(T), sel]
        return ans, sel, ll, phase

    def _predict(self, B):
        return self.predict_behavior(B)[0]

    def run_behavior(self, B, h: int):
        """Behaviour ``h`` alone: (answers (T, Da), log-likelihood (T,), phase (T,), onset (T,),
        duration (T,)) with the best hypothesis per frame."""
        B = self._check_b(B)
        ll, a, z, o, d = self._run(B, int(h), self._chunk(len(B)))
        return a, ll, z, o, d


BASELINES = {"nn": NearestNeighbour, "ridge": RidgeEmbedding, "gmr": GaussianMixtureRegression,
             "mean": MeanPose, "promp": InteractionProMP}
