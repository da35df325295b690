"""Cut a continuous two-person session into repetitions (rest -> motion -> rest), without ROS.

A live teaching session is one long recording of two people repeating an interaction with a
short rest between repetitions. :class:`RepetitionSegmenter` finds the repetitions from how
much the two people move:

1. the motion signal (:func:`motion_signal`): per person, the mean speed of the arm joints
   relative to the person's torso (m/s; whole-body sway and walking drift do not count),
   median-filtered (tracking spikes) and averaged over ``smooth_s``, then averaged over the two
   people;
2. motion windows: runs above ``high`` of the signal's rest-to-peak range (rest = its 10th,
   peak its 90th percentile), widened to where it falls below ``low`` of the range (the onset
   and the return to rest), runs closer than ``merge_s`` joined (a pause inside a repetition);
3. lengths: a window shorter than ``min_length`` s is joined to the nearer neighbour when it
   is at most ``join_s`` away and the joined window stays within ``max_length``, else dropped
   (a fidget before the session or between repetitions); a window longer than
   ``max_length`` is split at its quietest frame;
4. each window is padded by ``pad_before`` / ``pad_after`` s of the surrounding rest (never
   past the midpoint of the gap to the next one), so a repetition starts and ends at rest.

The signal and the thresholds are vectorised numpy/scipy over the session's grid; only the
windows (a few per repetition) are visited one by one. The figures on real sessions are in
doc/teach.md (``python -m studies.teach_segmentation``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter, uniform_filter1d

__all__ = ["RepetitionSegmenter", "Repetition", "motion_signal", "ARM_JOINTS", "TORSO_JOINTS"]

# Joint names (NuiSI's, k4abt's, the importers') whose motion counts, and the body reference.
ARM_JOINTS = ("left_elbow", "left_hand", "right_elbow", "right_hand", "left_wrist",
              "right_wrist", "ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT", "ELBOW_RIGHT",
              "WRIST_RIGHT", "HAND_RIGHT", "LeftForeArm", "LeftHand", "RightForeArm", "RightHand")
TORSO_JOINTS = ("torso", "SPINE_CHEST", "waist", "PELVIS", "Spine", "Hips", "chest", "hip")


def _indices(names, wanted):
    pos = {n: i for i, n in enumerate(names)}
    return [pos[n] for n in wanted if n in pos]


def motion_signal(people, names, rate: float, smooth_s: float = 0.3) -> np.ndarray:
    """The two people's motion (T,) m/s: per person ``(T, J, 3)`` positions on one grid at
    ``rate`` Hz with joint ``names`` (one list for all, or one per person), the arm joints'
    mean speed relative to the torso (every joint relative to the joints' mean when the
    names are not known), smoothed, averaged over the people."""
    per = []
    for k, P in enumerate(people):
        P = np.asarray(P, dtype=np.float64)
        nm = names[k] if names and isinstance(names[0], (list, tuple)) else names
        arms, torso = _indices(nm, ARM_JOINTS), _indices(nm, TORSO_JOINTS)
        ref = P[:, torso[:1]] if torso else P.mean(axis=1, keepdims=True)
        rel = (P[:, arms] if arms else P) - ref
        v = np.linalg.norm(np.gradient(rel, axis=0), axis=2).mean(axis=1) * rate
        n = max(1, int(round(smooth_s * rate)))
        per.append(uniform_filter1d(median_filter(v, size=n | 1, mode="nearest"), n,
                                    mode="nearest"))
    return np.mean(per, axis=0)


@dataclass
class Repetition:
    """One repetition: [start, stop) frames of the session grid, and its length in s."""
    start: int
    stop: int
    rate: float

    @property
    def length(self) -> float:
        return (self.stop - self.start) / self.rate

    def seconds(self, t0: float = 0.0) -> tuple:
        return (t0 + self.start / self.rate, t0 + self.stop / self.rate)


def _runs(mask):
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


class RepetitionSegmenter:
    """Repetitions of a continuous two-person session (see the module docstring).

    Hyper-parameters (constructor; seconds unless noted): ``high``, ``low`` (fractions of the
    rest-to-peak range of the motion signal), ``smooth_s``, ``merge_s``, ``min_length``,
    ``max_length``, ``pad_before``, ``pad_after``, ``join_s``. ``fit(people, names, rate)`` sets
    ``signal_`` (T,), ``windows_`` (the motion windows before padding) and ``repetitions_``;
    ``fit_signal(signal, rate)`` does the same from a signal computed elsewhere; ``segment``
    returns the repetitions."""

    def __init__(self, high: float = 0.3, low: float = 0.2, smooth_s: float = 0.2,
                 merge_s: float = 1.0, min_length: float = 2.0, max_length: float = 8.0,
                 pad_before: float = -0.1, pad_after: float = 0.3, join_s: float = 1.0):
        self.high, self.low, self.smooth_s, self.merge_s = high, low, smooth_s, merge_s
        self.join_s = join_s
        self.min_length, self.max_length = min_length, max_length
        self.pad_before, self.pad_after = pad_before, pad_after

    def check(self):
        if not 0.0 <= self.low < self.high <= 1.0:
            raise ValueError(f"need 0 <= low < high <= 1, got low {self.low}, high {self.high}")
        if not 0.0 < self.min_length < self.max_length:
            raise ValueError(f"need 0 < min_length < max_length, got {self.min_length}, "
                             f"{self.max_length}")
        if self.smooth_s < 0 or self.merge_s < 0:
            raise ValueError("smooth_s and merge_s must be >= 0")

    def segment(self, people, names, rate: float) -> list:
        return self.fit(people, names, rate).repetitions_

    def fit(self, people, names, rate: float):
        self.check()
        return self.fit_signal(motion_signal(people, names, rate, self.smooth_s), rate)

    def fit_signal(self, signal, rate: float):
        """Steps 2-4 on a motion signal (T,) already computed at ``rate`` Hz (any signal that
        is low at rest and high in motion; ``smooth_s`` is not applied to it)."""
        self.check()
        s = np.asarray(signal, dtype=np.float64)
        self.signal_ = s
        T = len(s)
        rest, peak = np.percentile(s, [10, 90]) if T else (0.0, 0.0)
        span = max(peak - rest, 1e-9)
        a, b = _runs(s > rest + self.high * span)
        # join runs closer than merge_s
        if len(a):
            keep = np.concatenate([[True], a[1:] - b[:-1] >= self.merge_s * rate])
            a, b = a[keep], np.concatenate([b[:-1][keep[1:]], b[-1:]])
        # widen each run to where the signal falls below `low` (vectorised: the nearest quiet
        # frame before / after it)
        quiet = np.flatnonzero(s <= rest + self.low * span)
        if len(a):
            i = np.searchsorted(quiet, a) - 1
            a = np.where(i >= 0, quiet[np.maximum(i, 0)] + 1, 0)
            j = np.searchsorted(quiet, b)
            b = np.where(j < len(quiet), quiet[np.minimum(j, len(quiet) - 1)], T)
        wins = []
        for lo, hi in zip(a.tolist(), b.tolist()):
            if wins and lo <= wins[-1][1]:
                wins[-1][1] = max(wins[-1][1], hi)
            else:
                wins.append([lo, hi])
        wins = self._lengths(wins, s, rate)
        self.windows_ = [tuple(w) for w in wins]
        self.repetitions_ = self._pad(wins, T, rate)
        return self

    def _lengths(self, wins, s, rate):
        """Join short windows to a neighbour (within max_length), split long ones."""
        lo_n, hi_n = self.min_length * rate, self.max_length * rate
        while True:
            short = [k for k, (x, y) in enumerate(wins) if y - x < lo_n]
            if not short:
                break
            k = short[0]
            options = []
            for m in (k - 1, k + 1):
                if 0 <= m < len(wins):
                    x, y = min(wins[k][0], wins[m][0]), max(wins[k][1], wins[m][1])
                    gap = wins[max(k, m)][0] - wins[min(k, m)][1]
                    if y - x <= hi_n and gap <= self.join_s * rate:
                        options.append((gap, m, x, y))
            if options:
                _, m, x, y = min(options)
                wins[min(k, m)] = [x, y]
                del wins[max(k, m)]
            else:
                del wins[k]
        out = []
        stack = list(wins)
        while stack:
            x, y = stack.pop(0)
            if y - x <= hi_n:
                out.append([x, y])
                continue
            inner = slice(x + int(lo_n), y - int(lo_n))     # both parts at least min_length
            if inner.stop <= inner.start:
                out.append([x, y])
                continue
            c = inner.start + int(np.argmin(s[inner]))
            stack[:0] = [[x, c], [c, y]]
        return out

    def _pad(self, wins, T, rate):
        reps = []
        before, after = int(round(self.pad_before * rate)), int(round(self.pad_after * rate))
        for k, (x, y) in enumerate(wins):
            lo = 0 if k == 0 else (wins[k - 1][1] + x + 1) // 2
            hi = T if k + 1 == len(wins) else (y + wins[k + 1][0]) // 2
            x2, y2 = max(x - before, lo), min(y + after, hi)
            if y2 > x2:
                reps.append(Repetition(int(x2), int(y2), float(rate)))
        return reps
