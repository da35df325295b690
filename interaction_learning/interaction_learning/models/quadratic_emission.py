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

__all__ = ["QuadraticFormEmission"]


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
