"""NuiSI (Nuitrack skeleton interaction data set, V. Prasad et al., AGPL-3.0) importers.

Both versions map onto one joint set of 10 joints, :data:`JOINTS` (NuiSI v1's own names), so
the four v1 interactions and the v2 rocket fist bump share one feature space.

Roles: the two people start nearly together; agent 1 is the one who leads where anyone does
(the measured lags: doc/data_formats.md), so by default agent 1 is the ``partner`` (observed,
the leader) and agent 2 the ``controlled`` agent (the follower, the robot's part);
``partner_agent=2`` swaps them.
:func:`leader_lag` gives the same figure at the model rate per file (``source["onset_lag_s"]``).
For v2 the default is p1 as partner (``partner_person=1``); the two move in contact there.

Coordinates: each person is in **their own** sensor frame (camera: v1 x right, y down, z away
from the sensor; v2 Nuitrack real-world mm, y up). Each stream is turned into a levelled z-up
frame with :func:`importers.level_frame` (up = the person's median spine direction, x = towards
the sensor, i.e. the person's front), so ``PairRecording.shared_frame`` is False: the two people's
relative placement is unknown, and the position features use each body's forward direction.

Untracked joints (v1: all-zero positions; v2: zero confidence or ``n_joints = 0`` frames) are
interpolated in time; a hand or elbow untracked in more than half the frames (v1 ``wave1``
agent 2's left hand; v2's left arm, often lost) is replaced by its elbow or shoulder
(:data:`FALLBACK`), and the trial's ``source["filled"]`` says which.
"""
from __future__ import annotations

import os
import re

import numpy as np

from ..contract import MODEL_RATE_HZ
from . import (PairRecording, RecordingError, detect_active, fill_missing, level_frame,
               resample_frames, segment_repetitions)

__all__ = ["JOINTS", "NUITRACK_SLOTS", "V2_REPETITIONS", "V1_INTERACTIONS", "load_v1_pair",
           "load_v1", "load_v2", "load_all", "read_v2_text", "leader_lag", "evaluation_trials",
           "SPLITS"]

JOINTS = ("head", "neck", "torso", "waist", "left_shoulder", "left_elbow", "left_hand",
          "right_shoulder", "right_elbow", "right_hand")
_J = {n: i for i, n in enumerate(JOINTS)}
# An untracked hand is replaced by its elbow, an untracked elbow by its shoulder (the elbow
# comes first in JOINTS, so a hand falls back on an already filled elbow).
FALLBACK = {_J["left_hand"]: _J["left_elbow"], _J["right_hand"]: _J["right_elbow"],
            _J["left_elbow"]: _J["left_shoulder"], _J["right_elbow"]: _J["right_shoulder"]}
# Nuitrack joint types (SDK enum JointType) of the 10 joints.
NUITRACK_SLOTS = {1: "head", 2: "neck", 3: "torso", 4: "waist", 6: "left_shoulder",
                  7: "left_elbow", 9: "left_hand", 12: "right_shoulder", 13: "right_elbow",
                  15: "right_hand"}
V1_INTERACTIONS = ("fistbump1", "handshake2", "highfive1", "wave1")
# Frame index ranges (inclusive) of the 12 repetitions in v2/Rocket_p{1,2}.txt (data set notes).
V2_REPETITIONS = ((110, 310), (340, 550), (570, 750), (770, 920), (940, 1120), (1140, 1300),
                  (1310, 1470), (1500, 1640), (1680, 1815), (1840, 2000), (2030, 2240),
                  (2290, 2500))


def _behavior(interaction: str) -> str:
    return re.sub(r"\d+$", "", interaction)


