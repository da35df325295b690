"""KTH multimodal handover data set (P. Khanna, M. Bjorkman, C. Smith, RO-MAN 2023; MIT).

One handover folder holds ``{giver,taker}_<segment>_pose_saved.csv`` (OptiTrack, 120 Hz,
frame-synchronous, columns ``x,y,z,q0,q1,q2,q3``, metres, one world frame with z up) and
``baton_pose_saved.csv``. The giver initiates: ``partner`` = giver (observed), ``controlled`` =
taker (the robot's part). Joint names are KTH's segment names (:data:`SEGMENTS`); the segment
origins are the joint positions. ``active`` is where the baton moves (its speed above 20 % of
its peak, widened to 10 %), or the whole recording without a baton file.
"""
from __future__ import annotations

import os

import numpy as np

from ..contract import MODEL_RATE_HZ
from . import RecordingError, PairRecording, detect_active, resample_frames

__all__ = ["SEGMENTS", "RATE", "read_pose_csv", "load"]

SEGMENTS = ("hip", "ab", "chest", "neck", "head", "LShoulder", "LUArm", "LFArm", "LHand",
            "RShoulder", "RUArm", "RFArm", "RHand")
RATE = 120.0


def read_pose_csv(path) -> np.ndarray:
    """(N, 7) x, y, z [m], q0..q3 of a KTH pose file; errors name the file and line."""
    try:
        with open(path) as f:
            header = f.readline().strip().split(",")
            if header[:3] != ["x", "y", "z"]:
                raise RecordingError(f"{path}:1: header {header} does not start with x,y,z")
            rows = []
            for lineno, line in enumerate(f, start=2):
                if not line.strip():
                    continue
                try:
                    rows.append([float(v) for v in line.split(",")])
                except ValueError:
                    raise RecordingError(f"{path}:{lineno}: a value is not a number") from None
                if len(rows[-1]) != len(header):
                    raise RecordingError(f"{path}:{lineno}: {len(rows[-1])} columns, expected "
                                         f"{len(header)}")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read ({exc})") from None
    a = np.array(rows, dtype=np.float64)
    if len(a) < 2 or not np.all(np.isfinite(a)):
        raise RecordingError(f"{path}: fewer than 2 rows, or NaN/inf values")
    return a


def load(folder, rate: float = MODEL_RATE_HZ, behavior: str = "handover", group: str | None = None,
         source_rate: float = RATE):
    """The handover in ``folder`` as one trial (list of one) at ``rate`` Hz."""
    folder = os.fspath(folder)
    people = {}
    for role in ("giver", "taker"):
        cols = []
        for seg in SEGMENTS:
            p = os.path.join(folder, f"{role}_{seg}_pose_saved.csv")
            if not os.path.isfile(p):
                raise RecordingError(f"{p}: no such file (a KTH handover folder has "
                                     f"{{giver,taker}}_<segment>_pose_saved.csv)")
            cols.append(read_pose_csv(p)[:, :3])
        n = {len(c) for c in cols}
        if len(n) != 1:
            raise RecordingError(f"{folder}: {role} segment files differ in length {sorted(n)}")
        people[role] = np.stack(cols, axis=1)
    if len(people["giver"]) != len(people["taker"]):
        raise RecordingError(f"{folder}: giver and taker files differ in length")
    N = len(people["giver"])
    t = np.arange(N) / source_rate
    grid = np.arange(int(np.floor(t[-1] * rate + 1e-9)) + 1) / rate
    P = resample_frames(people["giver"], t, grid)
    C = resample_frames(people["taker"], t, grid)
    act = (0, len(grid))
    baton = os.path.join(folder, "baton_pose_saved.csv")
    if os.path.isfile(baton):
        b = read_pose_csv(baton)[:, :3]
        if len(b) == N:
            bg = resample_frames(b[:, None, :], t, grid)[:, 0]
            speed = np.r_[0.0, np.linalg.norm(np.diff(bg, axis=0), axis=1) * rate]
            win = detect_active(speed, rate, high=0.2, low=0.1, min_s=0.2, merge_s=2.0,
                                level=(0.0, speed.max()))
            if win:
                act = (win[0][0], win[-1][1])
    return [PairRecording(partner=P, controlled=C, partner_joints=SEGMENTS, controlled_joints=SEGMENTS,
                  behavior=behavior, group=group or os.path.basename(os.path.normpath(folder)),
                  active=(int(act[0]), int(act[1])), times=grid, rate=float(rate),
                  shared_frame=True,
                  source={"format": "kth", "folder": os.path.abspath(folder),
                          "partner": "giver", "controlled": "taker"})]
