"""Importers of real two-person recordings into :class:`PairRecording` objects (plain Python, no rclpy).

Every importer returns a list of trials, one per repetition of the interaction, each with both
people's 3-D joint positions resampled onto one uniform grid at the model rate (10 Hz default):

    from interaction_learning.importers import nuisi, kth, interchange
    trials = nuisi.load_v1("../shared/mocap/nuisi/v1", rate=10.0)      # all four interactions
    trials += nuisi.load_v2("../shared/mocap/nuisi/v2")                # the rocket fist bump
    trials = kth.load("../shared/mocap/kth_handover/handover_sample")  # giver -> taker
    trials = interchange.load("pair.npz")                             # the interchange file

Roles: ``partner`` is the observed person (the one the robot answers, the leader who initiates),
``controlled`` the person whose part the robot plays (the follower).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["PairRecording", "RecordingError", "resample_frames", "fill_missing", "level_frame",
           "segment_repetitions", "detect_active"]


class RecordingError(ValueError):
    """A recording that cannot be imported; the message names the file and the problem."""


@dataclass
class PairRecording:
    """One repetition of a two-person interaction at the model rate.

    ``partner`` (T, J, 3) and ``controlled`` (T, K, 3): metres, z up. When ``shared_frame`` is
    True both are in one world frame; when False (NuiSI) each person is in their own levelled
    sensor frame and only each person's own body motion is meaningful."""
    partner: np.ndarray
    controlled: np.ndarray
    partner_joints: tuple
    controlled_joints: tuple
    behavior: str
    group: str
    active: tuple                 # [start, stop) frames of the interaction itself
    times: np.ndarray             # (T,) s, uniform at ``rate`` (source clock)
    rate: float
    shared_frame: bool = True
    source: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(len(self.times))

    def features(self):
        """(A, B) = (controlled, partner) position features (T, K*3), (T, J*3) in each
        person's body frame (:mod:`interaction_learning.features`)."""
        from ..features import position_features
        A, _ = position_features(self.controlled, self.controlled_joints,
                                 self.partner if self.shared_frame else None)
        B, _ = position_features(self.partner, self.partner_joints,
                                 self.controlled if self.shared_frame else None)
        return A, B


def fill_missing(positions: np.ndarray, times: np.ndarray, missing: np.ndarray,
                 fallback: dict | None = None, max_missing: float = 0.5):
    """Replace missing joints ((T, J) bool mask) by linear interpolation in time; a joint missing
    in more than ``max_missing`` of the frames is replaced by its ``fallback`` joint (e.g. a
    hand by its elbow). Returns (positions, {joint index: 'interpolated' | 'fallback k'})."""
    p = np.array(positions, dtype=np.float64)
    notes = {}
    for j in range(p.shape[1]):
        m = missing[:, j]
        if not m.any():
            continue
        if m.mean() > max_missing or m.all():
            k = (fallback or {}).get(j)
            if k is None:
                raise RecordingError(f"joint {j} is untracked in {m.mean():.0%} of the frames and "
                                   f"has no fallback joint")
            p[:, j] = p[:, k]
            notes[j] = f"fallback {k}"
            continue
        good = ~m
        for d in range(3):
            p[m, j, d] = np.interp(times[m], times[good], p[good, j, d])
        notes[j] = "interpolated"
    return p, notes


def resample_frames(values: np.ndarray, times: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of (N, ...) ``values`` (positions (N, J, 3), angles (N, D)) stamped
    ``times`` (s, strictly increasing) onto ``grid`` (M,); held constant outside, as np.interp."""
    times = np.asarray(times, dtype=np.float64)
    if np.any(np.diff(times) <= 0):
        raise RecordingError("frame times must increase strictly")
    flat = np.asarray(values, dtype=np.float64).reshape(len(times), -1)
    out = np.empty((len(grid), flat.shape[1]))
    for d in range(flat.shape[1]):        # offline, once per recording: np.interp per column
        out[:, d] = np.interp(grid, times, flat[:, d])
    return out.reshape((len(grid),) + np.shape(values)[1:])


def level_frame(positions: np.ndarray, up_from: int, up_to: int, left: int, right: int,
                forward=(0.0, 0.0, -1.0)) -> np.ndarray:
    """Rotation (3, 3) (rows = new x, y, z in sensor coordinates) from a depth sensor's frame
    to a z-up frame: z = the median unit spine direction ``up_from`` -> ``up_to`` over the
    recording (people stand upright on average, which absorbs the sensor's tilt), x = the
    sensor's ``forward`` (towards the sensor, i.e. the front of a person facing it) made
    horizontal, y = z x x. If the sensor frame is mirrored (the person's left shoulder then
    lands at -y) y is flipped, so left/right labels and geometry agree."""
    spine = positions[:, up_to] - positions[:, up_from]
    spine /= np.linalg.norm(spine, axis=1, keepdims=True)
    z = np.median(spine, axis=0)
    z /= np.linalg.norm(z)
    f = np.asarray(forward, dtype=np.float64)
    x = f - z * (f @ z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    side = np.median((positions[:, left] - positions[:, right]) @ y)
    if side < 0:
        R[1] = -R[1]  # mirrored sensor frame (left-handed): flip y
    return R


def _runs(mask):
    """[start, stop) of the True runs of a 1-D bool array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def detect_active(signal: np.ndarray, rate: float, high=0.5, low=0.2, min_s=0.5, merge_s=0.6,
                  level=None):
    """Active windows [start, stop) of a 1-D activity signal (e.g. the active hand's height):
    runs above ``high`` of the rest-to-peak range (rest = 10th, peak = 90th percentile, or
    ``level`` = (rest, peak)), runs closer than ``merge_s`` merged, shorter than ``min_s``
    dropped, each widened to where the signal leaves ``low`` of the range (the onset)."""
    s = np.asarray(signal, dtype=np.float64)
    rest, peak = level if level is not None else np.percentile(s, [10, 90])
    span = max(peak - rest, 1e-9)
    runs = _runs(s > rest + high * span)
    merged = []
    for a, b in runs:
        if merged and a - merged[-1][1] < merge_s * rate:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    out = []
    lo = rest + low * span
    for a, b in merged:
        if b - a < min_s * rate:
            continue
        while a > 0 and s[a - 1] > lo:
            a -= 1
        while b < len(s) and s[b] > lo:
            b += 1
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], b)
        else:
            out.append((int(a), int(b)))
    return out


def segment_repetitions(active_windows, n_frames: int, rate: float, margin_s: float = 1.5):
    """PairRecording ranges around active windows: each trial extends from the previous window's end
    (or the midpoint of the gap) to the next window's start, at most ``margin_s`` before and
    after its window. Returns [(start, stop, (active_start, active_stop)) relative to start]."""
    margin = int(round(margin_s * rate))
    out = []
    for k, (a, b) in enumerate(active_windows):
        prev_end = active_windows[k - 1][1] if k > 0 else 0
        next_start = active_windows[k + 1][0] if k + 1 < len(active_windows) else n_frames
        start = max(a - margin, (prev_end + a + 1) // 2 if k > 0 else 0)
        stop = min(b + margin, (b + next_start) // 2 if k + 1 < len(active_windows) else n_frames)
        out.append((int(start), int(stop), (int(a - start), int(b - start))))
    return out
