"""Skeleton-stream ingestion without ROS: validate Kinect-style frames, map them onto the
canonical joint angles, keep them continuous, and resample them onto the model's rate.

The ROS node (``nodes/skeleton_ingest.py``) is a thin adapter around :class:`SkeletonIngestor`.
"""
from __future__ import annotations

import math

import numpy as np

from . import contract as rt
from . import skeleton as sk

__all__ = ["FrameRejected", "SkeletonIngestor", "REJECT_REASONS", "rate_from_model"]

REJECT_REASONS = ("size", "length_mismatch", "non_finite", "joints", "stamp_order", "stamp_future")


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
    stream that resumes never floods the output with invented frames).

    ``push(names, values, stamp_ns, now_ns)`` (integer nanoseconds: float seconds at epoch
    scale have only ~0.2 us resolution) returns a list of (grid stamp ns, angles (54,)) outputs
    (usually 0 or 1 at 30 Hz in, 10 Hz out), or raises :class:`FrameRejected`. The grid starts
    at the first good frame's stamp, so with rates that divide (30 -> 10 Hz) output stamps are
    input stamps. ``reset()`` after tracking loss starts a new grid.
    """

    def __init__(self, rate: float = rt.MODEL_RATE_HZ, unit: str = "rad", max_future: float = 1.0,
                 max_values: int = 1000, max_gap: float = 0.5):
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
        if unit not in rt.ANGLE_UNITS:
            raise ValueError(f"unit must be one of {list(rt.ANGLE_UNITS)}, got {unit!r}")
        self.rate = float(rate)
        self.period_ns = rt.seconds_to_ns(1.0 / self.rate)
        self.scale = rt.ANGLE_UNITS[unit]
        self.max_future_ns = rt.seconds_to_ns(max_future)
        self.max_values = int(max_values)
        self.max_gap_ns = rt.seconds_to_ns(max_gap)
        self._name_index = rt.NameIndex(what="skeleton frame", resolve=sk.mapping_for_names)
        self.reset()

    def reset(self) -> None:
        self._last_stamp = None
        self._last_angles = None
        self._next_grid = None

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
        idx = self._map(names)
        if now_ns is not None and stamp_ns > now_ns + self.max_future_ns:
            raise FrameRejected("stamp_future", f"stamp is {rt.ns_to_seconds(stamp_ns - now_ns):.3f} s "
                                                "in the future")
        if self._last_stamp is not None and stamp_ns <= self._last_stamp:
            raise FrameRejected("stamp_order", f"stamp {rt.ns_to_seconds(stamp_ns):.6f} s is not after "
                                               f"the previous {rt.ns_to_seconds(self._last_stamp):.6f} s")
        angles = v[idx] * self.scale
        if self._last_angles is None:
            angles = sk.continuous_angles(angles[None])[0]
        else:
            # Continuity with the previous frame: no 2 pi jumps.
            angles = angles - 2 * np.pi * np.round((angles - self._last_angles) / (2 * np.pi))
        out = []
        if self._last_stamp is not None and stamp_ns - self._last_stamp > self.max_gap_ns:
            self._last_stamp = self._last_angles = self._next_grid = None
        if self._next_grid is None:
            self._next_grid = stamp_ns
        t0, a0 = self._last_stamp, self._last_angles
        tol = 1000  # 1 us: recorded stamps are rounded to whole nanoseconds
        while self._next_grid <= stamp_ns + tol:
            g = self._next_grid
            if t0 is None or abs(g - stamp_ns) <= tol:
                out.append((stamp_ns, angles.copy()))
            else:
                w = (g - t0) / (stamp_ns - t0)
                out.append((g, a0 + w * (angles - a0)))
            self._next_grid = g + self.period_ns
        self._last_stamp, self._last_angles = stamp_ns, angles
        return out


def rate_from_model(model_path=None, rate=None) -> float:
    """The ingestion rate: the model file's ``sample_rate`` (the contract between training and
    run time), else ``rate``, else the default model rate. A model whose partner joint set is
    not what this ingestion produces (the canonical angles), or a ``rate`` that disagrees with
    the model's, is a :class:`~interaction_learning.contract.ContractError` naming both."""
    if not model_path:
        return float(rate) if rate else rt.MODEL_RATE_HZ
    from .model_io import read_metadata
    meta = read_metadata(model_path)
    model_rate = float(meta["sample_rate"])
    if meta.get("features", "angles") != "angles" or list(meta["joint_names_b"]) != list(sk.ANGLE_NAMES):
        raise rt.ContractError(
            f"{model_path}: the model expects the partner as {meta.get('features')} of "
            f"{len(meta['joint_names_b'])} joints (first: {meta['joint_names_b'][:3]}), but this "
            f"ingestion produces the {len(sk.ANGLE_NAMES)} canonical angles")
    if rate and abs(float(rate) - model_rate) > 1e-9 * model_rate:
        raise rt.ContractError(f"rate {rate:g} Hz disagrees with the model {model_path}, trained at "
                               f"{model_rate:g} Hz (leave rate at 0 to take the model's)")
    return model_rate
