"""Delays measured from signals (no rclpy): how long one signal trails another, and the delay
budget of the pipeline.

* :func:`estimate_lag` - the lag of ``delayed`` behind ``reference`` (both (T, D) on one uniform
  grid): the peak of their correlation over the shifts (Pearson's over each shift's overlap,
  pooled over the dimensions), refined to a fraction of a sample by a parabola through its
  neighbours. One FFT per signal plus cumulative sums, vectorised over dimensions.
* :func:`resample` - irregularly stamped samples onto a uniform grid (linear interpolation, one
  vectorised gather).
* :class:`TrackingLag` - the robot's tracking lag online: the last ``window`` seconds of its
  commands and of its measured joint states (stamped), resampled at ``dt`` and
  cross-correlated; answers None until the window holds enough movement.
* :class:`StageLatency` - per-stage latency statistics (median, p90) over a sliding window.
* :func:`lookahead_s_from_budget` - ``lookahead:=auto``: the downstream delay (sensor stamp ->
  command, plus the robot's tracking lag), clipped to [0, max].
"""
from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["estimate_lag", "resample", "TrackingLag", "StageLatency", "lookahead_s_from_budget"]


def estimate_lag(reference, delayed, dt: float, max_lag: float | None = None,
                 min_std: float = 0.0):
    """(lag s, peak correlation in [-1, 1]) of ``delayed`` behind ``reference``: the shift L
    maximising the correlation of reference(t) with delayed(t + L); L > 0 means ``delayed``
    trails. Both (T,) or (T, D), the same uniform grid of step ``dt`` s. ``max_lag`` (s) bounds
    |L| (default: a third of the signal). Dimensions whose reference moves less than
    ``min_std`` (standard deviation) are left out. Returns (nan, nan) when nothing moves.

    The correlation at each shift is Pearson's over exactly the overlapping samples (their own
    means and variances, pooled over the dimensions: a dimension weighs by how much it moves),
    so a window that cuts a slow movement does not bias the peak; the products of every shift
    come from one FFT per signal, the overlap sums from cumulative sums."""
    r = np.asarray(reference, dtype=np.float64)
    y = np.asarray(delayed, dtype=np.float64)
    if r.ndim == 1:
        r, y = r[:, None], y[:, None]
    if r.shape != y.shape or r.ndim != 2:
        raise ValueError(f"reference {r.shape} and delayed {y.shape} must have the same (T, D) shape")
    T = r.shape[0]
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    if T < 4:
        return float("nan"), float("nan")
    keep = (r.std(axis=0) > min_std) & (y.std(axis=0) > 0)
    if not keep.any():
        return float("nan"), float("nan")
    r = r[:, keep] - r[:, keep].mean(axis=0)          # centring only for round-off
    y = y[:, keep] - y[:, keep].mean(axis=0)
    n = 1 << int(np.ceil(np.log2(2 * T)))
    cc = np.fft.irfft(np.sum(np.conj(np.fft.rfft(r, n, axis=0)) * np.fft.rfft(y, n, axis=0), axis=1), n)
    kmax = int(min(T - 4, T // 3 if max_lag is None else np.floor(max_lag / dt)))
    lags = np.arange(-kmax, kmax + 1)
    m = (T - np.abs(lags)).astype(np.float64)          # overlapping samples per shift
    # overlap of r: [max(0, -L), T - max(0, L)); of y: [max(0, L), T - max(0, -L))
    r0, r1 = np.maximum(0, -lags), T - np.maximum(0, lags)
    y0, y1 = np.maximum(0, lags), T - np.maximum(0, -lags)
    zero = np.zeros((1, r.shape[1]))
    cr, cy = np.vstack([zero, np.cumsum(r, axis=0)]), np.vstack([zero, np.cumsum(y, axis=0)])
    cr2 = np.concatenate([[0.0], np.cumsum(np.sum(r * r, axis=1))])
    cy2 = np.concatenate([[0.0], np.cumsum(np.sum(y * y, axis=1))])
    Sr, Sy = cr[r1] - cr[r0], cy[y1] - cy[y0]           # (K, D) overlap sums
    cov = cc[lags % n] - np.sum(Sr * Sy, axis=1) / m
    vr = (cr2[r1] - cr2[r0]) - np.sum(Sr * Sr, axis=1) / m
    vy = (cy2[y1] - cy2[y0]) - np.sum(Sy * Sy, axis=1) / m
    with np.errstate(invalid="ignore", divide="ignore"):
        c = cov / np.sqrt(np.maximum(vr, 0.0) * np.maximum(vy, 0.0))
    c = np.where(np.isfinite(c), c, -np.inf)
    i = int(np.argmax(c))
    if not np.isfinite(c[i]):
        return float("nan"), float("nan")
    frac = 0.0
    if 0 < i < len(c) - 1 and np.isfinite(c[i - 1]) and np.isfinite(c[i + 1]):
        a, b, d = c[i - 1], c[i], c[i + 1]            # parabola through the peak
        den = a - 2 * b + d
        frac = float(np.clip(0.5 * (a - d) / den, -0.5, 0.5)) if den < 0 else 0.0
    return float((lags[i] + frac) * dt), float(c[i])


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


def lookahead_s_from_budget(command_latency_s: float | None, tracking_lag_s: float | None,
                            max_lookahead_s: float = 1.0) -> float:
    """``lookahead:=auto``: the delay from the sensor stamp to the robot's measured motion
    (sensor -> command latency plus the robot's tracking lag; a part not measured yet counts
    0), clipped to [0, max_lookahead_s] s."""
    total = sum(v for v in (command_latency_s, tracking_lag_s) if v is not None and np.isfinite(v))
    return float(np.clip(total, 0.0, max_lookahead_s))
