"""Delays measured from signals (no rclpy): how long one signal trails another, and the delay
budget of the pipeline (issue 22).

* :func:`estimate_lag` - the lag of ``delayed`` behind ``reference`` (both (T, D) on one uniform
  grid): the peak of their cross-correlation, summed over the dimensions (each dimension
  centred; a dimension weighs by how much it moves), each lag's sum divided by its overlap so
  long lags are not penalised, the peak refined to a fraction of a sample by a parabola through
  its neighbours. One FFT per signal, vectorised over dimensions.
* :func:`resample` - irregularly stamped samples onto a uniform grid (linear interpolation, one
  vectorised gather).
* :class:`TrackingLag` - the robot's tracking lag online: the last ``window`` seconds of its
  commands and of its measured joint states (stamped), resampled at ``dt`` and
  cross-correlated; answers None until the window holds enough movement.
* :class:`StageLatency` - per-stage latency statistics (median, p90) over a sliding window.
* :func:`lookahead_from_budget` - ``lookahead:=auto``: the downstream delay (sensor stamp ->
  command, plus the robot's tracking lag), clipped to [0, max].
"""
from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["estimate_lag", "resample", "TrackingLag", "StageLatency", "lookahead_from_budget"]


def estimate_lag(reference, delayed, dt: float, max_lag: float | None = None,
                 min_std: float = 0.0):
    """(lag s, peak correlation in [-1, 1]) of ``delayed`` behind ``reference``: the shift L
    maximising the correlation of reference(t) with delayed(t + L); L > 0 means ``delayed``
    trails. Both (T,) or (T, D), the same uniform grid of step ``dt`` s. ``max_lag`` (s) bounds
    |L| (default: a third of the signal). Dimensions whose reference moves less than
    ``min_std`` (standard deviation) are left out. Returns (nan, nan) when nothing moves."""
    r = np.asarray(reference, dtype=np.float64)
    y = np.asarray(delayed, dtype=np.float64)
    if r.ndim == 1:
        r, y = r[:, None], y[:, None]
    if r.shape != y.shape or r.ndim != 2:
        raise ValueError(f"reference {r.shape} and delayed {y.shape} must have the same (T, D) shape")
    T = r.shape[0]
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    r = r - r.mean(axis=0)
    y = y - y.mean(axis=0)
    keep = (r.std(axis=0) > min_std) & (y.std(axis=0) > 0)
    if T < 4 or not keep.any():
        return float("nan"), float("nan")
    r, y = r[:, keep], y[:, keep]
    n = 1 << int(np.ceil(np.log2(2 * T)))
    cc = np.fft.irfft(np.sum(np.conj(np.fft.rfft(r, n, axis=0)) * np.fft.rfft(y, n, axis=0), axis=1), n)
    kmax = int(min(T - 2, T // 3 if max_lag is None else np.floor(max_lag / dt)))
    lags = np.arange(-kmax, kmax + 1)
    c = cc[lags % n] / (T - np.abs(lags))                    # mean product per overlapping sample
    i = int(np.argmax(c))
    frac = 0.0
    if 0 < i < len(c) - 1:                                   # parabola through the peak
        a, b, d = c[i - 1], c[i], c[i + 1]
        den = a - 2 * b + d
        frac = 0.5 * (a - d) / den if den < 0 else 0.0
    norm = np.sqrt(np.sum(r * r) * np.sum(y * y)) / T
    return float((lags[i] + frac) * dt), float(c[i] / norm) if norm > 0 else float("nan")


def resample(stamps, values, grid) -> np.ndarray:
    """Samples ``values`` (N, D) at increasing ``stamps`` (N,) linearly interpolated at ``grid``
    (G,) (held at the ends): (G, D)."""
    t = np.asarray(stamps, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    g = np.asarray(grid, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    if len(t) == 1:
        return np.repeat(v, len(g), axis=0)
    j = np.clip(np.searchsorted(t, g, side="right") - 1, 0, len(t) - 2)
    span = t[j + 1] - t[j]
    w = np.clip(np.divide(g - t[j], span, out=np.zeros_like(g), where=span > 0), 0.0, 1.0)[:, None]
    return v[j] * (1.0 - w) + v[j + 1] * w


class TrackingLag:
    """The robot's tracking lag from its commands and measured states (see module docstring).

    ``add_command(stamp_s, q)`` / ``add_state(stamp_s, q)`` with q (D,) the same joints in the
    same order; ``estimate()`` -> (lag s, correlation) over the last ``window`` s, or None when
    fewer than ``min_samples`` of either, or the commands moved less than ``min_motion``
    (rad, standard deviation of the most moving joint) in the window. The lag is searched in
    [-max_lag, max_lag]."""

    def __init__(self, window: float = 4.0, dt: float = 0.01, max_lag: float = 0.6,
                 min_motion: float = 0.02, min_samples: int = 10):
        if not (window > 0 and dt > 0 and max_lag > 0):
            raise ValueError("window, dt and max_lag must be > 0")
        self.window, self.dt, self.max_lag = float(window), float(dt), float(max_lag)
        self.min_motion, self.min_samples = float(min_motion), int(min_samples)
        self._cmd, self._state = deque(), deque()

    def reset(self) -> None:
        self._cmd.clear()
        self._state.clear()

    def _add(self, buf, stamp, q):
        if buf and stamp <= buf[-1][0]:        # out of order or repeated: keep the stream monotone
            return
        buf.append((float(stamp), np.array(q, dtype=np.float64)))
        while buf and buf[0][0] < stamp - self.window - self.max_lag:
            buf.popleft()

    def add_command(self, stamp: float, q) -> None:
        self._add(self._cmd, stamp, q)

    def add_state(self, stamp: float, q) -> None:
        self._add(self._state, stamp, q)

    def estimate(self):
        if len(self._cmd) < self.min_samples or len(self._state) < self.min_samples:
            return None
        tc = np.fromiter((s for s, _ in self._cmd), float, len(self._cmd))
        ts = np.fromiter((s for s, _ in self._state), float, len(self._state))
        hi = min(tc[-1], ts[-1])
        lo = max(tc[0], ts[0], hi - self.window)
        if hi - lo < 4 * self.max_lag / 3:
            return None
        grid = np.arange(lo, hi, self.dt)
        C = resample(tc, np.stack([q for _, q in self._cmd]), grid)
        S = resample(ts, np.stack([q for _, q in self._state]), grid)
        if C.std(axis=0).max() < self.min_motion:
            return None
        lag, corr = estimate_lag(C, S, self.dt, self.max_lag, min_std=0.1 * self.min_motion)
        return None if not np.isfinite(lag) else (lag, corr)


class StageLatency:
    """Latencies (s) of one stage over the last ``maxlen`` samples: ``add(seconds)``,
    ``summary()`` -> (median, p90, count) or None when empty."""

    def __init__(self, maxlen: int = 300):
        self._v = deque(maxlen=int(maxlen))

    def add(self, seconds: float) -> None:
        if np.isfinite(seconds):
            self._v.append(float(seconds))

    def summary(self):
        if not self._v:
            return None
        a = np.fromiter(self._v, float, len(self._v))
        return float(np.median(a)), float(np.percentile(a, 90)), len(a)


def lookahead_from_budget(command_latency: float | None, tracking_lag: float | None,
                          max_lookahead: float = 1.0) -> float:
    """``lookahead:=auto``: the delay from the sensor stamp to the robot's measured motion
    (sensor -> command latency plus the robot's tracking lag; a part not measured yet counts
    0), clipped to [0, max_lookahead] s."""
    total = sum(v for v in (command_latency, tracking_lag) if v is not None and np.isfinite(v))
    return float(np.clip(total, 0.0, max_lookahead))
