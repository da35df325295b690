"""The model's answer recalibrated per selected behaviour on answers to people it never saw.

Across people an interaction model's answer overshoots (it moves a joint that a new person
holds still) or sits where the training people held a joint. :class:`ResponseCalibration`
learns, per selected behaviour h and answer channel d, the affine map

    answer'_d = w_{h,j(d)} * answer_d + c_{h,d},    0 <= w <= 1,

by least squares over **cross-fitted** answers: the library fits the model without each group
of demonstrations (persons or pairs) and answers that group's partners
(``InteractionLibrary.fit``), so the map is learnt from what the model answers to strangers,
as at run time. ``w`` is one weight per joint (its three channels share it: the joint is
shrunk towards the behaviour's mean displacement, never amplified; 0 where the model's answer
does not vary), ``c`` one offset per channel (where strangers hold that joint during the
behaviour, given the answer); a behaviour that none of the cross-fitted answers selected keeps
the identity. The variance is scaled by ``w**2``.

This is stacking, beyond the paper. It needs answers to people outside the model's training
set, so it needs demonstrations of :data:`MIN_GROUPS` groups or more (fewer: the library
keeps the plain answers and says why); folds of one person's repetitions would learn how the
model misses that person, not a new one.
"""
from __future__ import annotations

import numpy as np

__all__ = ["ResponseCalibration", "MIN_GROUPS", "MAX_FOLDS", "calibration_params"]

#: fewest distinct demonstration groups the calibration is learnt from
MIN_GROUPS = 3
#: most cross-fitting folds (leave-one-group-out up to this many groups, then groups pooled)
MAX_FOLDS = 5


def calibration_params(features: str) -> dict:
    """The :class:`ResponseCalibration` arguments for ``features``: x, y, z of a joint share a
    weight (positions), every angle has its own (angles)."""
    return {"channels_per_joint": 3 if features == "positions" else 1}


