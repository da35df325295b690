"""Robot safety on the command output: joint limits, per-frame velocity limits, finite values,
and a smooth way to the rest posture."""
from __future__ import annotations

import numpy as np

from . import nao_model as nm

__all__ = ["SafetyFilter"]


class SafetyFilter:
    """Commands (24,) in ``nao_model.JOINT_NAMES`` order in, safe commands out.

    * clamped to the joint limits, shrunk by ``margin`` [rad];
    * each joint moves at most ``velocity_scale`` x its velocity limit x dt per step;
    * the follower of a coupled pair (RHipYawPitch) always equals its leader;
    * a non-finite command holds the previous output (nothing non-finite is ever returned).
    """

    def __init__(self, velocity_scale: float = 0.5, margin: float = 0.01):
        if not 0 < velocity_scale <= 1:
            raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale!r}")
        lo, hi, vel = nm.limits()
        self.lower, self.upper = lo + margin, hi - margin
        self.max_speed = vel * float(velocity_scale)
        self._follow = [(nm.JOINT_NAMES.index(f), nm.JOINT_NAMES.index(l)) for f, l in nm.COUPLED.items()]
        self.rest = np.clip(np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES]), self.lower, self.upper)
        self.last = None

    def reset(self, q=None):
        self.last = None if q is None else np.clip(np.asarray(q, dtype=float), self.lower, self.upper)

    def __call__(self, q_cmd, dt: float) -> np.ndarray:
        q = np.asarray(q_cmd, dtype=np.float64)
        if not np.all(np.isfinite(q)):
            return (self.last if self.last is not None else self.rest).copy()
        q = np.clip(q, self.lower, self.upper)
        for f, l in self._follow:
            q[f] = q[l]
        if self.last is not None and dt > 0:
            step = self.max_speed * dt
            q = self.last + np.clip(q - self.last, -step, step)
        self.last = q
        return q.copy()

    def towards_rest(self, dt: float) -> np.ndarray:
        """One velocity-limited step towards the rest posture."""
        return self(self.rest, dt)
