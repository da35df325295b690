"""Per-frame Gaussian log-densities of many states as one matrix-vector product (float32 or 64).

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

Used by PM-IM's :class:`~interaction_learning.models.pm_im.ForwardFilter`; any model whose
online step evaluates many Gaussian densities of one frame can use it (e.g. an HMM whose states
carry Gaussians over the partner's frame).
"""
from __future__ import annotations

import numpy as np

__all__ = ["QuadraticFormEmission", "LowRankEmission", "SplitEmission", "full_covariance_emission"]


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
        return cls(means, prec, -0.5 * (D * np.log(2.0 * np.pi) + logdet), dtype, center)

    @property
    def bytes_per_frame(self) -> int:
        """Bytes of coefficients the GEMV reads per frame (the memory-bound part)."""
        return int(self.G.nbytes)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        D = self.n_features
        f = self._feat
        d = f[:D]
        np.subtract(x, self.center, out=d, casting="same_kind")
        if self.diagonal:
            np.multiply(d, d, out=f[D:])
        else:
            np.take(d, self._iu[0], out=self._left)
            np.take(d, self._iu[1], out=self._right)
            np.multiply(self._left, self._right, out=f[D:])
        np.dot(f, self.G, out=self._lin_out)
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
    eigen-directions of the floor alone have ``w_k = 0``. Keeping the terms with
    ``w_k > rank_tol``:

        log N_s(x) = k_s + (e_s / c_s) . d - |d|^2 / (2 c_s) + |A_s (d - e_s)|^2 / 2,

    ``d = x - center``, ``e_s = mu_s - center``, ``A_s`` the kept rows ``sqrt(w_k / c_s) v_k^T``
    (r_s rows). One GEMV over ``[d, |d|^2]`` with the stacked (D + 1, S + sum r_s) matrix, then a
    segmented sum of squares: ``(S + R)(D + 1)`` coefficients per frame instead of
    ``S (D + D(D+1)/2)``. At the paper's operating point (12 behaviours x 70 states, 54-D, ~120
    frames per behaviour) the states keep 3-8 rows each: 5-8x fewer bytes, small enough for the
    core's L2 cache.

    The dropped terms only raise the density, so the result is never above the exact one and
    below it by at most ``rank_tol |x - mu_s|^2 / (2 c_s)`` (``error_bound``): ``rank_tol``
    times the isotropic floor's part of the Mahalanobis term. ``rank_tol=0`` drops only the
    exact zeros (the result equals the exact density to round-off).

    Parameters
    ----------
    means : (S, D). covariances : (S, D, D) symmetric positive definite.
    rank_tol : relative weight below which an eigen-direction is dropped (see above).
    dtype : np.float32 (default) or np.float64, of the GEMV (constants stay float64).
    center : (D,) expansion point; default the mean of ``means``.
    """

    def __init__(self, means, covariances, rank_tol=1e-8, dtype=np.float32, center=None):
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
        # Every state owns at least one row (a zero row if it keeps none) so that the segmented
        # sum never sees an empty segment.
        rows = np.maximum(self.ranks, 1)
        self._starts = np.concatenate([[0], np.cumsum(rows)[:-1]]).astype(np.intp)
        R = int(rows.sum())
        self.center = means.mean(axis=0) if center is None else np.asarray(center, np.float64).copy()
        e = means - self.center
        A = np.zeros((R, D))
        owner = np.repeat(np.arange(S), rows)
        for s in range(S):
            k = keep[s]
            n = int(self.ranks[s])
            A[self._starts[s]:self._starts[s] + n] = np.sqrt(w[s, k] / c[s])[:, None] * evecs[s][:, k].T
        dropped = np.where(keep, 0.0, w)
        self._dropped = dropped.max(axis=1) / c                # (S,) largest dropped coefficient
        self._inv_c = 1.0 / c
        self._means = means
        log_norm = -0.5 * (D * np.log(2.0 * np.pi) + np.log(evals).sum(axis=1))
        self.const = log_norm - 0.5 * np.einsum("sd,sd->s", e, e) / c        # float64
        top = np.concatenate([e / c[:, None], (-0.5 / c)[:, None]], axis=1)   # (S, D + 1)
        bottom = np.concatenate([A, np.zeros((R, 1))], axis=1)                # (R, D + 1)
        # (D + 1, S + R): ``feat @ M`` runs along the long rows (faster than M^T's short ones).
        self.M = np.ascontiguousarray(np.concatenate([top, bottom]).T, dtype=self.dtype)
        self._offset = np.einsum("rd,rd->r", A, e[owner]).astype(self.dtype)  # A_s e_s per row
        self.n_states, self.n_features, self.n_rows = S, D, R
        self._feat = np.empty(D + 1, dtype=self.dtype)
        self._y = np.empty(S + R, dtype=self.dtype)
        self._seg = np.empty(S, dtype=self.dtype)
        self._out = np.empty(S, dtype=np.float64)

    @property
    def bytes_per_frame(self) -> int:
        """Bytes of coefficients read per frame (the GEMV matrix and the row offsets)."""
        return int(self.M.nbytes + self._offset.nbytes)

    def error_bound(self, x: np.ndarray) -> np.ndarray:
        """Largest possible ``exact - self(x)`` per state (S,), from the dropped terms (>= 0)."""
        diff = np.asarray(x, dtype=np.float64) - self._means
        return 0.5 * self._dropped * np.einsum("sd,sd->s", diff, diff)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        D, S = self.n_features, self.n_states
        f = self._feat
        d = f[:D]
        np.subtract(x, self.center, out=d, casting="same_kind")
        f[D] = np.dot(d, d)
        y = self._y
        np.dot(f, self.M, out=y)
        z = y[S:]
        np.subtract(z, self._offset, out=z)
        np.multiply(z, z, out=z)
        np.add.reduceat(z, self._starts, out=self._seg)
        self._seg *= 0.5
        self._seg += y[:S]
        np.add(self.const, self._seg, out=self._out)
        return self._out


class SplitEmission:
    """Several evaluators over disjoint subsets of S states, answering as one: ``parts`` is a
    list of (state indices, evaluator); ``__call__(x)`` -> (S,) float64 in the original order."""

    def __init__(self, n_states, parts):
        self.parts = [(np.asarray(idx, dtype=np.intp), em) for idx, em in parts]
        covered = np.sort(np.concatenate([idx for idx, _ in self.parts]))
        if not np.array_equal(covered, np.arange(n_states)):
            raise ValueError(f"the parts must cover the {n_states} states exactly once")
        self.n_states = n_states
        self.dtype = self.parts[0][1].dtype
        self._out = np.empty(n_states, dtype=np.float64)

    @property
    def bytes_per_frame(self) -> int:
        return int(sum(em.bytes_per_frame for _, em in self.parts))

    def error_bound(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(self.n_states)
        for idx, em in self.parts:
            if hasattr(em, "error_bound"):
                out[idx] = em.error_bound(x)
        return out

    def __call__(self, x: np.ndarray) -> np.ndarray:
        for idx, em in self.parts:
            np.put(self._out, idx, em(x))
        return self._out


def full_covariance_emission(means, covariances, precisions, log_norm, dtype=np.float32,
                             rank_tol=1e-8):
    """The cheapest exact-form evaluator of S full-covariance Gaussians, chosen per state: a
    state whose covariance keeps r eigen-directions at ``rank_tol`` costs (r + 1)(D + 1)
    coefficients in :class:`LowRankEmission`, D + D(D+1)/2 in :class:`QuadraticFormEmission`
    (states that own many frames have near-full-rank scatters). Both parts share one expansion
    centre; ``rank_tol=None``: the quadratic form for every state."""
    means = np.asarray(means, dtype=np.float64)
    cov = np.asarray(covariances, dtype=np.float64)
    precisions = np.asarray(precisions, dtype=np.float64)
    log_norm = np.asarray(log_norm, dtype=np.float64)
    if rank_tol is None:
        return QuadraticFormEmission(means, precisions, log_norm, dtype=dtype)
    S, D = means.shape
    evals = np.linalg.eigvalsh(cov)
    ranks = (1.0 - evals[:, :1] / evals > rank_tol).sum(axis=1)
    low = (ranks + 1) * (D + 1) < D + D * (D + 1) // 2
    center = means.mean(axis=0)
    if low.all():
        return LowRankEmission(means, cov, rank_tol, dtype, center)
    if not low.any():
        return QuadraticFormEmission(means, precisions, log_norm, dtype, center)
    lo, hi = np.flatnonzero(low), np.flatnonzero(~low)
    return SplitEmission(S, [
        (lo, LowRankEmission(means[lo], cov[lo], rank_tol, dtype, center)),
        (hi, QuadraticFormEmission(means[hi], precisions[hi], log_norm[hi], dtype, center))])
