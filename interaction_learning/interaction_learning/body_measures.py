"""A person's body measures on a real capture: which joint is which (the usual spellings of
pelvis, shoulders, elbows across trackers), a body size from several segments checked against
each other (:func:`measure_size`), and a rest posture with a confidence (:func:`measure_rest`).

Both refuse rather than guess: a person whose segments disagree is not scaled, a person who is
not still at the start gets no rest of their own, and the reports say who and why. The features
that use them: :mod:`interaction_learning.features` (``size_normalised``, ``rest_own``,
``rest_partner``); the measurements behind the thresholds: doc/new_partners.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PELVIS_NAMES", "side_joint", "REFERENCE_SIZE_M", "SIZE_FRAMES", "RestEstimate",
           "measure_rest", "rest_track", "rest_report", "describe_rest_report", "rest_fallback",
           "REST_FRAMES", "REST_SPREAD_M", "REST_STEP_M", "idle_joints", "hold_mask"]

# Pelvis names of the supported skeletons, tried in this order (case-insensitive).
PELVIS_NAMES = ("pelvis", "waist", "hips", "hip", "spinebase", "hipcenter", "spine_base",
                "hip_center")



def _find(names, candidates):
    low = [str(n).lower() for n in names]
    for c in candidates:
        if c in low:
            return low.index(c)
    return None


def side_joint(names, part: str, side: str):
    """Index of the ``side`` ('left'/'right') ``part`` (e.g. 'shoulder') joint under the usual
    spellings (left_shoulder, LeftShoulder, ShoulderLeft, SHOULDER_LEFT, LShoulder), or None."""
    s = side.lower()
    short = s[0]
    for i, n in enumerate(names):
        low = str(n).lower().replace("_", "").replace(" ", "")
        if low in (f"{s}{part}", f"{part}{s}", f"{short}{part}"):
            return i
    return None


# Reference body size (m): shoulder width + neck-pelvis height of the NuiSI people at rest
# (0.30 + 0.52 v1, 0.32-0.34 + 0.55 v2). Normalised features are in "metres of a person of this
# size", so the models' absolute hyper-parameters (covariance floors, ridge in metres) keep
# their meaning.
REFERENCE_SIZE_M = 0.85
# The first model-rate frames over which a person's size is measured (0.5 s at 10 Hz): a
# median over them, causal (frame t uses the frames up to t), frozen after them.
SIZE_FRAMES = 5

# -- a body size that holds on depth-camera skeletons ----------------------------------------
# Segment lengths of the REFERENCE_SIZE_M person (NuiSI at rest, medians over both people of
# every recording): each measured segment gives its own estimate of the size, and the
# estimates must agree before anything is scaled.
SIZE_SEGMENTS = (
    # (name, (first joint part, side or None), (second joint part, side or None), length m)
    ("shoulder_width", ("shoulder", "left"), ("shoulder", "right"), 0.31),
    ("upper_arm_left", ("shoulder", "left"), ("elbow", "left"), 0.28),
    ("upper_arm_right", ("shoulder", "right"), ("elbow", "right"), 0.28),
    ("head_chest", ("head", None), ("chest", None), 0.46),
    ("neck_pelvis", ("neck", None), ("pelvis", None), 0.55),
)
# A segment's frames are stable where its length is within this fraction of its median over
# the calibration frames; a segment stable on fewer than SIZE_MIN_STABLE of them is left out
# (a turning torso narrows the shoulders, a lost hand shortens the arm).
SIZE_STABLE_TOL = 0.10
SIZE_MIN_STABLE = 0.6
# The segments' size estimates agree when each is within this fraction of their median.
SIZE_AGREE_TOL = 0.12
_JOINT_PARTS = {
    # (part, side) -> spellings of the joint, tried in order. The shoulder is the upper arm's
    # root (BVH LeftArm, KTH LUArm; their "shoulder" is the clavicle).
    "shoulder": ("uarm", "upperarm", "arm", "shoulder"),
    "elbow": ("farm", "forearm", "elbow", "lowerarm"),
}
_CENTRE_PARTS = {
    "head": ("head",),
    "chest": ("spine_chest", "spinechest", "chest", "torso", "spine_shoulder", "spine1",
              "spine2"),
    "neck": ("neck", "spine_shoulder", "spineshoulder", "neck1", "shouldercenter",
             "shoulder_center"),
    "pelvis": PELVIS_NAMES,
}


def _segment_joints(names, spec):
    part, side = spec
    if side is None:
        return _find(names, _CENTRE_PARTS[part])
    for spelling in _JOINT_PARTS[part]:
        i = side_joint(names, spelling, side)
        if i is not None:
            return i
    return None


@dataclass(frozen=True)
class SizeEstimate:
    """What :func:`measure_size` found: ``size`` (m; REFERENCE_SIZE_M when ``scaled`` is
    False: nothing is rescaled), ``scaled``, ``confidence`` in [0, 1], ``used`` {segment:
    size estimate m} (the agreeing segments), ``left_out`` {segment: why}, and ``reason``
    (one line: what was measured and why it scales or not)."""
    size: float
    scaled: bool
    confidence: float
    used: dict
    left_out: dict
    reason: str

    @property
    def factor(self) -> float:
        """REFERENCE_SIZE_M / size: the factor the features are multiplied by (1 unscaled)."""
        return REFERENCE_SIZE_M / self.size


def measure_size(positions, joint_names, stable_tol=SIZE_STABLE_TOL, agree_tol=SIZE_AGREE_TOL,
                 min_stable=SIZE_MIN_STABLE) -> SizeEstimate:
    """A person's body size from several rigid segments (:data:`SIZE_SEGMENTS`: shoulder width,
    both upper arms, head-chest, neck-pelvis, whichever the skeleton has) over calibration
    frames ``positions`` (T, J, 3) or (J, 3), any rigid frame (only distances count).

    Each segment is measured over the frames where it is stable (its length within
    ``stable_tol`` of its median; a segment stable on under ``min_stable`` of the frames is
    left out) and gives its own estimate of the size (its length over its reference share of
    :data:`REFERENCE_SIZE_M`). The estimates are checked against each other: those within
    ``agree_tol`` of their median agree. The size is their median when at least two segments
    agree and they are at least two thirds of the measured ones; otherwise the person is NOT
    scaled (``scaled`` False, size = REFERENCE_SIZE_M: metres as measured), and ``reason``
    says which segments disagreed. A single segment is never trusted alone, and there is no
    fallback on a posture-dependent spread of the joints."""
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim == 2:
        p = p[None]
    if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != len(joint_names) or len(p) == 0:
        raise ValueError(f"measure_size needs (T, J, 3) positions for {len(joint_names)} joints, "
                         f"got shape {np.shape(positions)}")
    est, left_out = {}, {}
    for name, a, b, ref in SIZE_SEGMENTS:
        i, j = _segment_joints(joint_names, a), _segment_joints(joint_names, b)
        if i is None or j is None or i == j:
            continue
        length = np.linalg.norm(p[:, i] - p[:, j], axis=1)
        length = length[np.isfinite(length)]
        if length.size == 0:
            left_out[name] = "not finite"
            continue
        med = float(np.median(length))
        if not med > 1e-3:
            left_out[name] = f"length {med:.3f} m"
            continue
        stable = np.abs(length - med) <= stable_tol * med
        if stable.mean() < min_stable:
            left_out[name] = f"unstable ({100 * stable.mean():.0f} % of frames within {100 * stable_tol:.0f} %)"
            continue
        est[name] = REFERENCE_SIZE_M * float(np.median(length[stable])) / ref
    measured = ", ".join(f"{k} {v:.2f}" for k, v in est.items()) or "none"
    if len(est) < 2:
        why = ("one segment cannot be checked against another" if est else
               "no segment of " + ", ".join(n for n, *_ in SIZE_SEGMENTS) + " measurable")
        return SizeEstimate(REFERENCE_SIZE_M, False, 0.0, {}, dict(left_out, **{k: "alone" for k in est}),
                            f"not scaled: {why} (measured: {measured})")
    m = float(np.median(list(est.values())))
    agree = {k: v for k, v in est.items() if abs(v / m - 1.0) <= agree_tol}
    for k in est:
        if k not in agree:
            left_out[k] = f"disagrees ({est[k]:.2f} m against {m:.2f} m)"
    if len(agree) < 2 or 3 * len(agree) < 2 * len(est):
        return SizeEstimate(REFERENCE_SIZE_M, False, 0.0, {}, left_out,
                            f"not scaled: the segments disagree (size estimates {measured} m)")
    size = float(np.median(list(agree.values())))
    spread = max(abs(v / size - 1.0) for v in agree.values())
    confidence = len(agree) / len(est) * max(0.0, 1.0 - spread / agree_tol)
    out = ", ".join(f"{k} ({why})" for k, why in left_out.items())
    return SizeEstimate(size, True, float(confidence), agree, left_out,
                        f"size {size:.3f} m from {', '.join(agree)}" + (f"; left out {out}" if out else ""))


def size_report(estimates) -> dict:
    """What a set of :class:`SizeEstimate` found, for the model file and the log: the segments
    that agreed (with how many people), those left out (and how often), the people left
    unscaled."""
    used, out = {}, {}
    for e in estimates:
        for k in e.used:
            used[k] = used.get(k, 0) + 1
        for k in e.left_out:
            out[k] = out.get(k, 0) + 1
    return {"people": len(estimates), "unscaled": sum(not e.scaled for e in estimates),
            "segments_used": used, "segments_left_out": out}


def describe_size_report(rep, who="") -> str:
    """One line of a :func:`size_report`."""
    used = ", ".join(f"{k} {n}" for k, n in rep["segments_used"].items()) or "none"
    out = ", ".join(f"{k} {n}" for k, n in rep["segments_left_out"].items()) or "none"
    return (f"size normalisation{' of ' + who if who else ''}: {rep['people'] - rep['unscaled']} "
            f"of {rep['people']} people scaled; segments used (people): {used}; left out: {out}")


__all__ += ["SizeEstimate", "measure_size", "SIZE_SEGMENTS", "size_report", "describe_size_report"]


# -- a rest posture with a confidence ------------------------------------------------------------
# The calibration frames searched for a still window (model-rate frames): the first
# SIZE_FRAMES only. A later still window was measured worse (CMU's walking start finds one
# mid-walk, doc/new_partners.md); a start that is not still is refused instead.
REST_FRAMES = 5
# A window of SIZE_FRAMES frames is still when no joint is further than REST_SPREAD_M from its
# mean over the window and no joint moves more than REST_STEP_M between two frames of it
# (0.3 m, 0.25 m a model frame = 2.5 m/s at 10 Hz). They are set on the development sets:
# the first half second of NuiSI's segmented repetitions, whose interaction starts at frames
# 0-5, moves up to 0.29 m / 0.25 m a frame and is a rest by their premise; a person walking
# in (CMU) moves 0.34-0.44 m and is refused. What they cannot see is a slow posture in the
# middle of an interaction (KTH's second half: 0.06 m): a trial that marks its ``active``
# part and is active from its first frame has no frames before the interaction, and is
# refused for that.
REST_SPREAD_M = 0.30
REST_STEP_M = 0.25


@dataclass(frozen=True)
class RestEstimate:
    """What :func:`measure_rest` found: ``rest`` (D,) the mean posture of the first still
    window, or None (refused: no rest is taken from this person), ``still``, ``window``
    (first, last + 1 frame) or None, ``end`` (the frame at which the rest is known: the
    window's last), ``spread`` / ``step`` m (of the chosen window; of the stillest one when
    refused), ``reason`` (one line) and ``no_frame_before`` (refused because the marked
    interaction starts at the first frame: no frame of the trial is a rest, not even
    provisionally)."""
    rest: np.ndarray | None
    still: bool
    window: tuple | None
    spread: float
    step: float
    reason: str
    no_frame_before: bool = False

    @property
    def end(self) -> int | None:
        return None if self.window is None else self.window[1] - 1


def measure_rest(X, window=SIZE_FRAMES, frames=REST_FRAMES, before=None,
                 spread_tol=REST_SPREAD_M, step_tol=REST_STEP_M) -> RestEstimate:
    """A person's rest posture from their calibration frames ``X`` (T, J*3) (body-frame
    features, metres): the mean of the **first** window of ``window`` frames within the first
    ``frames`` (default: that one window) that is still (every joint within ``spread_tol`` m
    of its window mean, no step over ``step_tol`` m between frames). The first, not the stillest: a still start gives the
    mean of the first frames exactly (the rest of before), and the choice is causal (known at
    the window's last frame, online as offline). ``before``: the frame where the trial's
    interaction (``active``) starts, when it is marked; 0 refuses (no frame before the
    interaction is a rest). Refused (no still window): ``rest`` None; the caller falls back
    (:meth:`FeatureTransform.causal_stats`), never silently (``reason``)."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] % 3 or len(X) == 0:
        raise ValueError(f"measure_rest needs (T, J*3) features, got shape {X.shape}")
    w = max(1, min(int(window), len(X)))
    if before is not None and int(before) <= 0:
        return RestEstimate(None, False, None, float("nan"), float("nan"),
                            "refused: active from the first frame (no frame before the interaction)",
                            no_frame_before=True)
    F = X[:max(w, min(int(frames), len(X)))].reshape(-1, X.shape[1] // 3, 3)
    win = np.lib.stride_tricks.sliding_window_view(F, w, axis=0)          # (S, J, 3, w)
    mean = win.mean(axis=3, keepdims=True)
    spread = np.sqrt(((win - mean) ** 2).sum(axis=2)).max(axis=(1, 2))     # (S,)
    steps = (np.sqrt((np.diff(win, axis=3) ** 2).sum(axis=2)).max(axis=(1, 2)) if w > 1
             else np.zeros(len(win)))
    ok = (spread <= spread_tol) & (steps <= step_tol) & np.isfinite(spread)
    if not ok.any():
        s = int(np.nanargmin(spread)) if np.isfinite(spread).any() else 0
        return RestEstimate(None, False, None, float(spread[s]), float(steps[s]),
                            f"refused: no still {w}-frame window in the first {len(F)} frames "
                            f"(stillest: spread {spread[s]:.2f} m, step {steps[s]:.2f} m; "
                            f"limits {spread_tol:.2f} / {step_tol:.2f} m)")
    s = int(np.argmax(ok))
    return RestEstimate(X[s:s + w].mean(axis=0), True, (s, s + w), float(spread[s]),
                        float(steps[s]), f"rest from frames {s}-{s + w - 1} (spread "
                                         f"{spread[s]:.2f} m, step {steps[s]:.2f} m)")


def rest_track(X, est: RestEstimate, fallback, window=SIZE_FRAMES) -> np.ndarray:
    """The rest posture known at each frame (T, D), causal: the mean of the frames so far on
    the first ``window`` - 1 frames (provisional, as the rest of before), from the chosen
    window's last frame on its mean; before that, and for a refused person throughout,
    ``fallback`` (D,) (the trained people's mean rest; zeros: no rest). A trial refused for
    having no frame before the interaction gets ``fallback`` from its first frame."""
    X = np.asarray(X, dtype=np.float64)
    T, D = X.shape
    out = np.empty((T, D))
    out[:] = np.asarray(fallback, dtype=np.float64).reshape(1, -1) if fallback is not None else 0.0
    if not est.no_frame_before:
        k = min(max(1, int(window)) - 1, T)
        out[:k] = np.cumsum(X[:k], axis=0) / np.arange(1, k + 1)[:, None]
    if est.still:
        out[est.end:] = est.rest
    return out


def rest_report(estimates) -> dict:
    """What a set of :class:`RestEstimate` found, for the model file and the log: how many
    people, how many refused, and why (the reasons' first words, counted)."""
    why = {}
    for e in estimates:
        if not e.still:
            k = e.reason.split(":", 1)[1].split("(")[0].strip()
            why[k] = why.get(k, 0) + 1
    return {"people": len(estimates), "refused": sum(not e.still for e in estimates),
            "why": why}


def describe_rest_report(rep, who="", fallback="the trained people's mean rest") -> str:
    """One line of a :func:`rest_report`."""
    why = ", ".join(f"{k} {n}" for k, n in rep["why"].items())
    return (f"rest posture{' of ' + who if who else ''}: {rep['people'] - rep['refused']} of "
            f"{rep['people']} people still at the start"
            + (f"; refused {rep['refused']} ({why}): they get {fallback}" if rep["refused"] else ""))


def describe_one_person(size=None, rest=None, has_fallback=False) -> str | None:
    """One line on one person's frozen :class:`SizeEstimate` and :class:`RestEstimate` (either
    None: not measured): which segments gave the size or why they are not scaled, whether the
    rest was taken or refused and what is subtracted instead; None when neither is given."""
    parts = []
    if size is not None:
        parts.append(f"size {size.size:.3f} m ({size.reason})" if size.scaled
                     else f"not scaled ({size.reason})")
    if rest is not None:
        if rest.rest is not None:
            parts.append(f"rest taken from frames {rest.window[0]}-{rest.window[1] - 1}")
        else:
            instead = ("the trained partners' mean rest is subtracted instead" if has_fallback
                       else "no rest is subtracted")
            parts.append(f"rest refused ({rest.reason}): {instead}")
    return "; ".join(parts) or None


def rest_fallback(estimates) -> np.ndarray | None:
    """The rest a refused person gets: the mean rest of the still people (None when nobody is
    still: then no rest is subtracted from anyone, the option cannot be learnt)."""
    still = [e.rest for e in estimates if e.still]
    return np.mean(still, axis=0) if still else None


# -- idle joints held at the own rest ---------------------------------------------------------
def idle_joints(demos_n, actives, threshold) -> dict:
    """{behaviour: [joint index]}: the joints whose normalised answer (with ``rest_own`` the
    displacement from the person's own rest) has an RMS under ``threshold`` m over the
    behaviour's training trials' active frames (``actives`` {behaviour: [(start, end) or
    None]}): the joints the behaviour does not use."""
    out = {}
    for b, trials in demos_n.items():
        acts = list((actives or {}).get(b) or [None] * len(trials))
        rows = [np.asarray(A)[slice(*act) if act else slice(None)]
                for (A, _), act in zip(trials, acts)]
        X = np.concatenate(rows).reshape(-1, rows[0].shape[1] // 3, 3)
        rms = np.sqrt(np.mean(np.sum(X ** 2, axis=2), axis=0))
        out[b] = [int(j) for j in np.flatnonzero(rms < float(threshold))]
    return out


def hold_mask(idle, behaviors, joint_names) -> np.ndarray:
    """(H, J*3) of 1 (answered) and 0 (held at the own rest) per behaviour of ``behaviors``
    (the library's order: a selection index picks its row), from ``idle`` {behaviour: [joint
    names or indices]} (``idle_joints`` in a model file)."""
    names = list(joint_names)
    keep = np.ones((len(behaviors), 3 * len(names)))
    for h, b in enumerate(behaviors):
        for j in idle.get(b, ()):
            k = j if isinstance(j, (int, np.integer)) else names.index(j)
            keep[h, 3 * k:3 * k + 3] = 0.0
    return keep

