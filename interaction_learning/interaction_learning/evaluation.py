"""Evaluation of interaction models on demonstration trials, and two baselines.

Metrics per test trial (controlled agent A predicted from the opponent B):
* joint-angle RMSE [rad] over all 54 angles and frames after the model's warm-up;
* wrist position error [cm]: mean distance of both predicted wrists (canonical FK with the
  demonstrator's skeleton) to the recorded ones;
* recognition: the fraction of frames from the attack onset on where the selected behaviour is
  the trial's, and the time from the onset to the first frame from which the selection stays
  correct. The onset is detected from the data alone (the first frame where any opponent angle
  has moved more than ``onset_threshold`` rad from the first frame), so it works on any bag.

Baselines (both on the same temporal embedding as PPCA-IM, trained on all training trials of
all behaviours pooled, so they need no behaviour selection):
* :class:`NearestNeighbourIM`: the controlled agent's angles of the nearest training embedding;
* :class:`RidgeIM`: ridge regression from the embedding to the controlled agent's angles.
"""
from __future__ import annotations

import numpy as np

from . import skeleton as sk
from .models.ppca_im import TemporalEmbedding

__all__ = ["NearestNeighbourIM", "RidgeIM", "onset_index", "trial_metrics", "wrist_positions"]


class _EmbeddingBaseline:
    def __init__(self, tau=20):
        self.tau = int(tau)

    def _xy(self, trials):
        emb = TemporalEmbedding(self.tau)
        X = np.concatenate([emb.transform(B) for _, B in trials])
        Y = np.concatenate([A[self.tau:] for A, _ in trials])
        return X, Y

    def warmup_frames(self):
        return self.tau


class NearestNeighbourIM(_EmbeddingBaseline):
    """1-nearest neighbour on the temporal embedding (Euclidean)."""

    def fit(self, trials):
        self.X_, self.Y_ = self._xy(trials)
        self._sq = np.einsum("nd,nd->n", self.X_, self.X_)
        return self

    def predict(self, B):
        Z = TemporalEmbedding(self.tau).transform(B)
        d = self._sq[None, :] - 2.0 * Z @ self.X_.T
        return self.Y_[np.argmin(d, axis=1)]


class RidgeIM(_EmbeddingBaseline):
    """Ridge regression (centred, closed form) on the temporal embedding."""

    def __init__(self, tau=20, alpha=1.0):
        super().__init__(tau)
        self.alpha = float(alpha)

    def fit(self, trials):
        X, Y = self._xy(trials)
        self.x_mean_, self.y_mean_ = X.mean(axis=0), Y.mean(axis=0)
        Xc, Yc = X - self.x_mean_, Y - self.y_mean_
        # Dual form when there are fewer samples than features.
        if Xc.shape[0] < Xc.shape[1]:
            K = Xc @ Xc.T + self.alpha * np.eye(Xc.shape[0])
            self.coef_ = Xc.T @ np.linalg.solve(K, Yc)
        else:
            self.coef_ = np.linalg.solve(Xc.T @ Xc + self.alpha * np.eye(Xc.shape[1]), Xc.T @ Yc)
        return self

    def predict(self, B):
        Z = TemporalEmbedding(self.tau).transform(B)
        return self.y_mean_ + (Z - self.x_mean_) @ self.coef_


def onset_index(B, threshold=0.2) -> int:
    """First frame where any opponent angle moved more than ``threshold`` rad from frame 0."""
    moved = np.abs(np.asarray(B) - B[0]).max(axis=1) > threshold
    idx = np.flatnonzero(moved)
    return int(idx[0]) if idx.size else len(B)


def wrist_positions(A, offsets=None) -> np.ndarray:
    """(T, 2, 3) left and right wrist positions (canonical FK, root at the origin)."""
    p, _ = sk.forward_kinematics(A, offsets, root_positions=np.zeros((len(A), 3)))
    return p[:, [sk.JOINTS.index("LeftHand"), sk.JOINTS.index("RightHand")]]


def trial_metrics(pred, A, warmup, offsets=None, cm_per_unit=1.0):
    """RMSE [rad] and wrist error [cm] of predictions for frames warmup.. of trial A."""
    A = A[warmup:]
    n = min(len(pred), len(A))
    pred, A = pred[:n], A[:n]
    rmse = float(np.sqrt(np.mean((pred - A) ** 2)))
    err = np.linalg.norm(wrist_positions(pred, offsets) - wrist_positions(A, offsets), axis=2)
    return {"rmse_rad": rmse, "wrist_error_cm": float(err.mean() * cm_per_unit)}


def recognition(selected, names, truth, onset, warmup, rate):
    """Accuracy from the onset and time to a stable correct decision [s] (None if never)."""
    sel = np.asarray([names[i] for i in selected])
    start = max(onset - warmup, 0)
    after = sel[start:]
    if after.size == 0:
        return {"accuracy": None, "decision_s": None}
    correct = after == truth
    wrong = np.flatnonzero(~correct)
    first_stable = 0 if wrong.size == 0 else int(wrong[-1]) + 1
    decision = None if first_stable >= after.size else first_stable / rate
    return {"accuracy": float(correct.mean()), "decision_s": decision}
