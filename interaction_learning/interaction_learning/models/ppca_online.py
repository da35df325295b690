"""The online side of PPCA-IM: the run-time temporal embedding (:class:`EmbeddingWindow`), the
frozen view of a fitted library that inference reads (:class:`PPCAOnline`) and the per-frame
:class:`PPCAStepper`, with the latent AR(1) dynamics iterated for the anticipation
(:func:`latent_ahead`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Stepper, check_frames_ahead

__all__ = ["EmbeddingWindow", "PPCAOnline", "PPCAStepper", "latent_ahead"]


def latent_ahead(dynamics, k: int):
    """(F^k, c_k, Q_k) of the AR(1) latent dynamics ``(F, g, Q)`` iterated k frames: the latent
    k frames on is ``F^k y + c_k`` with covariance ``Q_k``."""
    F, g, Q = dynamics
    q = len(g)
    Fk, c, Qk = np.eye(q), np.zeros(q), np.zeros((q, q))
    for _ in range(k):
        Fk, c, Qk = F @ Fk, F @ c + g, F @ Qk @ F.T + Q
    return Fk, c, Qk


NO_DYNAMICS = ("this PPCA-IM model has no latent dynamics (written before anticipation existed): "
                "retrain it to use a lookahead")


class EmbeddingWindow:
    """Online form of :class:`TemporalEmbedding` with no per-frame allocation.

    A doubled ring buffer keeps the last ``tau + 1`` frames contiguous, newest first, so
    ``push`` returns a view equal to the latest row of ``TemporalEmbedding.transform``. The
    first frame after a reset fills the whole window (the history is primed with it), so there
    is an embedding from the first frame on; from frame tau on it equals the paper's eq. (1).
    """

    def __init__(self, tau: int, n_features: int):
        self.tau = int(tau)
        self.n_features = int(n_features)
        self._length = self.tau + 1
        self._buffer = np.zeros((2 * self._length, self.n_features))
        self._head = 0
        self.count = 0

    def reset(self) -> None:
        self._head = 0
        self.count = 0

    @property
    def ready(self) -> bool:
        """True once a frame was pushed (the history is primed by the first frame)."""
        return self.count > 0

    def push(self, frame: np.ndarray) -> np.ndarray:
        if self.count == 0:
            self._buffer[:] = frame
        self._head = (self._head - 1) % self._length
        self._buffer[self._head] = frame
        self._buffer[self._head + self._length] = frame
        self.count += 1
        return self._buffer[self._head: self._head + self._length].reshape(-1)


@dataclass(frozen=True)
class PPCAOnline:
    """What PPCA-IM's stepper reads, per behaviour, built once (:meth:`PPCAIM.online_view`): the
    conditional of the controlled agent given the embedding, the latent dynamics (None: a file
    written before the anticipation) and the partner's read-out of the embedding's newest frame
    (loadings (Db, q), noise variance (Db,), mean (Db,), data units)."""

    behaviors: tuple
    tau: int
    n_features_b: int
    conditionals: tuple
    dynamics: tuple
    partner_loadings: tuple
    partner_noise: tuple
    partner_mean: tuple

    @classmethod
    def from_estimators(cls, behaviors, estimators, tau, n_features_b) -> "PPCAOnline":
        L, noise, mean = [], [], []
        for est in estimators:
            p, da, db = est.ppca_, est.n_features_a_, est.n_features_b_
            cols = slice(da, da + db)
            L.append(p.components_[:, cols].T * p.scale_[cols][:, None])
            noise.append(p.noise_variance_ * p.scale_[cols] ** 2)
            mean.append(p.mean_[cols])
        return cls(tuple(behaviors), int(tau), int(n_features_b),
                   tuple(m.conditional_ for m in estimators),
                   tuple(getattr(m, "latent_dynamics_", None) for m in estimators),
                   tuple(L), tuple(noise), tuple(mean))


class PPCAStepper(Stepper):
    """Online PPCA-IM over all behaviours of a frozen :class:`PPCAOnline`: one embedding window,
    one mat-vec over the stacked latent projections of every behaviour, then each behaviour's
    log-density of the embedding (``log p(b*_t | h)``, the paper's selection score) and, on
    request, its response."""

    def __init__(self, view: PPCAOnline):
        conds = list(view.conditionals)
        self.view = view
        self.behaviors = list(view.behaviors)
        self._window = EmbeddingWindow(view.tau, view.n_features_b)
        self._slices = np.cumsum([0] + [c.proj.shape[0] for c in conds])
        P = [c.proj * c.inv_scale_o[None, :] for c in conds]
        self._P = np.ascontiguousarray(np.vstack(P))                       # (sum q, Do)
        self._P_mu = np.concatenate([p @ c.mean_o for p, c in zip(P, conds)])
        w2 = np.vstack([c.inv_scale_o ** 2 for c in conds])                # (H, Do)
        self._mu_w2_mu = np.array([np.sum(c.inv_scale_o ** 2 * c.mean_o ** 2) for c in conds])
        self._w2_mu_vec = np.ascontiguousarray(w2 * np.vstack([c.mean_o for c in conds]))
        self._w2 = np.ascontiguousarray(w2)
        self._conds = conds
        self._ahead_ops, self._forecast_ops = {}, {}      # anticipation, cached per k / steps
        self._ll = np.empty(len(conds))
        self._Y = np.zeros(self._P.shape[0])

    def reset(self) -> None:
        self._window.reset()

    def step(self, b: np.ndarray) -> np.ndarray:
        z = self._window.push(b)
        np.subtract(self._P @ z, self._P_mu, out=self._Y)
        sq = self._w2 @ (z * z) - 2.0 * (self._w2_mu_vec @ z) + self._mu_w2_mu
        for h, c in enumerate(self._conds):
            y = self._Y[self._slices[h]: self._slices[h + 1]]
            self._ll[h] = c.logdet_const - 0.5 * (sq[h] - (c.back @ y) @ y) / c.noise_variance
        return self._ll

    def _ahead(self, h: int, k: int):
        dyn = self.view.dynamics[h]
        if dyn is None:
            raise ValueError(NO_DYNAMICS)
        return latent_ahead(dyn, k)

    def response(self, h: int, frames_ahead: int = 0):
        c = self._conds[h]
        y = self._Y[self._slices[h]: self._slices[h + 1]]
        k = check_frames_ahead(frames_ahead)
        if k == 0:
            return c.mean_h + c.loadings_h @ y, c.variance_h
        ops = self._ahead_ops.get((h, k))
        if ops is None:      # per (behaviour, k): the response is M y + m, its variance constant
            Fk, ck, Qk = self._ahead(h, k)
            L = c.loadings_h
            ops = self._ahead_ops[(h, k)] = (L @ Fk, c.mean_h + L @ ck,
                                             c.variance_h + np.einsum("hq,qr,hr->h", L, Qk, L))
        M, m, var = ops
        return M @ y + m, var

    def anticipation_problem(self):
        return NO_DYNAMICS if any(d is None for d in self.view.dynamics) else None

    def forecast(self, h: int, steps: int):
        """The partner's frames 1..steps ahead: the latent iterated by the AR(1) model, read
        out through the loadings of the embedding's newest frame (mean, noise + propagated
        latent variance)."""
        steps = check_frames_ahead(steps)
        y = self._Y[self._slices[h]: self._slices[h + 1]]
        ops = self._forecast_ops.get((h, steps))
        if ops is None:      # per (behaviour, steps): all steps' means as one (steps Db, q) product
            v = self.view
            L, noise, mean = v.partner_loadings[h], v.partner_noise[h], v.partner_mean[h]
            M, m, var = [], [], []
            for i in range(steps):
                Fk, ck, Qk = self._ahead(h, i + 1)
                M.append(L @ Fk)
                m.append(mean + L @ ck)
                var.append(noise + np.einsum("dq,qr,dr->d", L, Qk, L))
            ops = self._forecast_ops[(h, steps)] = (np.vstack(M), np.concatenate(m),
                                                    np.stack(var), len(mean))
        M, m, var, db = ops
        return (M @ y + m).reshape(steps, db), var.copy()
