"""The figures of :func:`interaction_learning.evaluation.evaluate`, per test trial and pooled.

Per trial: :func:`trial_errors` (sums of squared errors over the active frames) and
:func:`recognition` (correct frames, decision time); pooled over trials and folds:
:class:`Pooled` (the summary of one method, overall or for one behaviour; the definitions are
in the :mod:`~interaction_learning.evaluation` docstring). :func:`gains_over` compares every
method with a reference (the mean posture), overall, per behaviour and per joint. Plain numpy,
no rclpy.
"""
from __future__ import annotations

import numpy as np

from . import skeleton as sk

__all__ = ["wrist_positions", "trial_errors", "recognition", "Pooled", "gains_over"]

def wrist_positions(A, offsets=None) -> np.ndarray:
    """(T, 2, 3) left and right wrist positions (canonical FK, root at the origin)."""
    p, _ = sk.forward_kinematics(A, offsets, root_positions=np.zeros((len(A), 3)))
    return p[:, [sk.JOINTS.index("LeftHand"), sk.JOINTS.index("RightHand")]]


def trial_errors(pred, trial, features: str) -> dict:
    """Sums of squared errors and counts over the trial's active frames (pooled later):
    ``sq_cm`` / ``n_cm`` (squared Euclidean joint errors in cm^2, per joint and frame); for
    positions also ``sq_cm_joint`` (J,) (the same sums per joint) and ``n_frames``; for
    angles ``sq_rad`` / ``n_rad``."""
    sl = trial.active_slice()
    P, A = np.asarray(pred)[sl], trial.A[sl]
    if features == "positions":
        if A.shape[1] % 3:
            raise ValueError(f"positions features need J*3 columns, got {A.shape[1]}")
        d2 = np.sum(((P - A) * 100.0).reshape(len(A), -1, 3) ** 2, axis=2)   # (T, J) cm^2
        return {"sq_cm": float(d2.sum()), "n_cm": int(d2.size),
                "sq_cm_joint": d2.sum(axis=0), "n_frames": int(len(A))}
    if features != "angles":
        raise ValueError(f"features must be 'angles' or 'positions', got {features!r}")
    err = (np.linalg.norm(wrist_positions(P, trial.offsets) - wrist_positions(A, trial.offsets),
                          axis=2) * trial.cm_per_unit)
    return {"sq_cm": float(np.sum(err ** 2)), "n_cm": int(err.size),
            "sq_rad": float(np.sum((P - A) ** 2)), "n_rad": int(A.size)}


def recognition(selected, names, truth, active: slice, rate) -> dict:
    """Correct active frames, their count, and the decision time [s] (see module docstring)."""
    sel = np.asarray(selected)[active]
    n = sel.size
    if n == 0:
        return {"correct": 0, "frames": 0, "decision_s": None, "decided": False}
    correct = np.array([names[i] == truth if 0 <= i < len(names) else False for i in sel])
    wrong = np.flatnonzero(~correct)
    decided = not (wrong.size and wrong[-1] == n - 1)
    first = 0 if wrong.size == 0 else int(wrong[-1]) + 1
    counts = {}
    for i in sel:                  # the selected behaviours' frames (the confusion matrix's row)
        key = names[i] if 0 <= i < len(names) else "none"
        counts[key] = counts.get(key, 0) + 1
    return {"correct": int(correct.sum()), "frames": int(n),
            "decision_s": (first if decided else n) / float(rate), "decided": bool(decided),
            "selected": counts}


class Pooled:
    """Pooled figures of one method (overall or for one behaviour)."""

    def __init__(self):
        self.sq_cm = self.sq_rad = 0.0
        self.n_cm = self.n_rad = 0
        self.correct = self.frames = 0
        self.decisions = []
        self.undecided = 0
        self.trials = 0
        self.sq_joint = None              # (J,) per-joint sums (positions)
        self.n_frames = 0

    def add(self, err, rec):
        self.trials += 1
        if "sq_cm_joint" in err:
            sj = np.asarray(err["sq_cm_joint"], dtype=np.float64)
            self.sq_joint = sj.copy() if self.sq_joint is None else self.sq_joint + sj
            self.n_frames += err["n_frames"]
        self.sq_cm += err["sq_cm"]
        self.n_cm += err["n_cm"]
        self.sq_rad += err.get("sq_rad", 0.0)
        self.n_rad += err.get("n_rad", 0)
        if rec is not None:
            self.correct += rec["correct"]
            self.frames += rec["frames"]
            if rec["decision_s"] is not None:
                self.decisions.append(rec["decision_s"])
                self.undecided += 0 if rec["decided"] else 1

    def summary(self, features, recognises):
        def root(sq, n):    # None when nothing was scored or the length unit is unknown
            v = float(np.sqrt(sq / n)) if n else float("nan")
            return v if np.isfinite(v) else None
        out = {"rmse_cm": root(self.sq_cm, self.n_cm),
               "recognition": (self.correct / self.frames if recognises and self.frames else None),
               "decision_s": (float(np.mean(self.decisions))
                              if recognises and self.decisions else None)}
        if self.sq_joint is not None and self.n_frames:
            out["joint_rmse_cm"] = [float(v) for v in np.sqrt(self.sq_joint / self.n_frames)]
        if features == "angles":
            out["rmse_rad"] = root(self.sq_rad, self.n_rad)
            out["wrist_cm"] = out["rmse_cm"]
        out["trials"] = self.trials
        if recognises:
            out["undecided"] = self.undecided
        return out


def _gain(s, ref, joints):
    if s.get("rmse_cm") is None or ref.get("rmse_cm") is None:
        return None
    out = {"rmse_cm": ref["rmse_cm"] - s["rmse_cm"],
           "ratio": s["rmse_cm"] / ref["rmse_cm"] if ref["rmse_cm"] else None}
    mj, rj = s.get("joint_rmse_cm"), ref.get("joint_rmse_cm")
    if mj is not None and rj is not None and len(mj) == len(rj):
        names = list(joints) if joints is not None and len(joints) == len(mj) else range(len(mj))
        out["joint_rmse_cm"] = {str(n): r - m for n, m, r in zip(names, mj, rj)}
    return out


def gains_over(summaries, per_behavior, reference="mean", joints=None) -> dict:
    """Each method's gain over ``reference`` (the mean posture baseline): ``{method: {"all" |
    behaviour: {"rmse_cm": the reference's RMSE minus the method's (cm; positive: the method is
    better), "ratio": the method's RMSE over the reference's, "joint_rmse_cm": {joint: the same
    difference per joint}}}}`` from :func:`evaluation.evaluate`'s ``methods`` and
    ``per_behavior``. ``joints``: the controlled joints' names (else their indices). {} when
    ``reference`` was not evaluated; a figure that cannot be compared is None."""
    if reference not in summaries:
        return {}
    out = {}
    for m, s in summaries.items():
        if m == reference:
            continue
        row = {"all": _gain(s, summaries[reference], joints)}
        for b, sb in per_behavior.get(m, {}).items():
            row[b] = _gain(sb, per_behavior[reference].get(b, {}), joints)
        out[m] = row
    return out
