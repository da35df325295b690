"""Gaussian emissions of many states: :class:`GaussianEmission` (batched log-densities of a
trial, with precision Cholesky factors) and the per-frame log-densities as one matrix-vector
product (float32 or 64), exact or low rank.

For a stack of S Gaussians N(mu_s, Lambda_s^-1) and a frame x, with d = x - c for a fixed
centre c (the mean of the states' means: "expanded around the mean state"):

    log N_s(x) = k_s + h_s . d + q_s . phi(d)
    k_s = log_norm_s - e_s^T Lambda_s e_s / 2,   h_s = Lambda_s e_s,   e_s = mu_s - c
    phi(d) = (d_i d_j)_{i <= j},   q_s = -Lambda_s,ii / 2 (i = j), -Lambda_s,ij (i < j)

(diagonal precisions: phi(d) = d^2, q_s = -diag(Lambda_s) / 2). The coefficients are computed
in float64; ``k_s`` stays float64 and only the GEMV over [d, phi(d)] runs in ``dtype``. The
expansion around the centre keeps float32 accurate: the GEMV then sums terms of the size of the
frame's spread around the states, not of its absolute values, so there is no cancellation of
large numbers (the raw expansion at c = 0 loses several digits in float32). The GEMV streams
``(D + K) * S * itemsize`` bytes per frame (K = D(D+1)/2 full, D diagonal): it is memory bound,
and float32 halves it.

Used by PM-IM's :class:`~interaction_learning.models.pm_im_online.ForwardFilter`; any model whose
online step evaluates many Gaussian densities of one frame can use it (e.g. an HMM whose states
carry Gaussians over the partner's frame).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dtrtri as _dtrtri

from .numerics import LOG_2PI

__all__ = ["GaussianEmission", "QuadraticFormEmission", "LowRankEmission", "full_covariance_emission"]


class QuadraticFormEmission:
    """``log N_s(x)`` for S Gaussians at once; ``__call__(x)`` -> (S,) float64 (a view of an
    internal buffer, overwritten by the next call: copy it to keep it).

    Parameters
    ----------
    means : (S, D) state means.
    precisions : (S, D, D) precision matrices, or (S, D) diagonal precisions.
    log_norm : (S,) log normalisers, ``-(D log 2 pi + log|Sigma_s|) / 2``.
    dtype : np.float32 (default: half the bytes per frame) or np.float64.
    center : (D,) expansion point; default the mean of ``means``.
    """

    def __init__(self, means, precisions, log_norm, dtype=np.float32, center=None):
        means = np.asarray(means, dtype=np.float64)
        precisions = np.asarray(precisions, dtype=np.float64)
        log_norm = np.asarray(log_norm, dtype=np.float64)
        if means.ndim != 2:
            raise ValueError(f"means must be (S, D), got {means.shape}")
        S, D = means.shape
        self.diagonal = precisions.ndim == 2
        if precisions.shape != ((S, D) if self.diagonal else (S, D, D)):
            raise ValueError(f"precisions must be ({S}, {D}) or ({S}, {D}, {D}), got {precisions.shape}")
        if log_norm.shape != (S,):
            raise ValueError(f"log_norm must be ({S},), got {log_norm.shape}")
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype}")
        self.center = means.mean(axis=0) if center is None else np.asarray(center, np.float64).copy()
        e = means - self.center
        if self.diagonal:
            lin = precisions * e
            quad = -0.5 * precisions
            self._iu = None
        else:
            lin = np.einsum("sde,se->sd", precisions, e)
            iu = np.triu_indices(D)
            quad = -precisions[:, iu[0], iu[1]] * np.where(iu[0] == iu[1], 0.5, 1.0)
            self._iu = (iu[0].astype(np.intp), iu[1].astype(np.intp))
        self.const = log_norm - 0.5 * np.einsum("sd,sd->s", lin, e)      # float64
        # (D + K, S) so that one GEMV feat @ G gives all states.
        self.G = np.ascontiguousarray(np.concatenate([lin, quad], axis=1).T, dtype=self.dtype)
        self.n_states, self.n_features = S, D
        K = self.G.shape[0] - D
        self._feat = np.empty(D + K, dtype=self.dtype)
        self._left = np.empty(K, dtype=self.dtype) if not self.diagonal else None
        self._right = np.empty(K, dtype=self.dtype) if not self.diagonal else None
        self._lin_out = np.empty(S, dtype=self.dtype)
        self._out = np.empty(S, dtype=np.float64)
        self._d, self._phi = self._feat[:D], self._feat[D:]      # views made once

    @classmethod
    def from_covariances(cls, means, covariances, dtype=np.float32, center=None):
        """From covariances (S, D, D) or diagonal variances (S, D)."""
        means = np.asarray(means, dtype=np.float64)
        cov = np.asarray(covariances, dtype=np.float64)
        D = means.shape[1]
        if cov.ndim == 2:
            prec = 1.0 / cov
            logdet = np.log(cov).sum(axis=1)
        else:
            chol = np.linalg.cholesky(cov)
            inv_chol = np.linalg.inv(chol)
            prec = np.swapaxes(inv_chol, 1, 2) @ inv_chol
            logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        return cls(means, prec, -0.5 * (D * LOG_2PI + logdet), dtype, center)

    @property
    def bytes_per_frame(self) -> int:
        """Bytes of coefficients the GEMV reads per frame (the memory-bound part)."""
        return int(self.G.nbytes)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        d = self._d
        np.subtract(x, self.center, out=d, casting="same_kind")
        if self.diagonal:
            np.multiply(d, d, out=self._phi)
        else:
            np.take(d, self._iu[0], out=self._left)
            np.take(d, self._iu[1], out=self._right)
            np.multiply(self._left, self._right, out=self._phi)
        np.dot(self._feat, self.G, out=self._lin_out)
        np.add(self.const, self._lin_out, out=self._out)
        return self._out


class LowRankEmission:
    """``log N_s(x)`` for S full-covariance Gaussians whose covariances are a floor plus a
    low-rank scatter; ``__call__(x)`` -> (S,) float64 (a reused buffer, like
    :class:`QuadraticFormEmission`).

    PM-IM's covariances are ``S_s + Lambda``: a weighted scatter of the few frames a state owns
    plus the isotropic floor. With ``Sigma_s = V diag(e) V^T`` (eigenvalues ``e_1 = c_s`` the
    smallest) the precision is exactly

        Sigma_s^-1 = I / c_s - sum_k (1 / c_s - 1 / e_k) v_k v_k^T,

    and a term is negligible when its relative weight ``w_k = 1 - c_s / e_k`` (in [0, 1)) is:
    eigen-directions of the floor alone have ``w_k = 0``. Keeping the r_s terms with
    ``w_k > rank_tol``:

        log N_s(x) = k_s + (e_s / c_s) . d - |d|^2 / (2 c_s) + |A_s (d - e_s)|^2,

    ``d = x - center``, ``e_s = mu_s - center``, ``A_s`` the kept rows ``sqrt(w_k / (2 c_s)) v_k^T``.
    One GEMV over ``[|d|^2, d]`` with a (D + 1, S + sum r_s) matrix, then a segmented sum of
    squares: ``(r_s + 1)(D + 1)`` coefficients per state instead of the quadratic form's
    ``D + D(D+1)/2``. A state whose scatter has a high rank (it owns many frames) is cheaper as
    a quadratic form: those states (``low_rank`` False) go through a second GEMV over
    ``[d, phi(d)]`` as in :class:`QuadraticFormEmission`, in the same call. At the paper's
    operating point (12 behaviours x 70 states, 54-D, ~120 frames per behaviour) most states
    keep 2-8 rows: 2-4x fewer bytes per frame.

    The dropped terms only raise the density, so the result is never above the exact one and
    below it by at most ``rank_tol |x - mu_s|^2 / (2 c_s)`` (``error_bound``): ``rank_tol``
    times the isotropic floor's part of the Mahalanobis term. ``rank_tol=0`` drops only the
    exact zeros (the result equals the exact density to round-off).

    Parameters
    ----------
    means : (S, D). covariances : (S, D, D) symmetric positive definite.
    rank_tol : relative weight below which an eigen-direction is dropped (see above).
    dtype : np.float32 (default) or np.float64, of the GEMVs (constants stay float64).
    center : (D,) expansion point; default the mean of ``means``.
    quadratic_above : states keeping more rows than this use the quadratic form; default where
        that reads fewer bytes, ``(D + D(D+1)/2) / (D + 1) - 1`` rows.
    """

    def __init__(self, means, covariances, rank_tol=1e-8, dtype=np.float32, center=None,
                 quadratic_above=None):
        means = np.asarray(means, dtype=np.float64)
        cov = np.asarray(covariances, dtype=np.float64)
        if means.ndim != 2:
            raise ValueError(f"means must be (S, D), got {means.shape}")
        S, D = means.shape
        if cov.shape != (S, D, D):
            raise ValueError(f"covariances must be ({S}, {D}, {D}), got {cov.shape}")
        if not rank_tol >= 0:
            raise ValueError(f"rank_tol must be >= 0, got {rank_tol!r}")
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype}")
        evals, evecs = np.linalg.eigh(cov)                     # ascending; columns are v_k
        if not np.all(evals[:, 0] > 0):
            raise ValueError("covariances must be positive definite")
        c = evals[:, 0]
        w = 1.0 - c[:, None] / evals                           # (S, D) in [0, 1)
        keep = w > rank_tol
        self.ranks = keep.sum(axis=1)
        if quadratic_above is None:
            quadratic_above = (D + D * (D + 1) // 2) // (D + 1) - 1
        self.low_rank = self.ranks <= quadratic_above
        lo, hi = np.flatnonzero(self.low_rank), np.flatnonzero(~self.low_rank)
        self.center = means.mean(axis=0) if center is None else np.asarray(center, np.float64).copy()
        e = means - self.center
        log_norm = -0.5 * (D * LOG_2PI + np.log(evals).sum(axis=1))

        # Low-rank states: every one owns at least one row (a zero row if it keeps none), so
        # that the segmented sum never sees an empty segment.
        rows = np.maximum(self.ranks[lo], 1)
        self._starts = np.concatenate([[0], np.cumsum(rows)[:-1]]).astype(np.intp)
        R = int(rows.sum())
        A = np.zeros((R, D))
        for j, s in enumerate(lo):
            k = keep[s]
            A[self._starts[j]:self._starts[j] + self.ranks[s]] = (
                np.sqrt(w[s, k] / (2.0 * c[s]))[:, None] * evecs[s][:, k].T)
        owner = np.repeat(lo, rows)
        self._offset = np.einsum("rd,rd->r", A, e[owner]).astype(self.dtype)   # A_s e_s per row
        top = np.concatenate([(-0.5 / c[lo])[:, None], e[lo] / c[lo, None]], axis=1)  # (S_lo, D+1)
        bottom = np.concatenate([np.zeros((R, 1)), A], axis=1)                       # (R, D+1)
        # (D + 1, S_lo + R): ``feat @ M`` runs along the long rows (faster than M^T's short ones).
        self.M = np.ascontiguousarray(np.concatenate([top, bottom]).T, dtype=self.dtype)
        const = log_norm - 0.5 * np.einsum("sd,sd->s", e, e) / c
        # High-rank states: the quadratic form (its coefficients from the eigenvectors).
        n_lo = len(lo)
        if len(hi):
            prec = np.einsum("sdk,sk,sek->sde", evecs[hi], 1.0 / evals[hi], evecs[hi])
            quad = QuadraticFormEmission(means[hi], prec, log_norm[hi], self.dtype, self.center)
            self.G, self._iu = quad.G, quad._iu
            const[hi] = quad.const
            K = len(self._iu[0])
            self._left = np.empty(K, dtype=self.dtype)
            self._right = np.empty(K, dtype=self.dtype)
        else:
            self.G, K = None, 0
        self.const = const                                     # float64, original order
        self._dropped = np.where(keep, 0.0, w).max(axis=1) / c  # (S,) largest dropped coefficient
        self._dropped[hi] = 0.0
        self._means = means
        self.n_states, self.n_features, self.n_rows = S, D, R
        self._n_lo, self._n_lr = n_lo, n_lo + R
        # out[s] = const[s] + y[gather[s]]: low-rank states first in y, then their rows, then
        # the quadratic-form states.
        gather = np.empty(S, dtype=np.intp)
        gather[lo] = np.arange(n_lo)
        gather[hi] = self._n_lr + np.arange(len(hi))
        self._gather = gather
        self._feat = np.empty(1 + D + K, dtype=self.dtype)      # [|d|^2, d, phi(d)]
        self._y = np.empty(self._n_lr + len(hi), dtype=self.dtype)
        self._seg = np.empty(n_lo, dtype=self.dtype)
        self._tmp = np.empty(S, dtype=self.dtype)
        self._out = np.empty(S, dtype=np.float64)
        # Views made once (a slice per call costs as much as a small ufunc).
        f, y, n_lr = self._feat, self._y, self._n_lr
        self._v = dict(d=f[1:D + 1], f_lr=f[:D + 1], f_q=f[1:], phi=f[D + 1:], y_lr=y[:n_lr],
                       y_q=y[n_lr:], y_lo=y[:n_lo], z=y[n_lo:n_lr])

    @property
    def bytes_per_frame(self) -> int:
        """Bytes of coefficients read per frame (the GEMV matrices and the row offsets)."""
        return int(self.M.nbytes + self._offset.nbytes + (self.G.nbytes if self.G is not None else 0))

    def error_bound(self, x: np.ndarray) -> np.ndarray:
        """Largest possible ``exact - self(x)`` per state (S,), from the dropped terms (>= 0)."""
        diff = np.asarray(x, dtype=np.float64) - self._means
        return 0.5 * self._dropped * np.einsum("sd,sd->s", diff, diff)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        v = self._v
        d = v["d"]
        np.subtract(x, self.center, out=d, casting="same_kind")
        self._feat[0] = np.dot(d, d)
        np.dot(v["f_lr"], self.M, out=v["y_lr"])
        if self.G is not None:
            np.take(d, self._iu[0], out=self._left)
            np.take(d, self._iu[1], out=self._right)
            np.multiply(self._left, self._right, out=v["phi"])
            np.dot(v["f_q"], self.G, out=v["y_q"])
        if self._n_lo:
            z = v["z"]
            np.subtract(z, self._offset, out=z)
            np.multiply(z, z, out=z)
            np.add.reduceat(z, self._starts, out=self._seg)
            np.add(v["y_lo"], self._seg, out=v["y_lo"])
        np.take(self._y, self._gather, out=self._tmp)
        np.add(self.const, self._tmp, out=self._out)
        return self._out


def full_covariance_emission(means, covariances, precisions, log_norm, dtype=np.float32,
                             rank_tol=1e-8):
    """The evaluator of S full-covariance Gaussians that reads the fewest bytes per frame:
    :class:`LowRankEmission` (each state in the cheaper of its two forms) when at least one
    state is low-rank at ``rank_tol``, else :class:`QuadraticFormEmission`; ``rank_tol=None``:
    the quadratic form (exact to round-off) always."""
    if rank_tol is not None:
        low = LowRankEmission(means, covariances, rank_tol=rank_tol, dtype=dtype)
        if low.low_rank.any():
            return low
    return QuadraticFormEmission(means, precisions, log_norm, dtype=dtype)


class GaussianEmission:
    """N Gaussians over one agent's vector, with precomputed precision Cholesky factors.

    ``means`` (N, D); ``covars`` (N, D, D) for full or (N, D) for diagonal covariance.
    ``log_prob(X)`` -> (T, N). The online path evaluates the same densities as one GEMV
    (:class:`~interaction_learning.models.quadratic_emission.QuadraticFormEmission`).
    """

    def __init__(self, means: np.ndarray, covars: np.ndarray, covariance_type: str):
        self.means = np.asarray(means, dtype=np.float64)
        self.covars = np.asarray(covars, dtype=np.float64)
        self.covariance_type = covariance_type
        N, D = self.means.shape
        if covariance_type == "full":
            chol = np.linalg.cholesky(self.covars)                      # (N, D, D) lower
            inv = np.empty_like(chol)
            for s in range(N):                                          # L_s^-1 (LAPACK trtri)
                inv[s], info = _dtrtri(chol[s], lower=1)
                if info != 0:
                    raise np.linalg.LinAlgError("singular covariance")
            self.prec_chol = np.swapaxes(inv, 1, 2)                     # U_s = L_s^-T
            logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
            # For log_prob: one (T, D) x (D, N D) GEMM gives x U_s for every state at once.
            self._prec_flat = np.ascontiguousarray(self.prec_chol.transpose(1, 0, 2).reshape(D, N * D))
            self._mean_proj = np.einsum("nd,nde->ne", self.means, self.prec_chol)
        elif covariance_type == "diag":
            self.prec_chol = 1.0 / np.sqrt(self.covars)                 # (N, D)
            logdet = np.log(self.covars).sum(axis=1)
        else:
            raise ValueError(f"covariance_type must be 'full' or 'diag', got {covariance_type!r}")
        self.log_norm = -0.5 * (D * LOG_2PI + logdet)                  # (N,)

    @property
    def variances(self) -> np.ndarray:
        """Per-dimension variance (N, D)."""
        if self.covariance_type == "full":
            return np.diagonal(self.covars, axis1=1, axis2=2).copy()
        return self.covars

    def log_prob(self, X: np.ndarray) -> np.ndarray:
        if self.covariance_type == "full":
            # y_s = (x - mu_s) U_s for all states at once: (T, N, D)
            N, D = self.means.shape
            Y = (X @ self._prec_flat).reshape(len(X), N, D)
            Y -= self._mean_proj[None]
            quad = np.einsum("tne,tne->tn", Y, Y)
        else:
            P = self.prec_chol ** 2
            quad = (X ** 2) @ P.T - 2 * X @ (self.means * P).T + np.sum(self.means ** 2 * P, axis=1)
        return self.log_norm[None, :] - 0.5 * quad

    @property
    def precisions(self) -> np.ndarray:
        """Precision matrices (N, D, D) for full, diagonal precisions (N, D) for diag."""
        if self.covariance_type == "full":
            return self.prec_chol @ np.swapaxes(self.prec_chol, 1, 2)
        return self.prec_chol ** 2
