"""Probabilistic PCA with missing values, fitted by the EM of the PPCA-IM paper (section III-A).

Data are rows (S x D); the paper stores them as columns, the equations are written for rows.

* Model: ``z = C^T y + mu + eps``, ``y ~ N(0, I_q)``, ``eps ~ N(0, sigma^2 I_D)``, with
  ``C`` of shape (q, D) (``components_``, the paper's C; the paper's M-step writes C in the other
  orientation, we use the one that makes ``Z ~ C^T Y`` consistent). The paper omits the mean:
  we centre the data (``mean_``, re-estimated from the completed data at every M-step) and can
  optionally scale every column to unit variance (``scale=True``; default off because all
  columns are angles in radians).
* EM exactly as the paper, with sigma2 and Sigma = (I + sigma^-2 C C^T)^-1 (q x q):
    E-step  Y = sigma^-2 Sigma C Zc^T                                  (q x S)
    M-step  C^T = Zc^T Y^T (S Sigma + Y Y^T)^-1
            sigma^2 = [S Tr(C^T Sigma C) + sum_i ||zc_i - C^T y_i||^2 + D_h sigma_old^2] / (S D)
    missing entries are then re-estimated from ``Z_estim = C^T Y + mu`` (eq. 3).
  C and sigma^2 start uniform in (0, 1) from ``random_state`` (paper); missing entries start at
  the column mean (the paper starts the run-time query's hidden part at zero, which after
  centring is the same thing for centred data).
* Stopping: the paper's objective
  ``Psi = S D log sigma^2 + sigma^-2 D_h sigma_old^2 + sigma^-2 [sum ||zc - C^T y||^2 + S Tr(C^T Sigma C)]``
  (we keep the factor S on the trace term, matching the M-step, so that Psi is the negative
  expected complete-data log-likelihood up to constants); stop when its relative change is below
  ``tol`` (paper: 1e-5) or after ``max_iter``. ``objective_`` holds Psi per iteration and
  ``log_likelihood_`` the exact PPCA log-likelihood of the completed data per iteration (monotone
  for complete data, since this is then plain EM for PPCA).
* Latent dimension: given, or the smallest that retains ``variance_retained`` (paper: 95 %) of
  the variance of the mean-imputed, centred training data.

:class:`PPCAConditional` is the closed-form Gaussian conditional of some coordinates given the
others (everything per frame precomputed), what PPCA-IM's inference reads.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Param, store_params
from .numerics import LOG_2PI, check_random_state

__all__ = ["PPCA", "PPCAConditional", "PARAMS", "as_2d_float"]

# The PPCA's hyper-parameters, their one default (PPCA-IM's PARAMS include them).
PARAMS = (
    Param("n_components", None, "int_or_none", "latent dimension, or auto: the smallest that keeps "
          "variance_retained of the variance", low=1, flag="latent-dims"),
    Param("variance_retained", 0.95, "float", "variance kept when the latent dimension is auto "
          "(paper: 0.95)", low=1e-9, high=1.0),
    Param("max_iter", 500, "int", "EM iteration limit", low=1, flag="max-iter"),
    Param("tol", 1e-5, "float", "EM stops when the objective changes less than this, relative "
          "(paper: 1e-5)", low=1e-300),
    Param("scale", False, "bool", "scale every column to unit variance before fitting (the paper does not)"),
    Param("random_state", 0, "int", "seed of the EM initialisation", flag="seed"),
)
_D = {p.name: p.default for p in PARAMS}


def as_2d_float(x, name: str, allow_nan: bool = False) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be 2-D (frames x features), got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"{name} is empty (shape {arr.shape})")
    if not allow_nan and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    if allow_nan and np.any(np.isinf(arr)):
        raise ValueError(f"{name} contains inf (NaN marks missing values; inf is not allowed)")
    return arr


class PPCA:
    """Probabilistic PCA fitted by the paper's EM with missing values (NaN entries).

    Parameters
    ----------
    n_components : int or None
        Latent dimension q; None picks the smallest q retaining ``variance_retained``.
    variance_retained : float
        Fraction of variance kept when ``n_components`` is None (paper: 0.95).
    max_iter, tol : EM limits; stop when the relative change of Psi is below ``tol``.
    scale : bool
        Scale columns to unit variance before fitting (the paper does not).
    random_state : seed for the uniform (0, 1) initialisation of C and sigma^2.

    Fitted attributes: ``mean_`` (D,), ``scale_`` (D,), ``components_`` (q, D) = C,
    ``noise_variance_`` = sigma^2, ``n_components_``, ``n_iter_``, ``converged_``,
    ``objective_`` (Psi per iteration), ``log_likelihood_`` (per iteration),
    ``explained_variance_ratio_`` of the initial data, ``completed_`` (training data with
    missing entries filled in, unscaled).
    """

    def __init__(self, n_components=_D["n_components"], variance_retained=_D["variance_retained"],
                 max_iter=_D["max_iter"], tol=_D["tol"], scale=_D["scale"],
                 random_state=_D["random_state"]):
        store_params(self, locals())

    # -- fitting ---------------------------------------------------------------------------
    def _validate_params(self, D: int, S: int) -> None:
        if self.n_components is not None:
            if int(self.n_components) != self.n_components or not 1 <= self.n_components <= D:
                raise ValueError(f"n_components must be an integer in [1, {D}], got {self.n_components!r}")
        if not 0.0 < self.variance_retained <= 1.0:
            raise ValueError(f"variance_retained must be in (0, 1], got {self.variance_retained!r}")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError(f"max_iter must be a positive integer, got {self.max_iter!r}")
        if not self.tol > 0:
            raise ValueError(f"tol must be positive, got {self.tol!r}")
        if S < 2:
            raise ValueError(f"PPCA needs at least 2 samples, got {S}")

    def fit(self, Z) -> "PPCA":
        Z = as_2d_float(Z, "Z", allow_nan=True)
        S, D = Z.shape
        self._validate_params(D, S)
        missing = np.isnan(Z)
        if missing.all(axis=0).any():
            cols = np.flatnonzero(missing.all(axis=0))[:5].tolist()
            raise ValueError(f"Z has columns with no observed value (first: {cols})")
        with np.errstate(invalid="ignore"):
            mean = np.nanmean(Z, axis=0)
        Zf = np.where(missing, mean, Z)
        if self.scale:
            std = Zf.std(axis=0)
            scale = np.where(std > 1e-12, std, 1.0)
        else:
            scale = np.ones(D)
        Zs = Zf / scale
        # Variance spectrum of the mean-imputed data decides q when it is not given.
        sing = np.linalg.svd(Zs - Zs.mean(axis=0), compute_uv=False)
        var = sing ** 2
        ratio = var / var.sum() if var.sum() > 0 else np.full_like(var, 1.0 / var.size)
        self.explained_variance_ratio_ = ratio
        if self.n_components is None:
            q = int(np.searchsorted(np.cumsum(ratio), self.variance_retained - 1e-12) + 1)
            q = min(max(q, 1), min(S - 1, D))
        else:
            q = int(self.n_components)
        rng = check_random_state(self.random_state)
        C = rng.uniform(0.0, 1.0, size=(q, D))
        sigma2 = float(rng.uniform(0.0, 1.0))
        sigma2 = max(sigma2, 1e-3)  # a draw of exactly ~0 would make the first E-step singular
        Zs, C, sigma2, mu, hist = self._em(Zs, missing, C, sigma2, self.max_iter, self.tol)
        self.mean_ = mu * scale
        self.scale_ = scale
        self.components_ = C
        self.noise_variance_ = sigma2
        self.n_components_ = q
        self.n_features_in_ = D
        self.objective_ = np.asarray(hist[0])
        self.log_likelihood_ = np.asarray(hist[1])
        self.n_iter_ = len(hist[0])
        self.converged_ = hist[2]
        self.completed_ = Zs * scale
        self._precompute()
        return self

    @staticmethod
    def _em(Zs, missing, C, sigma2, max_iter, tol):
        """The paper's EM on scaled data ``Zs`` (missing entries pre-filled); returns the
        completed data, C, sigma^2, mean and (Psi history, log-likelihood history, converged)."""
        S, D = Zs.shape
        q = C.shape[0]
        D_h = int(missing.sum())
        any_missing = D_h > 0
        eye = np.eye(q)
        psi_hist, ll_hist = [], []
        psi_old = None
        converged = False
        Zs = Zs.copy()
        for _ in range(max_iter):
            mu = Zs.mean(axis=0)
            Zc = Zs - mu
            # E-step (paper): Sigma = (I + sigma^-2 C C^T)^-1, Y = sigma^-2 Sigma C Z.
            Sigma = np.linalg.inv(eye + (C @ C.T) / sigma2)
            Y = (Zc @ C.T) @ Sigma / sigma2                       # (S, q), rows y_i
            # M-step: C^T = Z^T Y (S Sigma + Y^T Y)^-1.
            C = np.linalg.solve(S * Sigma + Y.T @ Y, Y.T @ Zc)     # (q, D)
            recon = Y @ C
            resid = float(np.sum((Zc - recon) ** 2))
            trace = float(np.sum((C.T @ Sigma) * C.T))             # Tr(C^T Sigma C)
            sigma2_old = sigma2
            sigma2 = (S * trace + resid + D_h * sigma2_old) / (S * D)
            sigma2 = max(sigma2, 1e-12)
            psi = (S * D * np.log(sigma2) + D_h * sigma2_old / sigma2
                   + (resid + S * trace) / sigma2)
            psi_hist.append(float(psi))
            ll_hist.append(PPCA._log_likelihood_complete(Zc, C, sigma2))
            if any_missing:
                # eq. (3): re-estimate the missing entries from Z_estim = C^T Y (+ mean).
                Zs[missing] = (recon + mu)[missing]
            if psi_old is not None and abs(psi - psi_old) <= tol * max(abs(psi_old), 1e-300):
                converged = True
                break
            psi_old = psi
        mu = Zs.mean(axis=0)
        return Zs, C, sigma2, mu, (psi_hist, ll_hist, converged)

    @staticmethod
    def _log_likelihood_complete(Zc, C, sigma2) -> float:
        """Exact log-likelihood of centred complete data under N(0, C^T C + sigma^2 I)."""
        S, D = Zc.shape
        q = C.shape[0]
        M = sigma2 * np.eye(q) + C @ C.T
        L = np.linalg.cholesky(M)
        logdet = (D - q) * np.log(sigma2) + 2.0 * np.sum(np.log(np.diag(L)))
        P = Zc @ C.T                                              # (S, q)
        W = np.linalg.solve(L, P.T)                               # L^-1 C z
        quad = (np.sum(Zc ** 2) - np.sum(W ** 2)) / sigma2
        return float(-0.5 * (S * (D * LOG_2PI + logdet) + quad))

    def _precompute(self) -> None:
        C, s2 = self.components_, self.noise_variance_
        q = C.shape[0]
        M = s2 * np.eye(q) + C @ C.T
        self._latent_cov = s2 * np.linalg.inv(M)                  # Cov[y | z] for full z

    # -- inference -------------------------------------------------------------------------
    def _check_fitted(self):
        if not hasattr(self, "components_"):
            raise RuntimeError("this PPCA is not fitted yet: call fit() first")

    def transform(self, Z) -> np.ndarray:
        """Posterior mean of the latent for complete rows (S, D) -> (S, q)."""
        self._check_fitted()
        Z = as_2d_float(Z, "Z")
        if Z.shape[1] != self.n_features_in_:
            raise ValueError(f"Z has {Z.shape[1]} features, the model {self.n_features_in_}")
        Zc = (Z - self.mean_) / self.scale_
        return (Zc @ self.components_.T) @ self._latent_cov / self.noise_variance_

    def conditional(self, observed_idx, hidden_idx) -> "PPCAConditional":
        """Precomputed Gaussian conditional of ``hidden_idx`` given ``observed_idx``."""
        self._check_fitted()
        return PPCAConditional.from_ppca(self, np.asarray(observed_idx), np.asarray(hidden_idx))

    def score_samples(self, Z) -> np.ndarray:
        """Log-density of each complete row under the fitted model."""
        self._check_fitted()
        Z = as_2d_float(Z, "Z")
        idx = np.arange(self.n_features_in_)
        cond = PPCAConditional.from_ppca(self, idx, np.zeros(0, dtype=int))
        return cond.log_density(Z)


@dataclass
class PPCAConditional:
    """Closed-form p(z_h | z_o) and p(z_o) of a fitted PPCA, with everything per-frame
    precomputed: the latent projection ``P = M_o^-1 C_o`` (q x Do), ``C_h^T`` and constants."""

    observed_idx: np.ndarray
    hidden_idx: np.ndarray
    mean_o: np.ndarray          # (Do,) in data units
    inv_scale_o: np.ndarray     # (Do,)
    proj: np.ndarray            # (q, Do): E[y | z_o] = proj @ ((z_o - mean_o) * inv_scale_o)
    back: np.ndarray            # (q, q): u = C_o zc_o = back @ E[y]  (= M_o)
    loadings_h: np.ndarray      # (Dh, q) in data units: mean_h + loadings_h @ E[y]
    mean_h: np.ndarray          # (Dh,)
    variance_h: np.ndarray      # (Dh,) predictive variance (data units^2)
    latent_cov: np.ndarray      # (q, q) Cov[y | z_o]
    noise_variance: float
    logdet_const: float         # -0.5 (Do log 2pi + log|C_o^T C_o + sigma^2 I|)

    @classmethod
    def from_ppca(cls, model: PPCA, observed_idx, hidden_idx) -> "PPCAConditional":
        C, s2 = model.components_, model.noise_variance_
        q = C.shape[0]
        Co, Ch = C[:, observed_idx], C[:, hidden_idx]
        Mo = s2 * np.eye(q) + Co @ Co.T
        Mo_inv = np.linalg.inv(Mo)
        latent_cov = s2 * Mo_inv
        scale_h = model.scale_[hidden_idx]
        loadings_h = (Ch.T * scale_h[:, None])                       # (Dh, q)
        var_h = (s2 + np.einsum("hq,qr,hr->h", Ch.T, latent_cov, Ch.T)) * scale_h ** 2
        Do = len(observed_idx)
        sign, logdet_m = np.linalg.slogdet(Mo)
        logdet = (Do - q) * np.log(s2) + logdet_m + 2.0 * np.sum(np.log(model.scale_[observed_idx]))
        return cls(observed_idx=observed_idx, hidden_idx=hidden_idx,
                   mean_o=model.mean_[observed_idx].copy(),
                   inv_scale_o=1.0 / model.scale_[observed_idx],
                   proj=Mo_inv @ Co, back=Mo, loadings_h=loadings_h,
                   mean_h=model.mean_[hidden_idx].copy(), variance_h=var_h,
                   latent_cov=latent_cov, noise_variance=float(s2),
                   logdet_const=float(-0.5 * (Do * LOG_2PI + logdet)))

    def latent(self, Zo: np.ndarray) -> np.ndarray:
        """E[y | z_o] for rows (S, Do) -> (S, q)."""
        return ((Zo - self.mean_o) * self.inv_scale_o) @ self.proj.T

    def predict(self, Zo: np.ndarray):
        """Hidden part's posterior mean (S, Dh) and variance (Dh,) for observed rows."""
        Y = self.latent(Zo)
        return self.mean_h + Y @ self.loadings_h.T, self.variance_h

    def log_density(self, Zo: np.ndarray) -> np.ndarray:
        """log N(z_o; mu_o, C_o^T C_o + sigma^2 I) per row, via Woodbury (no D x D matrix)."""
        d = (Zo - self.mean_o) * self.inv_scale_o
        Y = d @ self.proj.T
        U = Y @ self.back.T                                           # C_o d
        quad = (np.einsum("sd,sd->s", d, d) - np.einsum("sq,sq->s", U, Y)) / self.noise_variance
        return self.logdet_const - 0.5 * quad