def _read_v1(path):
    try:
        with np.load(path, allow_pickle=False) as d:
            arrays = {k: d[k] for k in d.files}
    except (OSError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot read ({exc})") from None
    for name in ("t", "pos", "joints"):
        if name not in arrays:
            raise RecordingError(f"{path}: array {name!r} is missing (has {sorted(arrays)})")
    t, pos = np.asarray(arrays["t"], np.float64), np.asarray(arrays["pos"], np.float64)
    names = [str(j) for j in arrays["joints"]]
    if pos.ndim != 3 or pos.shape[2] != 3 or pos.shape[0] != len(t):
        raise RecordingError(f"{path}: array 'pos' has shape {pos.shape}, expected ({len(t)}, J, 3)")
    missing = [j for j in JOINTS if j not in names]
    if missing:
        raise RecordingError(f"{path}: array 'joints' lacks {missing}")
    pos = pos[:, [names.index(j) for j in JOINTS]]
    if not np.all(np.isfinite(pos)) or not np.all(np.isfinite(t)):
        raise RecordingError(f"{path}: array 'pos' or 't' has NaN or inf")
    order = np.argsort(t, kind="stable")
    t, pos = t[order], pos[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], pos[keep]


def _to_level(pos, missing, t, forward):
    filled, notes = fill_missing(pos, t, missing, FALLBACK)
    R = level_frame(filled, _J["waist"], _J["neck"], _J["left_shoulder"], _J["right_shoulder"],
                    forward)
    return filled @ R.T, R, {JOINTS[j]: v for j, v in notes.items()}


def _hand_height(p):
    """(T, 2) left and right hand height above the waist, m."""
    return p[:, [_J["left_hand"], _J["right_hand"]], 2] - p[:, [_J["waist"]], 2]


def _activity(*streams):
    """Mean over people of the active hand's height normalised to rest 0, peak 1 (the active
    hand: the one that travels most up and down; a hand merely held up for a while, as
    fistbump1's agent 1 does with the left, does not count)."""
    sig = []
    for p in streams:
        h = _hand_height(p)
        lo, hi = np.percentile(h, [10, 90], axis=0)
        k = int(np.argmax(np.abs(np.diff(h, axis=0)).sum(axis=0)))
        sig.append((h[:, k] - lo[k]) / max(hi[k] - lo[k], 1e-6))
    return np.mean(sig, axis=0)


def _onset(signal, times, level=0.5):
    """First time ``signal`` crosses ``level`` upwards (linear interpolation), or NaN."""
    up = np.flatnonzero((signal[:-1] < level) & (signal[1:] >= level))
    if not len(up):
        return np.nan
    i = up[0]
    return times[i] + (level - signal[i]) / (signal[i + 1] - signal[i]) * (times[i + 1] - times[i])


def leader_lag(trials, level=0.3):
    """Median over trials of (the controlled agent's onset - the partner's onset), s: the
    active hand's rise through ``level`` of its range. > 0 when the partner initiates."""
    lags = [_onset(_activity(t.controlled), t.times, level) - _onset(_activity(t.partner), t.times, level)
            for t in trials]
    return float(np.nanmedian(lags)) if np.isfinite(lags).any() else float("nan")


def load_v1_pair(folder, interaction: str, rate: float = MODEL_RATE_HZ, partner_agent: int = 1,
                 behavior: str | None = None, margin_s: float = 1.5):
    """The repetitions in ``<folder>/<interaction>_agent{1,2}.npz`` as trials at ``rate`` Hz.

    The two streams (irregular, ~9 and ~6 Hz, own start times) are aligned on their shared
    ROS clock ``t`` and resampled by linear interpolation over their overlap; repetitions are
    segmented by the active hand's height (:func:`importers.detect_active`), each trial spanning
    its active window plus up to ``margin_s`` of rest on either side; a repetition cut by the
    start or end of the overlap is left out."""
    if partner_agent not in (1, 2):
        raise ValueError(f"partner_agent must be 1 or 2, got {partner_agent}")
    paths = {a: os.path.join(os.fspath(folder), f"{interaction}_agent{a}.npz") for a in (1, 2)}
    for p in paths.values():
        if not os.path.isfile(p):
            raise RecordingError(f"{p}: no such file")
    lev = {}
    for a, p in paths.items():
        t, pos = _read_v1(p)
        missing = np.all(pos == 0.0, axis=2)
        lev[a] = (t,) + _to_level(pos, missing, t, forward=(0.0, 0.0, -1.0))
    start = max(lev[1][0][0], lev[2][0][0])
    stop = min(lev[1][0][-1], lev[2][0][-1])
    if stop - start < 2.0:
        raise RecordingError(f"{paths[1]} and {paths[2]} overlap for {max(stop - start, 0):.2f} s only")
    grid = start + np.arange(int(np.floor((stop - start) * rate + 1e-9)) + 1) / rate
    res = {a: resample_frames(lev[a][1], lev[a][0], grid) for a in (1, 2)}
    controlled_agent = 3 - partner_agent
    P, C = res[partner_agent], res[controlled_agent]
    windows = detect_active(_activity(P, C), rate)
    # a repetition cut by the start or the end of the two streams' overlap is incomplete
    windows = [(a, b) for a, b in windows if a > 0 and b < len(grid)]
    if not windows:
        raise RecordingError(f"{paths[1]}: no repetition found (the hands never rise)")
    out = []
    for k, (s, e, act) in enumerate(segment_repetitions(windows, len(grid), rate, margin_s)):
        out.append(PairRecording(
            partner=P[s:e], controlled=C[s:e], partner_joints=JOINTS, controlled_joints=JOINTS,
            behavior=behavior or _behavior(interaction), group=f"{interaction}-r{k:02d}",
            active=act, times=grid[s:e], rate=float(rate), shared_frame=False,
            source={"format": "nuisi-v1", "files": {"partner": os.path.abspath(paths[partner_agent]),
                                                     "controlled": os.path.abspath(paths[controlled_agent])},
                    "partner_agent": partner_agent, "repetition": k, "frames": [s, e],
                    "filled": {"partner": lev[partner_agent][3], "controlled": lev[controlled_agent][3]},
                    "level_rotation": {"partner": lev[partner_agent][2].tolist(),
                                       "controlled": lev[controlled_agent][2].tolist()}}))
    lag = leader_lag(out)
    for t in out:
        t.source["onset_lag_s"] = lag
    return out


def load_v1(folder, rate: float = MODEL_RATE_HZ, partner_agent: int = 1, interactions=V1_INTERACTIONS):
    """All v1 interactions found in ``folder`` (default the four of the data set)."""
    out = []
    for name in interactions:
        out += load_v1_pair(folder, name, rate, partner_agent)
    return out


def read_v2_text(path):
    """Parse a v2 ``Rocket_p*.txt``: (frame_index (N,), time s (N,), positions (N, 10, 3) m in
    Nuitrack's sensor frame, confidence (N, 10)); untracked joints have confidence 0 and NaN
    positions. Errors name the file and line."""
    idx, times, pos, conf = [], [], [], []
    slot_col = {s: JOINTS.index(n) for s, n in NUITRACK_SLOTS.items()}
    with open(path) as f:
        for lineno, line in enumerate(f, start=1):
            line = line.strip()
            if not line:
                continue
            try:
                v = [float(x) for x in line.split(",")]
            except ValueError:
                raise RecordingError(f"{path}:{lineno}: a value is not a number") from None
            if len(v) < 3:
                raise RecordingError(f"{path}:{lineno}: fewer than 3 columns")
            n = int(v[2])
            if len(v) != 3 + 8 * n:
                raise RecordingError(f"{path}:{lineno}: n_joints = {n} needs {3 + 8 * n} columns, "
                                     f"found {len(v)}")
            p = np.full((len(JOINTS), 3), np.nan)
            c = np.zeros(len(JOINTS))
            for k in range(n):
                rec = v[3 + 8 * k: 11 + 8 * k]
                col = slot_col.get(int(rec[0]))
                if col is not None and rec[1] > 0:
                    p[col] = np.array(rec[5:8]) * 1e-3
                    c[col] = rec[1]
            idx.append(int(v[0]))
            times.append(v[1] * 1e-3)
            pos.append(p)
            conf.append(c)
    if not idx:
        raise RecordingError(f"{path}: empty file")
    return np.array(idx), np.array(times), np.array(pos), np.array(conf)


def load_v2(folder, rate: float = MODEL_RATE_HZ, partner_person: int = 1, behavior: str = "rocket",
            repetitions=V2_REPETITIONS):
    """The 12 rocket fist bumps of ``<folder>/Rocket_p{1,2}.txt`` as trials at ``rate`` Hz,
    one per repetition frame range; ``active`` is where the hands are raised within it (the
    whole range when that cannot be found)."""
    if partner_person not in (1, 2):
        raise ValueError(f"partner_person must be 1 or 2, got {partner_person}")
    paths = {a: os.path.join(os.fspath(folder), f"Rocket_p{a}.txt") for a in (1, 2)}
    data = {}
    for a, p in paths.items():
        if not os.path.isfile(p):
            raise RecordingError(f"{p}: no such file")
        fi, t, pos, conf = read_v2_text(p)
        core = [_J[n] for n in ("waist", "neck", "left_shoulder", "right_shoulder")]
        ok = np.all(conf[:, core] > 0, axis=1)
        if ok.sum() < 2:
            raise RecordingError(f"{p}: fewer than 2 tracked frames")
        R = level_frame(pos[ok], _J["waist"], _J["neck"], _J["left_shoulder"],
                        _J["right_shoulder"], forward=(0.0, 0.0, -1.0))
        data[a] = dict(index=fi, t=t, pos=pos @ R.T, conf=conf, R=R)
    if not np.array_equal(data[1]["index"], data[2]["index"]):
        raise RecordingError(f"{paths[1]} and {paths[2]}: frame indices differ (not synchronous)")
    frame_time = dict(zip(data[1]["index"].tolist(), data[1]["t"].tolist()))
    ctrl = 3 - partner_person
    out = []
    for k, (f0, f1) in enumerate(repetitions):
        if f0 not in frame_time or f1 not in frame_time:
            raise RecordingError(f"{paths[1]}: repetition {k} frames [{f0}, {f1}] outside the file")
        t0, t1 = frame_time[f0], frame_time[f1]
        grid = t0 + np.arange(int(np.floor((t1 - t0) * rate + 1e-9)) + 1) / rate
        res, filled = {}, {}
        for a in (1, 2):
            d = data[a]
            # frames of this repetition (and 1 s either side) where the body is tracked at all
            sel = (d["t"] >= t0 - 1.0) & (d["t"] <= t1 + 1.0) & (d["conf"][:, _J["waist"]] > 0)
            if sel.sum() < 2:
                raise RecordingError(f"{paths[a]}: repetition {k}: person untracked")
            tt = d["t"][sel]
            keep = np.concatenate([[True], np.diff(tt) > 0])
            pp, notes = fill_missing(d["pos"][sel][keep], tt[keep], ~(d["conf"][sel][keep] > 0),
                                     FALLBACK)
            res[a] = resample_frames(pp, tt[keep], grid)
            filled[a] = {JOINTS[j]: v for j, v in notes.items()}
        P, C = res[partner_person], res[ctrl]
        win = detect_active(_activity(P, C), rate, merge_s=5.0)
        act = (win[0][0], win[-1][1]) if win else (0, len(grid))
        out.append(PairRecording(
            partner=P, controlled=C, partner_joints=JOINTS, controlled_joints=JOINTS,
            behavior=behavior, group=f"rocket-r{k:02d}", active=(int(act[0]), int(act[1])),
            times=grid - data[1]["t"][0], rate=float(rate), shared_frame=False,
            source={"format": "nuisi-v2", "files": {"partner": os.path.abspath(paths[partner_person]),
                                                     "controlled": os.path.abspath(paths[ctrl])},
                    "partner_person": partner_person, "repetition": k, "frames": [f0, f1],
                    "filled": {"partner": filled[partner_person], "controlled": filled[ctrl]}}))
    return out


if __name__ == "__main__":  # print the leader lag of every v1 file
    import sys
    folder = sys.argv[1] if len(sys.argv) > 1 else "../shared/mocap/nuisi/v1"
    for name in V1_INTERACTIONS:
        tr = load_v1_pair(folder, name)
        print(f"{name}: {len(tr)} repetitions, agent 1 leads agent 2 by "
              f"{tr[0].source['onset_lag_s']:+.2f} s at the model rate")


def load_all(root, rate: float = MODEL_RATE_HZ, partner: int = 1):
    """Every interaction of the data set under ``root`` (``<root>/v1``: fist bump, handshake,
    high five, wave; ``<root>/v2``: the rocket fist bump), partner = agent / person ``partner``
    (default 1; 2 swaps the roles): the data set's evaluation set (:func:`evaluation_trials`).
    FileNotFoundError when ``root`` is absent."""
    if not os.path.isdir(root):
        raise FileNotFoundError(f"{root} is absent")
    return (load_v1(os.path.join(root, "v1"), rate, partner_agent=partner)
            + load_v2(os.path.join(root, "v2"), rate, partner_person=partner))


SPLITS = ("swap", "rep5", "rep", "block5")


def person_ids(trial) -> tuple:
    """(partner, controlled) person ids of an imported trial, e.g. ("v1.agent1", "v1.agent2")."""
    src = trial.source
    if src.get("format") == "nuisi-v2":
        p = int(src["partner_person"])
        return f"v2.p{p}", f"v2.p{3 - p}"
    p = int(src["partner_agent"])
    return f"v1.agent{p}", f"v1.agent{3 - p}"


def evaluation_trials(root, split: str = "swap", rate: float = MODEL_RATE_HZ):
    """NuiSI's evaluation protocols: the evaluation trials (evaluation.Trial, body-frame
    position features) with their leave-one-group-out group, and the imported trials.

    ``swap`` (the cross-person split): both role assignments of every recording; a trial's
    group is its person/role assignment (``partner=1``: agent / person 1 observed, 2 the one
    the robot plays), so leave-one-group-out trains on one assignment and tests on the other:
    the test's controlled person is never the controlled person in training, nor the partner
    the partner. ``rep5`` / ``rep`` / ``block5``: partner = 1, held-out repetitions:
    ``rep5`` groups them by index mod 5 (five folds), ``rep`` leaves one repetition index out at
    a time, ``block5`` holds out five blocks of consecutive repetitions (a fifth each, in
    recording order). Returns (trials, imported trials in the same order)."""
    from ..evaluation import Trial
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    imported = []
    for a in ((1, 2) if split == "swap" else (1,)):
        imported += [(a, t) for t in load_all(root, rate, partner=a)]

    def rep_index(t):
        import re
        m = re.search(r"r(\d+)$", t.group)
        return int(m.group(1)) if m else 0
    n_reps = {}
    for _, t in imported:
        n_reps[t.behavior] = max(n_reps.get(t.behavior, 0), rep_index(t) + 1)
    trials = []
    for a, t in imported:
        A, B = t.features()
        k = rep_index(t)
        group = {"swap": f"partner={a}", "rep": f"r{k:02d}", "rep5": f"k{k % 5}",
                 "block5": f"b{k * 5 // n_reps[t.behavior]}"}[split]
        name = f"{t.group}@partner={a}" if split == "swap" else t.group
        trials.append(Trial(t.behavior, A, B, name, group, tuple(t.active)))
    return trials, [t for _, t in imported]
