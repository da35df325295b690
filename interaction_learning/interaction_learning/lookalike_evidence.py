"""Recognising interactions that start alike from evidence chosen to differ between them,
beside the paper's eq. 4 selection (which it never replaces).

Eq. 4 (:mod:`interaction_learning.library`) picks the behaviour whose model best explains the
partner's recent frames. Across people it confuses interactions whose first motion is the same
(a fist bump, a high five, a fist bump followed by both fists going up). What tells them apart
is where the contact happens relative to the partner's own body and what follows it. This
module measures that per partner frame and recognises from it:

* :func:`evidence_features`: per frame, causal, of the partner's joints in their own body frame
  (x forward, y left, z up: features.py; positions) and in units of their own size
  (:func:`body_measures.measure_size` over the first ``calib`` frames): the right hand's height above
  their own shoulders, its forward / sideways displacement from their rest (the mean of the
  first ``calib`` frames), the furthest forward reach so far, the hand's height at that moment
  (the contact height) and its change since (what happens after contact), the time since the
  hand started moving (displacement over :data:`MOVING_FRACTION` of the size) and since the
  furthest reach (both capped at :data:`MAX_DURATION_S`), the hand's speed, and the left hand's
  height above the shoulders (:data:`EVIDENCE_FEATURES`). Frame t uses frames 0..t only (before
  ``calib`` frames are seen, the size and rest of the frames so far). Vectorised over frames;
  :class:`EvidenceStream` computes the same frame by frame in O(1).
* :class:`EvidenceRecognizer`: a multinomial logistic regression on those features (L2 on the
  weights, standardised inputs, fitted with scipy's L-BFGS from zero weights, so the fit is
  deterministic and needs no seed), trained on the active frames of the training trials. Its
  per-frame log-probabilities summed over the last ``window`` frames go through the library's
  :class:`~interaction_learning.library.BehaviorSelector` (the same window and hysteresis as
  eq. 4's evidence): :meth:`~EvidenceRecognizer.predict`.
* Its confidence is cross-fitted: leave-one-group-out inside the training trials gives every
  training frame a prediction from a model that never saw its group (a left-out group whose
  removal leaves a behaviour without training frames is skipped), and ``confidence_level_`` is
  the lowest per-frame probability above which those held-out predictions are right a
  ``confidence`` share of the time. With fewer than two usable groups no level can be
  cross-fitted: ``confidence_level_`` is inf (never confident) and ``cross_fitted_`` False.
* :func:`combine_picks`: per frame, the evidence's own pick (the most probable behaviour of that
  frame, no window) where its probability reaches the cross-fitted level, else the other
  selection's pick (eq. 4's).

The model file stores :meth:`EvidenceRecognizer.to_arrays` (plain arrays + JSON info, no
pickle); :meth:`EvidenceRecognizer.from_arrays` validates them.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import log_softmax

from .body_measures import SIZE_FRAMES, measure_size, side_joint
from .library import SELECTION_PARAMS, BehaviorSelector
from .models.base import Param
from .models.codecs import read_array

__all__ = ["EVIDENCE_FEATURES", "EVIDENCE_PARAMS", "MOVING_FRACTION", "MAX_DURATION_S",
           "EvidenceJoints", "evidence_features", "EvidenceStream", "EvidenceRecognizer",
           "EvidenceOnline", "combine_picks", "confidence_level"]

EVIDENCE_FEATURES = ("hand_height", "hand_forward", "hand_side", "reach_max", "contact_height",
                     "height_since_contact", "moving_s", "since_reach_s", "hand_speed",
                     "left_height")
#: the hand "has started moving" once it is this share of the size away from its rest
MOVING_FRACTION = 0.10
#: the durations are capped here (s): longer than any interaction's approach, so a long
#: recording does not extrapolate the regression
MAX_DURATION_S = 6.0

EVIDENCE_PARAMS = (
    Param("l2", 1.0, "float", "L2 weight of the evidence regression (on the standardised "
          "features' weights)", low=0.0),
    SELECTION_PARAMS[0],
    SELECTION_PARAMS[1],
    Param("confidence", 0.9, "float", "the share of cross-fitted held-out predictions that must "
          "be right above the confidence level", low=0.0, high=1.0),
    Param("rate", 10.0, "float", "frame rate of the trials, Hz (the durations' unit)", low=1e-6),
    Param("calib", SIZE_FRAMES, "int", "first frames that give the partner's size and rest",
          low=1),
    Param("max_iter", 500, "int", "L-BFGS iterations of the regression", low=1),
)


class EvidenceJoints:
    """The joints the evidence reads, by index into the partner's ``joint_names``: the right and
    left hands and both shoulders (ValueError naming the missing one)."""

    def __init__(self, joint_names):
        self.names = tuple(str(n) for n in joint_names)
        found = {}
        for part, side in (("hand", "right"), ("hand", "left"), ("shoulder", "left"),
                           ("shoulder", "right")):
            i = side_joint(self.names, part, side)
            if i is None:
                raise ValueError(f"the partner's joints have no {side} {part} (the evidence needs "
                                 f"both hands and both shoulders): {list(self.names)}")
            found[f"{side}_{part}"] = i
        self.right_hand, self.left_hand = found["right_hand"], found["left_hand"]
        self.shoulders = [found["left_shoulder"], found["right_shoulder"]]


def _as_partner(B, joints: EvidenceJoints, what="B") -> np.ndarray:
    P = np.asarray(B, dtype=np.float64)
    K = len(joints.names)
    if P.ndim != 2 or P.shape[1] != 3 * K:
        raise ValueError(f"{what}: expected (frames, {3 * K}) partner positions "
                         f"({K} joints x 3), got shape {np.shape(B)}")
    if not np.all(np.isfinite(P)):
        raise ValueError(f"{what}: has NaN or inf values")
    return P.reshape(len(P), K, 3)


def _rows(P, joints: EvidenceJoints, rate, calib) -> np.ndarray:
    """The evidence of every frame of ``P`` (T, K, 3) with the size and rest of its first
    ``calib`` frames (all of them when fewer)."""
    T = len(P)
    rh = joints.right_hand
    size = measure_size(P[:calib], joints.names).size
    shoulder_z = P[:, joints.shoulders, 2].mean(axis=1)
    rest = P[:calib, rh].mean(axis=0)
    height = (P[:, rh, 2] - shoulder_z) / size
    fwd = (P[:, rh, 0] - rest[0]) / size
    side = (P[:, rh, 1] - rest[1]) / size
    reach = np.maximum.accumulate(fwd)
    k = np.arange(T)
    # the frame of the furthest reach so far (the latest frame at the running maximum)
    at_max = np.maximum.accumulate(np.where(fwd >= reach, k, 0))
    contact_h = height[at_max]
    disp = np.linalg.norm(P[:, rh] - rest, axis=1) / size
    moving = disp > MOVING_FRACTION
    onset = int(np.argmax(moving)) if moving.any() else T
    moving_s = np.where(k >= onset, (k - min(onset, T)) / rate, 0.0)
    since = (k - at_max) / rate
    speed = np.r_[0.0, np.linalg.norm(np.diff(P[:, rh], axis=0), axis=1)] * rate / size
    left = (P[:, joints.left_hand, 2] - shoulder_z) / size
    return np.column_stack([height, fwd, side, reach, contact_h, height - contact_h,
                            np.minimum(moving_s, MAX_DURATION_S),
                            np.minimum(since, MAX_DURATION_S), speed, left])


def evidence_features(B, joint_names, rate=10.0, calib=SIZE_FRAMES) -> np.ndarray:
    """(T, len(EVIDENCE_FEATURES)) per-frame causal evidence of one partner trial ``B`` (T, K*3,
    own body frame, metres) with joints ``joint_names`` (see the module docstring). Frame t
    uses frames 0..t only: the size and rest come from the first ``calib`` frames, and before
    they are all seen (t < calib - 1) from the frames so far, as the feature transform's size
    does (the evidence of those first frames is that of the recording cut at t)."""
    joints = EvidenceJoints(joint_names)
    P = _as_partner(B, joints)
    F = _rows(P, joints, rate, calib)
    for t in range(min(calib - 1, len(P))):           # the warm-up: at most calib - 1 frames
        F[t] = _rows(P[:t + 1], joints, rate, calib)[-1]
    return F


class EvidenceStream:
    """:func:`evidence_features` frame by frame: ``step(frame)`` (K*3,) -> the frame's evidence
    row, equal to the batch row. O(1) per frame: the first ``calib`` frames are kept until the
    size and rest are known (each warm-up row computed from them), then replayed once; after that
    a handful of running values (the furthest reach, its height and frame, the movement onset,
    the last hand position)."""

    def __init__(self, joint_names, rate=10.0, calib=SIZE_FRAMES):
        self.joints = EvidenceJoints(joint_names)
        self.rate, self.calib = float(rate), int(calib)
        self._K = len(self.joints.names)
        self._buf = np.zeros((self.calib, self._K, 3))
        self._row = np.zeros(len(EVIDENCE_FEATURES))
        self.reset()

    def reset(self) -> None:
        """A new partner: forget everything."""
        self._t = 0
        self._size = self._rest = None
        self._reach = -math.inf
        self._at_max = 0
        self._contact_h = 0.0
        self._onset = None
        self._prev = None

    def _update(self, p, t) -> None:
        """Advance the running values by frame ``p`` (K, 3) at index ``t``; the row in _row."""
        j, size, rest = self.joints, self._size, self._rest
        hx, hy, hz = p[j.right_hand]
        shoulder_z = (p[j.shoulders[0], 2] + p[j.shoulders[1], 2]) / 2
        height = (hz - shoulder_z) / size
        fwd = (hx - rest[0]) / size
        if fwd >= self._reach:
            self._reach, self._at_max, self._contact_h = fwd, t, height
        dx, dy, dz = hx - rest[0], hy - rest[1], hz - rest[2]
        if self._onset is None and math.sqrt(dx * dx + dy * dy + dz * dz) / size > MOVING_FRACTION:
            self._onset = t
        speed = 0.0
        if self._prev is not None:
            vx, vy, vz = hx - self._prev[0], hy - self._prev[1], hz - self._prev[2]
            speed = math.sqrt(vx * vx + vy * vy + vz * vz) * self.rate / size
        self._prev = (hx, hy, hz)
        r = self._row
        r[0], r[1], r[2] = height, fwd, (hy - rest[1]) / size
        r[3], r[4], r[5] = self._reach, self._contact_h, height - self._contact_h
        r[6] = 0.0 if self._onset is None else min((t - self._onset) / self.rate, MAX_DURATION_S)
        r[7] = min((t - self._at_max) / self.rate, MAX_DURATION_S)
        r[8] = speed
        r[9] = (p[j.left_hand, 2] - shoulder_z) / size

    def step(self, frame) -> np.ndarray:
        """The evidence row of the next frame (a view, valid until the next step)."""
        p = np.asarray(frame, dtype=np.float64)
        if p.shape != (3 * self._K,):
            raise ValueError(f"frame: expected {3 * self._K} values ({self._K} joints x 3), "
                             f"got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("frame: has NaN or inf values")
        p = p.reshape(self._K, 3)
        t = self._t
        self._t += 1
        if t < self.calib:
            self._buf[t] = p
            if t < self.calib - 1:                  # the warm-up, as the batch path
                self._row[:] = _rows(self._buf[:t + 1], self.joints, self.rate, self.calib)[-1]
                return self._row
            # size and rest known: replay the kept frames (once), as the batch path sees them
            self._size = measure_size(self._buf, self.joints.names).size
            self._rest = self._buf[:, self.joints.right_hand].mean(axis=0)
            for s in range(self.calib):
                self._update(self._buf[s], s)
            return self._row
        self._update(p, t)
        return self._row


def confidence_level(prob, right, share) -> float:
    """The lowest probability in ``prob`` above which (inclusive) at least ``share`` of the
    predictions are ``right`` (inf when no such level: never confident)."""
    p, ok = np.asarray(prob, dtype=np.float64), np.asarray(right, dtype=bool)
    if p.size == 0:
        return math.inf
    order = np.argsort(-p, kind="stable")
    acc = np.cumsum(ok[order]) / np.arange(1, p.size + 1)
    good = np.flatnonzero(acc >= share)
    return float(p[order][good[-1]]) if good.size else math.inf


def combine_picks(proba, level, fallback, classes, fallback_classes=None) -> np.ndarray:
    """Per frame, the index (into ``classes``) of the evidence's most probable behaviour where
    its probability ``proba`` (T, C) reaches ``level``, else of ``fallback``'s pick (T,) indices
    into ``fallback_classes`` (default ``classes``; every one must be among ``classes``)."""
    proba = np.asarray(proba, dtype=np.float64)
    fallback = np.asarray(fallback)
    classes = list(classes)
    if proba.ndim != 2 or proba.shape[1] != len(classes):
        raise ValueError(f"proba: expected (frames, {len(classes)}), got shape {proba.shape}")
    if fallback.shape != (len(proba),):
        raise ValueError(f"fallback: expected ({len(proba)},) picks, got shape {fallback.shape}")
    fb_names = classes if fallback_classes is None else list(fallback_classes)
    missing = [c for c in fb_names if c not in classes]
    if missing:
        raise ValueError(f"fallback_classes: {missing} are not among the evidence's {classes}")
    to_ours = np.array([classes.index(c) for c in fb_names], dtype=np.int64)
    if len(fallback) and (fallback.min() < 0 or fallback.max() >= len(fb_names)):
        raise ValueError(f"fallback: picks must index the {len(fb_names)} fallback classes")
    sure = proba.max(axis=1) >= level
    return np.where(sure, np.argmax(proba, axis=1),
                    to_ours[fallback.astype(np.int64)])


def _fit_softmax(X, y, n_classes, l2, max_iter):
    """(W (d, C), b (C,), mean, scale) of the L2 multinomial logistic regression on X."""
    from scipy.optimize import minimize
    mu, sd = X.mean(axis=0), X.std(axis=0) + 1e-9
    Z = (X - mu) / sd
    n, d = Z.shape
    Y = np.eye(n_classes)[y]

    def loss(w):
        W = w[:d * n_classes].reshape(d, n_classes)
        lp = log_softmax(Z @ W + w[d * n_classes:], axis=1)
        G = (np.exp(lp) - Y) / n
        f = -np.sum(Y * lp) / n + 0.5 * l2 * np.sum(W ** 2) / n
        return f, np.r_[(Z.T @ G + l2 * W / n).ravel(), G.sum(axis=0)]
    r = minimize(loss, np.zeros(d * n_classes + n_classes), jac=True, method="L-BFGS-B",
                 options={"maxiter": int(max_iter)})
    return r.x[:d * n_classes].reshape(d, n_classes), r.x[d * n_classes:], mu, sd


def _trial_parts(trials, groups, what="trials"):
    """[(B, behaviour, active slice, group)] of Trial-like objects (``B``, ``behavior``,
    ``active`` (start, stop) or None, ``group``), checked."""
    trials = list(trials)
    if not trials:
        raise ValueError(f"{what}: empty")
    if groups is not None:
        groups = list(groups)
        if len(groups) != len(trials):
            raise ValueError(f"groups: {len(groups)} for {len(trials)} trials")
    out = []
    for k, tr in enumerate(trials):
        for field in ("B", "behavior"):
            if not hasattr(tr, field):
                raise ValueError(f"{what}[{k}]: has no {field!r} (a Trial: B, behavior, active)")
        T = len(np.asarray(tr.B))
        act = getattr(tr, "active", None)
        s, e = (0, T) if act is None else (max(0, min(int(act[0]), T)), max(0, min(int(act[1]), T)))
        if not s < e:
            raise ValueError(f"{what}[{k}]: active {act!r} is empty inside its {T} frames")
        g = groups[k] if groups is not None else getattr(tr, "group", None)
        out.append((tr.B, str(tr.behavior), slice(s, e), g))
    return out


class EvidenceRecognizer:
    """Behaviour recognition from the look-alike evidence (module docstring), a scikit-learn
    style estimator. Hyper-parameters: :data:`EVIDENCE_PARAMS`.

    ``fit(trials, groups=None, joint_names=None)``: ``trials`` Trial-like objects (``B`` the
    partner (T, K*3) in their own body frame, ``behavior``, ``active`` [start, stop) or None);
    ``groups`` one per trial (default each trial's ``group``), for the cross-fitted confidence;
    ``joint_names`` the partner's K joint names (default the first trial's
    ``world["B_joints"]``). Fitted: ``classes_`` (sorted behaviours), ``coef_`` (F, C),
    ``intercept_`` (C,), ``feature_mean_`` / ``feature_scale_`` (F,), ``joint_names_``,
    ``confidence_level_``, ``cross_fitted_``, ``held_out_frames_`` / ``held_out_accuracy_``
    (the cross-fitted predictions the level comes from), ``n_frames_`` (training frames).

    Per partner trial ``B``: ``predict_proba`` (T, C) per frame, causal; ``selection`` (T,)
    indices into ``classes_`` after the window and hysteresis; ``predict`` their names;
    ``confident`` (T,) frames at or above the level; ``score(trials)`` the share of active
    frames whose ``predict`` is the trial's behaviour. ``online()``: the same frame by frame
    (:class:`EvidenceOnline`)."""

    PARAMS = EVIDENCE_PARAMS

    def __init__(self, **params):
        spec = {p.name: p for p in self.PARAMS}
        unknown = sorted(set(params) - set(spec))
        if unknown:
            raise ValueError(f"EvidenceRecognizer: unknown parameter(s) {unknown}; known: {sorted(spec)}")
        for p in self.PARAMS:
            setattr(self, p.name, p.check(params.get(p.name, p.default)))

    def get_params(self) -> dict:
        return {p.name: getattr(self, p.name) for p in self.PARAMS}

    # -- features ----------------------------------------------------------------------
    def features(self, B, joint_names=None) -> np.ndarray:
        """:func:`evidence_features` of ``B`` with this recogniser's rate and calibration."""
        names = self.joint_names_ if joint_names is None else joint_names
        return evidence_features(B, names, self.rate, self.calib)

    def _fit_on(self, parts, feats, idx):
        X = np.concatenate([feats[i][parts[i][2]] for i in idx])
        y = np.concatenate([np.full(parts[i][2].stop - parts[i][2].start,
                                    self.classes_.index(parts[i][1])) for i in idx])
        return _fit_softmax(X, y, len(self.classes_), self.l2, self.max_iter)

    def fit(self, trials, groups=None, joint_names=None) -> "EvidenceRecognizer":
        trials = list(trials)
        parts = _trial_parts(trials, groups)
        if joint_names is None:
            world = getattr(trials[0], "world", None)
            if not world or "B_joints" not in world:
                raise ValueError("joint_names: not given and the first trial has no "
                                 "world['B_joints'] (the partner's joint names)")
            joint_names = world["B_joints"]
        self.joint_names_ = tuple(str(n) for n in joint_names)
        self.classes_ = sorted({p[1] for p in parts})
        feats = [evidence_features(p[0], self.joint_names_, self.rate, self.calib) for p in parts]
        every = list(range(len(parts)))
        W, b, mu, sd = self._fit_on(parts, feats, every)
        self.n_frames_ = int(sum(p[2].stop - p[2].start for p in parts))
        # cross-fitted confidence: each group predicted by a model that never saw it
        held_p, held_ok = [], []
        named = [p[3] for p in parts if p[3] is not None]
        for g in sorted(set(named), key=str):
            inner = [i for i in every if parts[i][3] != g]
            if len({parts[i][1] for i in inner}) < len(self.classes_):
                continue
            Wi, bi, mui, sdi = self._fit_on(parts, feats, inner)
            for i in every:
                if parts[i][3] != g:
                    continue
                lp = log_softmax(((feats[i][parts[i][2]] - mui) / sdi) @ Wi + bi, axis=1)
                held_p.append(np.exp(lp.max(axis=1)))
                held_ok.append(lp.argmax(axis=1) == self.classes_.index(parts[i][1]))
        self.coef_, self.intercept_, self.feature_mean_, self.feature_scale_ = W, b, mu, sd
        self.cross_fitted_ = bool(held_p)
        p = np.concatenate(held_p) if held_p else np.zeros(0)
        ok = np.concatenate(held_ok) if held_ok else np.zeros(0, dtype=bool)
        self.confidence_level_ = confidence_level(p, ok, self.confidence)
        self.held_out_frames_ = int(p.size)
        self.held_out_accuracy_ = float(ok.mean()) if ok.size else None
        return self

    # -- prediction --------------------------------------------------------------------
    def _check_fitted(self):
        if not hasattr(self, "coef_"):
            raise RuntimeError("EvidenceRecognizer: not fitted (call fit or from_arrays first)")

    def log_proba_features(self, F) -> np.ndarray:
        """(T, C) per-frame log-probabilities of evidence rows ``F`` (T, F)."""
        self._check_fitted()
        F = np.asarray(F, dtype=np.float64)
        if F.ndim != 2 or F.shape[1] != len(EVIDENCE_FEATURES):
            raise ValueError(f"evidence: expected (frames, {len(EVIDENCE_FEATURES)}), got {F.shape}")
        return log_softmax(((F - self.feature_mean_) / self.feature_scale_) @ self.coef_
                           + self.intercept_, axis=1)

    def predict_log_proba(self, B) -> np.ndarray:
        self._check_fitted()
        return self.log_proba_features(self.features(B))

    def predict_proba(self, B) -> np.ndarray:
        """(T, C) per-frame probabilities of partner trial ``B`` (causal)."""
        return np.exp(self.predict_log_proba(B))

    def select_log_proba(self, lp) -> np.ndarray:
        """(T,) the window-and-hysteresis selection of per-frame log-probabilities ``lp``."""
        lp = np.asarray(lp, dtype=np.float64)
        c = np.cumsum(np.vstack([np.zeros(lp.shape[1]), lp]), axis=0)
        ev = c[1:] - c[np.maximum(np.arange(1, len(lp) + 1) - self.window, 0)]
        sel = BehaviorSelector(self.hysteresis)
        return np.array([sel.update(e) for e in ev], dtype=np.int64)

    def selection(self, B) -> np.ndarray:
        return self.select_log_proba(self.predict_log_proba(B))

    def predict(self, B) -> np.ndarray:
        """(T,) the selected behaviour's name per frame (window and hysteresis, causal)."""
        self._check_fitted()
        return np.asarray(self.classes_, dtype=object)[self.selection(B)]

    def confident(self, proba) -> np.ndarray:
        """(T,) frames whose most probable behaviour reaches the cross-fitted level."""
        return np.asarray(proba).max(axis=1) >= self.confidence_level_

    def combine(self, B, fallback, fallback_classes=None) -> np.ndarray:
        """:func:`combine_picks` of this recogniser on partner trial ``B`` over ``fallback``."""
        return combine_picks(self.predict_proba(B), self.confidence_level_, fallback,
                             self.classes_, fallback_classes)

    def score(self, trials) -> float:
        """The share of the trials' active frames whose :meth:`predict` is their behaviour."""
        parts = _trial_parts(trials, None)
        right = frames = 0
        for B, beh, sl, _ in parts:
            right += int((self.predict(B)[sl] == beh).sum())
            frames += sl.stop - sl.start
        return right / frames

    def online(self) -> "EvidenceOnline":
        self._check_fitted()
        return EvidenceOnline(self)

    # -- model file --------------------------------------------------------------------
    def to_arrays(self) -> tuple[dict, dict]:
        """(arrays, info) for a model file: plain float arrays and a JSON-able dict."""
        self._check_fitted()
        arrays = {"coef": self.coef_, "intercept": self.intercept_,
                  "feature_mean": self.feature_mean_, "feature_scale": self.feature_scale_}
        lvl = self.confidence_level_
        info = {"params": self.get_params(), "classes": list(self.classes_),
                "joint_names": list(self.joint_names_), "features": list(EVIDENCE_FEATURES),
                "confidence_level": None if math.isinf(lvl) else float(lvl),
                "cross_fitted": self.cross_fitted_, "held_out_frames": self.held_out_frames_,
                "held_out_accuracy": self.held_out_accuracy_, "n_frames": self.n_frames_}
        return arrays, info

    @classmethod
    def from_arrays(cls, arrays: dict, info: dict) -> "EvidenceRecognizer":
        """A fitted recogniser from :meth:`to_arrays`' output, validated (ValueError naming
        the array or entry)."""
        if not isinstance(info, dict):
            raise ValueError(f"evidence info: expected a dict, got {type(info).__name__}")
        for key in ("params", "classes", "joint_names", "features", "confidence_level"):
            if key not in info:
                raise ValueError(f"evidence info: missing '{key}'")
        if list(info["features"]) != list(EVIDENCE_FEATURES):
            raise ValueError(f"evidence info 'features': {info['features']} are not this "
                             f"version's {list(EVIDENCE_FEATURES)}")
        if not isinstance(info["params"], dict):
            raise ValueError("evidence info 'params': expected a dict")
        self = cls(**info["params"])
        classes = info["classes"]
        if (not isinstance(classes, list) or len(classes) < 1 or
                not all(isinstance(c, str) for c in classes) or classes != sorted(set(classes))):
            raise ValueError(f"evidence info 'classes': expected sorted distinct names, got {classes!r}")
        self.classes_ = list(classes)
        self.joint_names_ = tuple(str(n) for n in info["joint_names"])
        EvidenceJoints(self.joint_names_)           # the joints the evidence reads are there
        F, C = len(EVIDENCE_FEATURES), len(classes)
        self.coef_ = read_array(arrays, "coef", (F, C))
        self.intercept_ = read_array(arrays, "intercept", (C,))
        self.feature_mean_ = read_array(arrays, "feature_mean", (F,))
        self.feature_scale_ = read_array(arrays, "feature_scale", (F,))
        if not np.all(self.feature_scale_ > 0):
            raise ValueError("array 'feature_scale' has values <= 0")
        lvl = info["confidence_level"]
        if lvl is not None and not (isinstance(lvl, (int, float)) and 0.0 <= lvl <= 1.0):
            raise ValueError(f"evidence info 'confidence_level': expected a probability or null, "
                             f"got {lvl!r}")
        self.confidence_level_ = math.inf if lvl is None else float(lvl)
        self.cross_fitted_ = bool(info.get("cross_fitted", lvl is not None))
        self.held_out_frames_ = int(info.get("held_out_frames", 0))
        self.held_out_accuracy_ = info.get("held_out_accuracy")
        self.n_frames_ = int(info.get("n_frames", 0))
        return self


