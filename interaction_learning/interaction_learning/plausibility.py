"""Plausibility limits on skeleton values: finite numbers can still be absurd (degrees sent as
radians, 1e15, 1e300), and one absurd frame must never reach a model. One source for the
defaults used by ingestion, inference, bag reading and training; each is a parameter there.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["MAX_ABS_ANGLE", "MAX_ABS_POSITION", "ImplausibleValue", "check_plausible", "limit_for"]

# Canonical joint angles [rad]: trackers give [-pi, pi] or [0, 2 pi]; unwrapped streams drift by
# whole turns while a person turns around, so allow two turns before calling a value absurd.
# Any limb angle in degrees (a bent elbow is ~90) is beyond it.
MAX_ABS_ANGLE = 4.0 * math.pi
# Joint positions in a person's body frame [m] (the ``positions`` features): a body spans ~2 m.
MAX_ABS_POSITION = 5.0


class ImplausibleValue(ValueError):
    """A finite value beyond its plausibility limit; the message names the field."""

    def __init__(self, message: str, index: int):
        super().__init__(message)
        self.index = index


def limit_for(features: str, max_abs_angle: float = MAX_ABS_ANGLE,
              max_abs_position: float = MAX_ABS_POSITION) -> tuple[float, str]:
    """(limit, unit) for a feature kind ('angles' or 'positions')."""
    if features == "positions":
        return float(max_abs_position), "m"
    return float(max_abs_angle), "rad"


def check_plausible(values: np.ndarray, names, limit: float, unit: str = "rad",
                    what: str = "angle", param: str = "max_abs_angle") -> None:
    """Raise :class:`ImplausibleValue` naming the first field whose magnitude exceeds ``limit``
    (``limit`` <= 0 or inf disables the check). ``values`` must already be finite."""
    if not (limit > 0 and math.isfinite(limit)):
        return
    v = np.abs(values)
    if v.size and v.max() > limit:
        i = int(np.argmax(v > limit))
        name = names[i] if names is not None and i < len(names) else f"#{i}"
        hint = " (degrees sent as radians?)" if unit == "rad" and v[i] <= 400.0 else ""
        raise ImplausibleValue(f"{what} of {name!r} is {values[i]:.6g} {unit}, beyond the "
                               f"plausibility limit {limit:g} {unit} ({param}){hint}", i)
