"""The interchange ``.npz`` of a two-person recording (documented in doc/data_formats.md).

Arrays (``np.load(..., allow_pickle=False)``; no object arrays):

* ``t`` (T,) float, seconds, strictly increasing (any rate, regular or not);
* ``partner_positions`` (T, J, 3) and ``controlled_positions`` (T, K, 3) float, metres, in one
  world frame with z up (the partner is observed, the controlled person's part is the robot's);
* ``partner_joints`` (J,) and ``controlled_joints`` (K,) str, unique names;
* ``behavior`` 0-d str;
* optional ``group`` 0-d str (e.g. the pair, for leave-one-group-out);
* optional ``active`` (2,) int: [start, stop) frames (of ``t``) of the interaction itself;
* optional ``shared_frame`` 0-d bool (default True): False when each person is in their own
  frame (NuiSI), so the position features use each body's forward direction.

A bad file raises :class:`InterchangeError` with one line naming the file and the array.
"""
from __future__ import annotations

import os
import zipfile

import numpy as np

from . import RecordingError, PairRecording, resample_frames

__all__ = ["InterchangeError", "REQUIRED", "OPTIONAL", "read", "load", "save"]

REQUIRED = ("t", "partner_positions", "controlled_positions", "partner_joints",
            "controlled_joints", "behavior")
OPTIONAL = ("group", "active", "shared_frame")


class InterchangeError(RecordingError):
    """A malformed interchange file; the message names the file and the array."""


def _str_array(path, name, a, ndim):
    if a.dtype.kind not in "US":
        raise InterchangeError(f"{path}: array {name!r} must be str, got dtype {a.dtype}")
    if a.ndim != ndim:
        raise InterchangeError(f"{path}: array {name!r} must be {'0-d' if ndim == 0 else '1-d'}, "
                               f"got shape {a.shape}")
    return a.astype(str)


def read(path) -> dict:
    """The validated arrays of an interchange file (see the module docstring)."""
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as d:
            files = set(d.files)
            missing = [n for n in REQUIRED if n not in files]
            if missing:
                raise InterchangeError(f"{path}: array {missing[0]!r} is missing "
                                       f"(required: {', '.join(REQUIRED)})")
            arrays = {}
            for n in REQUIRED + OPTIONAL:
                if n in files:
                    try:
                        arrays[n] = d[n]
                    except ValueError as exc:  # object arrays need pickle: refused
                        raise InterchangeError(f"{path}: array {n!r} cannot be read without "
                                               f"pickle ({exc})") from None
    except InterchangeError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InterchangeError(f"{path}: not a readable .npz file ({exc})") from None
    t = arrays["t"]
    if t.ndim != 1 or t.dtype.kind not in "fiu" or len(t) < 2:
        raise InterchangeError(f"{path}: array 't' must be (T,) numbers with T >= 2, got "
                               f"shape {t.shape} dtype {t.dtype}")
    t = t.astype(np.float64)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InterchangeError(f"{path}: array 't' must be finite and strictly increasing")
    out = {"t": t}
    for who in ("partner", "controlled"):
        names = _str_array(path, f"{who}_joints", arrays[f"{who}_joints"], 1)
        if len(set(names.tolist())) != len(names) or len(names) == 0:
            raise InterchangeError(f"{path}: array '{who}_joints' must hold unique names")
        p = arrays[f"{who}_positions"]
        if p.dtype.kind not in "fiu" or p.ndim != 3 or p.shape != (len(t), len(names), 3):
            raise InterchangeError(f"{path}: array '{who}_positions' must be ({len(t)}, "
                                   f"{len(names)}, 3) numbers, got shape {p.shape} dtype {p.dtype}")
        p = p.astype(np.float64)
        if not np.all(np.isfinite(p)):
            raise InterchangeError(f"{path}: array '{who}_positions' has NaN or inf")
        out[f"{who}_positions"], out[f"{who}_joints"] = p, tuple(names.tolist())
    out["behavior"] = str(_str_array(path, "behavior", arrays["behavior"], 0))
    if not out["behavior"]:
        raise InterchangeError(f"{path}: array 'behavior' is empty")
    if "group" in arrays:
        out["group"] = str(_str_array(path, "group", arrays["group"], 0))
    if "active" in arrays:
        a = arrays["active"]
        if a.shape != (2,) or a.dtype.kind not in "iu" or not 0 <= a[0] < a[1] <= len(t):
            raise InterchangeError(f"{path}: array 'active' must be int (2,) [start, stop) with "
                                   f"0 <= start < stop <= {len(t)}, got {a.tolist()}")
        out["active"] = (int(a[0]), int(a[1]))
    if "shared_frame" in arrays:
        s = arrays["shared_frame"]
        if s.shape != () or s.dtype.kind != "b":
            raise InterchangeError(f"{path}: array 'shared_frame' must be a 0-d bool")
        out["shared_frame"] = bool(s)
    return out


def load(path, rate: float = 10.0, behavior: str | None = None, group: str | None = None):
    """An interchange file as one trial (a list of one) resampled to ``rate`` Hz; ``behavior``
    and ``group`` override the file's."""
    a = read(path)
    t = a["t"]
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate + 1e-9)) + 1) / rate
    if len(grid) < 2:
        raise InterchangeError(f"{path}: array 't' spans {t[-1] - t[0]:.3f} s, under 2 frames "
                               f"at {rate:g} Hz")
    P = resample_frames(a["partner_positions"], t, grid)
    C = resample_frames(a["controlled_positions"], t, grid)
    if "active" in a:
        s, e = a["active"]
        act = (int(np.searchsorted(grid, t[s], side="left")),
               int(min(len(grid), np.searchsorted(grid, t[e - 1], side="right"))))
        act = (min(act[0], len(grid) - 1), max(act[1], act[0] + 1))
    else:
        act = (0, len(grid))
    name = os.path.splitext(os.path.basename(os.fspath(path)))[0]
    return [PairRecording(partner=P, controlled=C, partner_joints=a["partner_joints"],
                  controlled_joints=a["controlled_joints"], behavior=behavior or a["behavior"],
                  group=group or a.get("group", name), active=act, times=grid - grid[0],
                  rate=float(rate), shared_frame=a.get("shared_frame", True),
                  source={"format": "npz", "file": os.path.abspath(os.fspath(path))})]


def save(path, trial: PairRecording) -> str:
    """Write ``trial`` as an interchange file (atomically); returns the path."""
    path = os.fspath(path)
    tmp = path + ".partial.npz"
    np.savez_compressed(
        tmp, t=np.asarray(trial.times, np.float64),
        partner_positions=np.asarray(trial.partner, np.float64),
        controlled_positions=np.asarray(trial.controlled, np.float64),
        partner_joints=np.array(trial.partner_joints, dtype=str),
        controlled_joints=np.array(trial.controlled_joints, dtype=str),
        behavior=np.array(trial.behavior, dtype=str), group=np.array(trial.group, dtype=str),
        active=np.array(trial.active, dtype=np.int64),
        shared_frame=np.array(bool(trial.shared_frame)))
    os.replace(tmp, path)
    return path