class EvidenceOnline:
    """An :class:`EvidenceRecognizer` frame by frame, equal to its batch path: ``step(frame)``
    -> (the frame's probabilities (C,), the window-and-hysteresis selection, the evidence's own
    pick or -1 when below the confidence level). O(1) per frame: the window is a ring of
    running sums (the batch path's cumulative sums), the softmax of one row."""

    def __init__(self, rec: EvidenceRecognizer):
        self.rec = rec
        self.stream = EvidenceStream(rec.joint_names_, rec.rate, rec.calib)
        C = len(rec.classes_)
        self._ring = np.zeros((rec.window + 1, C))    # running sums of the last window+1 frames
        self.selector = BehaviorSelector(rec.hysteresis)
        self._z = np.zeros(len(EVIDENCE_FEATURES))
        self.reset()

    def reset(self) -> None:
        self.stream.reset()
        self.selector.reset()
        self._ring[:] = 0.0
        self._t = 0

    def step(self, frame) -> tuple:
        rec, row = self.rec, self.stream.step(frame)
        z = np.subtract(row, rec.feature_mean_, out=self._z)
        z /= rec.feature_scale_
        lp = z @ rec.coef_
        lp += rec.intercept_
        lp -= lp.max()
        lp -= math.log(np.exp(lp).sum())
        # running sums c[t + 1] = c[t] + lp (the batch path's cumsum); the window's sum is
        # c[t + 1] - c[t + 1 - window] (c[0] = 0), both still in the ring of window + 1
        n, t = self._ring.shape[0], self._t
        self._t += 1
        now = self._ring[t % n] + lp
        self._ring[(t + 1) % n] = now
        past = self._ring[max(t + 1 - rec.window, 0) % n]
        sel = self.selector.update(now - past)
        proba = np.exp(lp)
        best = int(np.argmax(lp))
        return proba, sel, best if proba[best] >= rec.confidence_level_ else -1
