"""Skeleton-stream ingestion without ROS: validate Kinect-style frames, map them onto the
canonical joint angles, keep them continuous, and resample them onto the model's rate.

The ROS node (``nodes/skeleton_ingest.py``) is a thin adapter around :class:`SkeletonIngestor`.
Training goes through the same resampling code (:class:`RateGrid`, via
:func:`align_streams`), so a bag gives the same model frames offline and online.
"""
from __future__ import annotations

import math

import numpy as np

from interaction_ros.stamps import ns_to_seconds, seconds_to_ns
from .contract import ANGLE_UNITS, ContractError, MODEL_RATE_HZ, NameIndex
from . import skeleton as sk
from .plausibility import MAX_ABS_ANGLE, ImplausibleValue, check_plausible

__all__ = ["FrameRejected", "SkeletonIngestor", "SourceFollower", "REJECT_REASONS", "rate_from_model",
           "RateGrid", "resample_stream", "align_streams"]

_TOL_NS = 1000  # 1 us: recorded stamps are rounded to whole nanoseconds


class RateGrid:
    """Linear resampling of a stamped stream onto a uniform grid at ``rate`` Hz, online, one
    frame at a time (the one resampling code: skeleton_ingest and training both use it).

    ``push(stamp_ns, values)`` returns [(grid stamp ns, values)] for the grid points up to this
    frame (interpolated between the previous frame and this one). The grid starts at the first
    frame's stamp, or at the first point of ``origin_ns + k period`` at or after it; a grid
    point that meets an input stamp (within 1 us) gives that frame exactly, stamped as the
    input, so with rates that divide (30 -> 10 Hz) output stamps are input stamps. A stamp gap
    above ``max_gap`` s starts a new grid at the new frame, so a stream that resumes never
    floods the output with invented frames."""

    def __init__(self, rate: float, max_gap: float = math.inf, origin_ns: int | None = None):
        self.period_ns = seconds_to_ns(1.0 / float(rate))
        self.max_gap_ns = math.inf if math.isinf(max_gap) else seconds_to_ns(max_gap)
        self.origin_ns = origin_ns
        self.reset()

    def reset(self) -> None:
        self.last_stamp = self.last_values = self.next_grid = None

    def _first_grid(self, stamp_ns: int) -> int:
        if self.origin_ns is None:
            return stamp_ns
        k = max(0, -(-(stamp_ns - _TOL_NS - self.origin_ns) // self.period_ns))
        return self.origin_ns + k * self.period_ns

    def push(self, stamp_ns: int, values: np.ndarray) -> list:
        if self.last_stamp is not None and stamp_ns - self.last_stamp > self.max_gap_ns:
            self.reset()
        if self.next_grid is None:
            self.next_grid = self._first_grid(stamp_ns)
        t0, v0 = self.last_stamp, self.last_values
        out = []
        while self.next_grid <= stamp_ns + _TOL_NS:
            g = self.next_grid
            if t0 is None or abs(g - stamp_ns) <= _TOL_NS:
                out.append((stamp_ns, values.copy()))
            else:
                w = (g - t0) / (stamp_ns - t0)
                out.append((g, v0 + w * (values - v0)))
            self.next_grid = g + self.period_ns
        self.last_stamp, self.last_values = stamp_ns, values
        return out


def resample_stream(stamps_ns, values, rate: float, origin_ns: int | None = None):
    """A whole recorded stream through :class:`RateGrid` (no gap limit: a recorded trial is
    interpolated across tracking gaps): (grid stamps ns (N,) int64, values (N, D))."""
    r = RateGrid(rate, origin_ns=origin_ns)
    values = np.asarray(values, dtype=np.float64)
    out = [o for t, v in zip(np.asarray(stamps_ns, dtype=np.int64).tolist(), values) for o in r.push(t, v)]
    if not out:
        return np.zeros(0, dtype=np.int64), np.zeros((0, values.shape[1]))
    return np.array([t for t, _ in out], dtype=np.int64), np.stack([v for _, v in out])


def align_streams(stamps_a, A, stamps_b, B, rate: float):
    """Two recorded streams on the grid the online ingestion would make for the partner: the
    grid starts at the partner's (B's) first frame; both are resampled onto it with the same
    code as :class:`SkeletonIngestor` and kept where both exist. Returns (grid stamps ns (N,),
    A (N, Da), B (N, Db))."""
    stamps_b = np.asarray(stamps_b, dtype=np.int64)
    origin = int(stamps_b[0])
    tb, Bg = resample_stream(stamps_b, B, rate, origin)
    ta, Ag = resample_stream(stamps_a, A, rate, origin)
    period = seconds_to_ns(1.0 / float(rate))
    kb = np.rint((tb - origin) / period).astype(np.int64)
    ka = np.rint((ta - origin) / period).astype(np.int64)
    common, ib, ia = np.intersect1d(kb, ka, assume_unique=True, return_indices=True)
    return tb[ib], Ag[ia], Bg[ib]

REJECT_REASONS = ("size", "length_mismatch", "non_finite", "implausible", "joints", "stamp_order",
                  "stamp_future", "untracked", "transform")


# A stamp lead that jumps by more than this over the previous frame's is an outlier stamp.
_OUTLIER_LEAD_NS = 100_000_000


class FrameRejected(ValueError):
    """A bad frame; ``reason`` is one of REJECT_REASONS, the message says what was wrong."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


class SkeletonIngestor:
    """Frames in (names, values, stamp), canonical frames at ``rate`` Hz out.

    Parameters: ``rate`` model rate [Hz]; ``unit`` 'rad' or 'deg' of the incoming values;
    ``max_future`` [s] how far ahead of ``now`` a stamp may be; ``max_values`` the largest
    frame accepted (absurd sizes are rejected before any work); ``max_gap`` [s] the longest
    stamp gap bridged by interpolation (a longer one starts a new grid at the new frame, so a
    stream that resumes never floods the output with invented frames); ``max_abs_angle`` [rad]
    the plausibility limit of an incoming angle (after the unit conversion; 0 disables): a
    finite but absurd value (degrees sent as radians, 1e15) rejects the frame.

    ``push(names, values, stamp_ns, now_ns)`` (integer nanoseconds: float seconds at epoch
    scale have only ~0.2 us resolution) returns a list of (grid stamp ns, angles (54,)) outputs
    (usually 0 or 1 at 30 Hz in, 10 Hz out), or raises :class:`FrameRejected`. The grid starts
    at the first good frame's stamp, so with rates that divide (30 -> 10 Hz) output stamps are
    input stamps. ``reset()`` after tracking loss starts a new grid.
    """

    def __init__(self, rate: float = MODEL_RATE_HZ, unit: str = "rad", max_future: float = 1.0,
                 max_values: int = 1000, max_gap: float = 0.5,
                 max_abs_angle: float = MAX_ABS_ANGLE):
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
        if unit not in ANGLE_UNITS:
            raise ValueError(f"unit must be one of {list(ANGLE_UNITS)}, got {unit!r}")
        self.rate = float(rate)
        self.period_ns = seconds_to_ns(1.0 / self.rate)
        self.scale = ANGLE_UNITS[unit]
        self.max_future_ns = seconds_to_ns(max_future)
        self.max_values = int(max_values)
        self._name_index = NameIndex(what="skeleton frame", resolve=sk.mapping_for_names)
        self._grid = RateGrid(self.rate, max_gap)
        if not max_abs_angle >= 0:
            raise ValueError(f"max_abs_angle must be >= 0 rad (0: no limit), got {max_abs_angle!r}")
        self.max_abs_angle = float(max_abs_angle)
        self.reset()

    def reset(self) -> None:
        self._last_stamp = None
        self._last_angles = None
        self._grid.reset()
        self._leads = (None, None)     # stamp - arrival [ns] of the last two accepted frames

    def _last_was_a_future_outlier(self, stamp_ns, now_ns) -> bool:
        """A frame stamped ahead of the stream (say 1 s in the future, within max_future) must
        not make every later frame 'out of order' until the clock catches up. It shows as a jump
        of the stamp's lead over the arrival time that the next frame undoes: then the previous
        frame was the outlier. (A late, stale frame instead has a lead below the stream's.)"""
        before, last = self._leads
        if now_ns is None or before is None or last is None:
            return False
        lead = stamp_ns - now_ns
        return last - before > _OUTLIER_LEAD_NS and abs(lead - before) <= _OUTLIER_LEAD_NS

    def _map(self, names):
        try:
            return self._name_index.index(names)
        except ValueError as exc:
            raise FrameRejected("joints", str(exc)) from None

    def push(self, names, values, stamp_ns: int, now_ns: int | None = None):
        n = len(names)
        if n > self.max_values or len(values) > self.max_values:
            raise FrameRejected("size", f"{max(n, len(values))} values (limit {self.max_values})")
        if len(values) != n:
            raise FrameRejected("length_mismatch", f"{n} names but {len(values)} positions")
        v = np.asarray(values, dtype=np.float64)
        if not np.all(np.isfinite(v)):
            bad = int(np.flatnonzero(~np.isfinite(v))[0])
            raise FrameRejected("non_finite", f"position of {names[bad]!r} is {v[bad]}")
        try:
            check_plausible(v * self.scale, names, self.max_abs_angle, "rad", "position")
        except ImplausibleValue as exc:
            raise FrameRejected("implausible", str(exc)) from None
        idx = self._map(names)
        if now_ns is not None and stamp_ns > now_ns + self.max_future_ns:
            raise FrameRejected("stamp_future", f"stamp is {ns_to_seconds(stamp_ns - now_ns):.3f} s "
                                                "in the future")
        if self._last_stamp is not None and stamp_ns <= self._last_stamp:
            if not self._last_was_a_future_outlier(stamp_ns, now_ns):
                raise FrameRejected("stamp_order", f"stamp {ns_to_seconds(stamp_ns):.6f} s is not after "
                                                   f"the previous {ns_to_seconds(self._last_stamp):.6f} s")
            self.reset()       # the stream goes on from this frame; the outlier is forgotten
        angles = v[idx] * self.scale
        if self._last_angles is None:
            angles = sk.continuous_angles(angles[None])[0]
        else:
            # Continuity with the previous frame: no 2 pi jumps.
            angles = angles - 2 * np.pi * np.round((angles - self._last_angles) / (2 * np.pi))
        self._last_stamp, self._last_angles = stamp_ns, angles
        if now_ns is not None:
            self._leads = (self._leads[1], stamp_ns - now_ns)
        return self._grid.push(stamp_ns, angles)


class SourceFollower:
    """Which of several sensors publishing on one skeleton topic the ingest follows.

    Two sensors (two publishers) on one topic would interleave two people's or two viewpoints'
    frames. The source of a frame is its ``header.frame_id`` (each sensor driver stamps its own
    frame; rclpy's message info carries no publisher id). The first source seen is followed;
    frames of any other are ignored until the followed one has been silent for ``max_gap_ns``,
    then the next source that sends a frame is followed. Times are the caller's clock (ns).

    :meth:`accept` returns ``(accepted, event)``: event ``"following"`` (first source, or a
    switch after the followed one fell silent), ``"ignoring"`` (a source seen for the first
    time while another is followed) or None.
    """

    def __init__(self, max_gap_ns: int):
        self.max_gap_ns = int(max_gap_ns)
        self.following = None
        self.ignored = set()
        self._last = None

    def accept(self, source: str, now_ns: int):
        if self.following is None or (source != self.following and self._last is not None
                                      and now_ns - self._last > self.max_gap_ns):
            self.ignored.discard(source)
            if self.following is not None:
                self.ignored.add(self.following)
            self.following, self._last = source, now_ns
            return True, "following"
        if source == self.following:
            self._last = now_ns
            return True, None
        if source in self.ignored:
            return False, None
        self.ignored.add(source)
        return False, "ignoring"


def rate_from_model(model_path=None, rate=None, features: str = "angles") -> float:
    """The ingestion rate: the model file's ``sample_rate`` (the contract between training and
    run time), else ``rate``, else the default model rate. A model whose partner joint set is
    not what this ingestion produces (``features`` "angles": the canonical angles; "positions":
    a position model, whose joints the position ingestor checks), or a ``rate`` that disagrees
    with the model's, is a :class:`~interaction_learning.contract.ContractError` naming both."""
    if not model_path:
        return float(rate) if rate else MODEL_RATE_HZ
    from .model_io import read_metadata
    meta = read_metadata(model_path)
    model_rate = float(meta["sample_rate"])
    if features == "positions":
        if meta.get("features", "angles") != "positions":
            raise ContractError(f"{model_path}: the model expects the partner as "
                                   f"{meta.get('features', 'angles')}, but this ingestion "
                                   f"produces positions")
    elif meta.get("features", "angles") != "angles" or list(meta["joint_names_b"]) != list(sk.ANGLE_NAMES):
        raise ContractError(
            f"{model_path}: the model expects the partner as {meta.get('features')} of "
            f"{len(meta['joint_names_b'])} joints (first: {meta['joint_names_b'][:3]}), but this "
            f"ingestion produces the {len(sk.ANGLE_NAMES)} canonical angles")
    if rate and abs(float(rate) - model_rate) > 1e-9 * model_rate:
        raise ContractError(f"rate {rate:g} Hz disagrees with the model {model_path}, trained at "
                               f"{model_rate:g} Hz (leave rate at 0 to take the model's)")
    return model_rate
