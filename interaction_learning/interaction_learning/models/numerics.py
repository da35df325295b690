"""Numerics shared by the algorithms: k-means++, closed-form PPCA, the random-state check.

Log-sums use :func:`scipy.special.logsumexp` directly; ``LOG_2PI`` is the one constant of the
Gaussian normalisers. Plain numpy/scipy (scikit-learn is a test-only dependency).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["LOG_2PI", "check_random_state", "kmeans", "ppca_from_cov", "ppca_terms"]

LOG_2PI = float(np.log(2.0 * np.pi))


def check_random_state(random_state) -> np.random.Generator:
    """A numpy Generator: ``random_state`` itself if it is one, else seeded by it (int/None)."""
    if isinstance(random_state, np.random.Generator):
        return random_state
    return np.random.default_rng(random_state)


def kmeans(X: np.ndarray, k: int, rng: np.random.Generator, n_iter: int = 100) -> np.ndarray:
    """Lloyd's K-means with k-means++ seeding (deterministic for a given rng). Returns labels;
    a cluster left empty is re-seeded at the worst-fit frames."""
    n = X.shape[0]
    if k > n:
        raise ValueError(f"cannot make {k} states from {n} training frames")
    sq = np.einsum("nd,nd->n", X, X)
    centers = np.empty((k, X.shape[1]))
    centers[0] = X[rng.integers(n)]
    d2 = np.maximum(sq - 2 * X @ centers[0] + centers[0] @ centers[0], 0.0)
    for j in range(1, k):
        total = d2.sum()
        idx = rng.choice(n, p=d2 / total) if total > 0 else rng.integers(n)
        centers[j] = X[idx]
        d2 = np.minimum(d2, np.maximum(sq - 2 * X @ centers[j] + centers[j] @ centers[j], 0.0))
    labels = np.full(n, -1)
    for _ in range(n_iter):
        dist = sq[:, None] - 2 * X @ centers.T + np.einsum("kd,kd->k", centers, centers)[None]
        new = np.argmin(dist, axis=1)
        if np.array_equal(new, labels):
            break
        labels = new
        counts = np.bincount(labels, minlength=k)
        sums = np.zeros_like(centers)
        np.add.at(sums, labels, X)
        empty = counts == 0
        centers[~empty] = sums[~empty] / counts[~empty, None]
        if empty.any():  # re-seed empty clusters at the worst-fit points
            worst = np.argsort(dist[np.arange(n), labels])[::-1][: int(empty.sum())]
            centers[empty] = X[worst]
    return labels


def ppca_from_cov(S: np.ndarray, q: int) -> tuple[np.ndarray, float]:
    """Closed-form maximum-likelihood PPCA (Tipping & Bishop) of a covariance S (D, D):
    ``W = U_q (L_q - sigma^2 I)^1/2`` (W (D, q)) and ``sigma^2`` the mean discarded eigenvalue
    (floored at 1e-12 of the mean variance)."""
    D = S.shape[0]
    # only the q leading eigenpairs are needed; the rest enter through the trace
    lam, U = scipy.linalg.eigh(S, subset_by_index=(D - q, D - 1))
    lam, U = lam[::-1], U[:, ::-1]
    sigma2 = float(max(np.trace(S) - lam.sum(), 0.0) / (D - q))
    sigma2 = max(sigma2, 1e-12 * float(np.trace(S)) / D, 1e-300)
    W = U * np.sqrt(np.maximum(lam - sigma2, 0.0))
    return W, sigma2


def ppca_terms(W: np.ndarray, sigma2: float) -> tuple[np.ndarray, np.ndarray, float]:
    """For N(mu, W W^T + sigma2 I): P = M^-1 W^T (q, D), M = W^T W + sigma2 I (q, q), and the
    log-determinant of the covariance (Woodbury)."""
    D, q = W.shape
    M = W.T @ W + sigma2 * np.eye(q)
    P = np.linalg.solve(M, W.T)
    logdet = (D - q) * np.log(sigma2) + np.linalg.slogdet(M)[1]
    return P, M, float(logdet)