class ResponseCalibration:
    """Per (selected behaviour, joint) shrinkage and per channel offset of a model's answers.

    ``channels_per_joint``: the answer channels that share a weight (3: x, y, z of a joint for
    position features; 1: every angle its own). ``min_frames``: a behaviour selected on fewer
    cross-fitted frames keeps the identity.

    ``fit(answers, selected, truths, n_behaviors, actives=None)``: lists over cross-fitted demonstrations of the answers (T, D), the selected behaviour
    index per frame (T,), the demonstrator's own values (T, D), and optionally the frames to
    learn from (a slice each, e.g. the active part; None: all). Fitted: ``weights_`` (H, D),
    ``offsets_`` (H, D), ``frames_`` (H,) the frames each behaviour's map was learnt from.
    ``apply(h, mean, variance)`` one frame (the online path, no allocation beyond the
    result); ``apply_all(selected, M)`` a trial."""

    def __init__(self, channels_per_joint: int = 3, min_frames: int = 10):
        if int(channels_per_joint) < 1 or int(min_frames) < 1:
            raise ValueError(f"calibration: channels_per_joint {channels_per_joint!r} and "
                             f"min_frames {min_frames!r} must be >= 1")
        self.channels_per_joint = int(channels_per_joint)
        self.min_frames = int(min_frames)

    def fit(self, answers, selected, truths, n_behaviors, actives=None):
        if not (len(answers) == len(selected) == len(truths)) or not answers:
            raise ValueError(f"calibration: {len(answers)} answers, {len(selected)} selections "
                             f"and {len(truths)} truths (need the same number, at least one)")
        D = np.asarray(answers[0]).shape[1]
        k = self.channels_per_joint
        if D % k:
            raise ValueError(f"calibration: {D} answer channels are not joints of {k}")
        H = int(n_behaviors)
        n = np.zeros(H)
        sp, sy, spy, spp = (np.zeros((H, D)) for _ in range(4))
        for i, (P, s, Y) in enumerate(zip(answers, selected, truths)):
            P, Y, s = np.asarray(P, np.float64), np.asarray(Y, np.float64), np.asarray(s)
            if P.shape != Y.shape or P.shape[1] != D or s.shape != (len(P),):
                raise ValueError(f"calibration: demonstration {i}: answer {P.shape}, truth "
                                 f"{Y.shape}, selection {s.shape} do not match (T, {D})")
            sl = slice(None) if actives is None or actives[i] is None else actives[i]
            P, Y, s = P[sl], Y[sl], s[sl]
            if s.size and (s.min() < 0 or s.max() >= H):
                raise ValueError(f"calibration: demonstration {i} selects behaviour "
                                 f"{int(s.max())}, outside 0..{H - 1}")
            np.add.at(n, s, 1.0)
            np.add.at(sp, s, P)
            np.add.at(sy, s, Y)
            np.add.at(spy, s, P * Y)
            np.add.at(spp, s, P * P)
        W, C = np.ones((H, D)), np.zeros((H, D))
        for h in np.flatnonzero(n >= self.min_frames):
            pm, ym = sp[h] / n[h], sy[h] / n[h]
            var = (spp[h] / n[h] - pm ** 2).reshape(-1, k).sum(axis=1)
            cov = (spy[h] / n[h] - pm * ym).reshape(-1, k).sum(axis=1)
            w = np.where(var > 1e-12, cov / np.maximum(var, 1e-12), 0.0)
            W[h] = np.repeat(np.clip(w, 0.0, 1.0), k)
            C[h] = ym - W[h] * pm
        self.weights_, self.offsets_, self.frames_ = W, C, n.astype(np.int64)
        return self

    def check_fitted(self):
        if not hasattr(self, "weights_"):
            raise RuntimeError("ResponseCalibration is not fitted")

    def apply(self, h: int, mean, variance=None):
        """(w * mean + c, w**2 * variance) of one frame answered by behaviour ``h``."""
        w = self.weights_[h]
        out = w * mean + self.offsets_[h]
        return out, (None if variance is None else variance * (w * w))

    def apply_all(self, selected, M) -> np.ndarray:
        """A trial's answers M (T, D) with each frame's selected behaviour's map."""
        s = np.asarray(selected)
        return self.weights_[s] * np.asarray(M) + self.offsets_[s]

    # -- model files (plain arrays, no pickle) ---------------------------------------------
    def to_arrays(self) -> tuple:
        self.check_fitted()
        return ({"weights": self.weights_, "offsets": self.offsets_, "frames": self.frames_},
                {"channels_per_joint": self.channels_per_joint, "min_frames": self.min_frames})

    @classmethod
    def from_arrays(cls, arrays, info, n_behaviors, n_features_a) -> "ResponseCalibration":
        """Checked: the arrays' shapes are (behaviours, answer channels), finite, and the
        weights in [0, 1] (ValueError naming the array)."""
        info = info or {}
        out = cls(channels_per_joint=info.get("channels_per_joint", 3),
                  min_frames=info.get("min_frames", 10))
        want = (int(n_behaviors), int(n_features_a))
        for name in ("weights", "offsets", "frames"):
            if name not in arrays:
                raise ValueError(f"calibration: the array calibration/{name} is missing")
        W = np.asarray(arrays["weights"], np.float64)
        C = np.asarray(arrays["offsets"], np.float64)
        F = np.asarray(arrays["frames"])
        for name, a, shape in (("weights", W, want), ("offsets", C, want), ("frames", F, want[:1])):
            if a.shape != shape:
                raise ValueError(f"calibration: the array calibration/{name} has shape "
                                 f"{a.shape}, the model needs {shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"calibration: the array calibration/{name} is not finite")
        if W.min() < 0 or W.max() > 1:
            raise ValueError("calibration: the array calibration/weights is outside [0, 1]")
        out.weights_, out.offsets_, out.frames_ = W, C, F.astype(np.int64)
        return out
