"""Position features: 3-D joints in each person's own body frame, flattened (T, J*3), metres.

The body frame of a person is fixed at the first frame of a trial (or of an online stream) and
then held, so the features keep the person's translation and turning during the interaction:

* origin: the pelvis at the first frame (the first joint found of :data:`PELVIS_NAMES`, e.g.
  Nuitrack's ``waist``, KTH's ``hip``, BVH ``Hips``, k4abt ``PELVIS``), else the centroid of all
  joints at the first frame;
* z: up (the world's +z; every importer delivers z-up positions);
* x: horizontal, towards the partner when both people are in one world frame (the horizontal
  direction from this person's origin to the partner's origin at the first frame, as in KTH
  and CMU); otherwise -- NuiSI, where each person is in their own sensor frame -- the body's
  forward direction at the first frame: horizontal, perpendicular to the shoulder line
  (right -> left shoulder, hips when there are no shoulders), pointing to the front. In a
  face-to-face interaction the front is where the partner is, so both definitions agree;
* y = z x x (the person's left when x points forward).

Everything is vectorised numpy with no rclpy: :func:`body_frame` once, then
:meth:`BodyFrame.apply` per frame (shape (J, 3)) or per trial (shape (T, J, 3)) -- the online
ingest node and training call the same code.

Person-invariant options (:class:`FeatureTransform`, ``feature_options`` in model files, the
``train`` / ``evaluate`` flags ``--[no-]size-normalised``, ``--[no-]rest-own``,
``--[no-]rest-partner``, ``--[no-]rest-relative`` (both sides), ``--[no-]partner-in-my-frame``,
``--hold-idle``, ``--[no-]recalibrate`` (the answers, :mod:`.recalibration`),
``--[no-]velocity``; their catalogue and check: :mod:`.feature_options`). The command-line
tools default to :data:`DEFAULT_POSITION_OPTIONS` for position features; the library functions and :class:`FeatureTransform` default to off = the
body-frame metres above (an absent ``feature_options`` in a model file means those).

* Size (:func:`measure_size`): several rigid segments (shoulder width, both upper arms,
  head-chest, neck-pelvis, whichever the skeleton has) over the first frames, each over the
  frames where it is stable, checked against each other; a person whose segments disagree is
  not scaled, and the model file (``size_report``) and the log say which segments were used
  and who was left unscaled. Features in metres of a :data:`REFERENCE_SIZE_M` person, answers
  rescaled to the controlled person's size.
* Rest posture, per side: ``rest_own`` subtracts the controlled person's own posture on the
  first frames from their joints and adds it back to the answers (the answer is their
  displacement from where they hold themselves); ``rest_partner`` subtracts the partner's
  from the model's input. The rest is the mean of the first frames when they are still
  (:func:`measure_rest`); a person who moves there, or whose marked interaction starts at
  the first frame, is refused and gets the trained people's mean rest (nobody still in
  training: no rest for anyone), and the model file (``rest_report``) and the log say so.
* ``partner_in_my_frame`` (both people in one world frame): the model's partner input is the
  partner in the controlled person's body frame (B's partner-relative half,
  :func:`with_partner_relative`), for every method.

Which of them are the defaults, and the measurements behind the choice: doc/new_partners.md
(``python -m studies.strangers_protocol``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BodyFrame", "body_frame", "position_features", "PELVIS_NAMES", "side_joint",
           "feature_names"]

from .body_measures import (  # noqa: E402  (re-exported: the features' one source)
    PELVIS_NAMES, REFERENCE_SIZE_M, REST_FRAMES, REST_SPREAD_M, REST_STEP_M, SIZE_FRAMES,
    RestEstimate, SizeEstimate, _find, describe_one_person, describe_rest_report,
    describe_size_report,
    measure_rest, measure_size, rest_fallback, rest_report, rest_track, side_joint,
    size_report, idle_joints, hold_mask)
from .feature_options import (  # noqa: E402  (re-exported: the features' one source)
    DEFAULT_POSITION_OPTIONS, FEATURE_OPTIONS, _TRANSFORM_KEYS, check_feature_options,
    feature_channels)

@dataclass(frozen=True)
class BodyFrame:
    """A rigid frame: ``origin`` (3,) in world coordinates and ``rotation`` (3, 3) whose rows
    are the frame's x, y, z axes in world coordinates (so local = (p - origin) @ rotation.T)."""
    origin: np.ndarray
    rotation: np.ndarray

    def apply(self, positions) -> np.ndarray:
        """World positions (..., J, 3) -> flattened body-frame features (..., J*3)."""
        p = np.asarray(positions, dtype=np.float64)
        local = (p - self.origin) @ self.rotation.T
        return local.reshape(p.shape[:-2] + (p.shape[-2] * 3,))

    def inverse(self, features, n_joints: int | None = None) -> np.ndarray:
        """Flattened body-frame features (..., J*3) -> world positions (..., J, 3)."""
        f = np.asarray(features, dtype=np.float64)
        local = f.reshape(f.shape[:-1] + (-1, 3))
        return local @ self.rotation + self.origin

    def to_dict(self) -> dict:
        return {"origin": self.origin.tolist(), "rotation": self.rotation.tolist()}


def _horizontal_unit(v):
    h = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(h)
    return h / n if n > 1e-9 else None


def body_frame(first_positions, joint_names, partner_first_positions=None) -> BodyFrame:
    """The body frame (see the module docstring) of one person from their first frame
    ``first_positions`` (J, 3) world, z up. ``partner_first_positions`` (K, 3): the partner's
    first frame when both are in one world frame (x then points towards the partner)."""
    p = np.asarray(first_positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] != len(joint_names):
        raise ValueError(f"body_frame needs (J, 3) positions for {len(joint_names)} joints, "
                         f"got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("body_frame: the first frame has NaN or inf positions")
    k = _find(joint_names, PELVIS_NAMES)
    origin = p[k].copy() if k is not None else p.mean(axis=0)
    x = None
    if partner_first_positions is not None:
        q = np.asarray(partner_first_positions, dtype=np.float64)
        x = _horizontal_unit(q.mean(axis=0) - p.mean(axis=0))
    if x is None:
        for part in ("shoulder", "hip", "upleg", "arm"):
            i, j = side_joint(joint_names, part, "left"), side_joint(joint_names, part, "right")
            if i is not None and j is not None:
                left = _horizontal_unit(p[i] - p[j])
                if left is not None:
                    x = np.cross(left, [0.0, 0.0, 1.0])   # forward = left x up
                    break
    if x is None:
        x = np.array([1.0, 0.0, 0.0])   # no partner, no left/right pair: keep the world's x
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    return BodyFrame(origin=origin, rotation=np.stack([x, y, z]))


def position_features(positions, joint_names, partner_positions=None, frame: BodyFrame | None = None):
    """(T, J, 3) world positions, z up -> ((T, J*3) body-frame features, the BodyFrame).

    ``partner_positions`` (T, K, 3), only when both people share one world frame: x then points
    towards the partner at the first frame. ``frame``: use this frame instead (online: the
    frame fixed at the stream's first frame)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[2] != 3:
        raise ValueError(f"positions must be (T, J, 3), got shape {p.shape}")
    if frame is None:
        frame = body_frame(p[0], joint_names,
                           None if partner_positions is None else np.asarray(partner_positions)[0])
    return frame.apply(p), frame


def feature_names(joint_names):
    """Names of the flattened features, ``"<joint>.x|y|z"`` in order."""
    return [f"{j}.{a}" for j in joint_names for a in "xyz"]


# -- person-invariant features (size normalisation, rest posture, velocity channels) ----------
__all__ += ["FeatureTransform", "FEATURE_OPTIONS", "check_feature_options",
            "feature_channels", "REFERENCE_SIZE_M", "transform_demos", "DEFAULT_POSITION_OPTIONS"]
__all__ += ["RestEstimate", "SizeEstimate", "measure_size", "size_report", "describe_size_report",
            "measure_rest", "rest_track", "rest_report", "describe_rest_report", "rest_fallback",
            "interaction_start", "REST_FRAMES", "REST_SPREAD_M", "REST_STEP_M", "idle_joints",
            "hold_mask"]


class FeatureTransform:
    """Person-invariant position features of one trial or stream, ``fit``/``transform``/
    ``inverse_transform`` style. Input: body-frame features (T, J*3) metres (the output of
    :func:`position_features`), partner B and controlled person A.

    * ``size_normalised``: B -> B * REFERENCE_SIZE_M / size_B and A -> A * REFERENCE_SIZE_M /
      size_A, sizes from :func:`measure_size` over each person's first :data:`SIZE_FRAMES`
      frames (factor 1 where the segments disagree); predictions are mapped back with the
      controlled person's size.
    * ``rest_own`` / ``rest_partner``: the controlled person's (A) / the partner's (B) joints
      relative to their own posture on the first :data:`SIZE_FRAMES` frames (their mean, when
      they are still there: :func:`measure_rest`; otherwise the fallback the caller gives, the
      trained people's mean rest), so a person's habitual stance is not read as motion;
      predictions add the controlled person's rest posture back (``rest_own``).
      ``rest_relative``: both.
    * ``partner_in_my_frame``: B arrives as [partner in their own frame, partner in the
      controlled person's frame] and the model's input is made of the second half.
    * ``velocity``: B gets extra channels, its per-frame difference (normalised units per
      frame, 0 on the first frame), appended after the positions.
    * ``partner_relative``: B's second half, the partner in the controlled person's
      frame (:func:`with_partner_relative`), passes through unchanged, in metres: the contact
      model measures distances between the two people with it; the model sees only the first
      half, the partner in their own frame, transformed as above.

    The first-frame statistics are causal (frame t < SIZE_FRAMES uses the frames up to t) and
    then frozen, so the batch transform of a trial and the streaming one (:meth:`step_b`, the
    inference engine) give identical values. Offline (evaluation) the answer is mapped back
    with the test person's own first-frame size and rest posture (their calibration frames);
    at run time with the ones recorded at training (the mean of the trained controlled
    people: ``size_a`` / ``rest_a`` in the model's ``feature_options``).

    Measured effect of each choice: doc/new_partners.md."""

    def __init__(self, size_normalised=False, velocity=False, rest_relative=False,
                 size_frames=SIZE_FRAMES, partner_relative=False, rest_own=False,
                 rest_partner=False, partner_in_my_frame=False):
        self.size_normalised = bool(size_normalised)
        self.velocity = bool(velocity)
        self.rest_relative = bool(rest_relative)
        self.rest_own = bool(rest_own)
        self.rest_partner = bool(rest_partner)
        self.partner_in_my_frame = bool(partner_in_my_frame)
        self.size_frames = int(size_frames)
        self.partner_relative = bool(partner_relative)
        if self.partner_relative and self.velocity:
            raise ValueError("FeatureTransform: partner_relative cannot be combined with velocity")
        # streaming: the rest of a partner whose start is not still (the model's rest_b)
        self.rest_fallback_b = None
        self.reset()

    @classmethod
    def from_options(cls, options):
        o = check_feature_options(options)
        return cls(**{k: v for k, v in o.items() if k in _TRANSFORM_KEYS + ("partner_relative",)})

    @property
    def rest_a(self) -> bool:
        """The controlled person's own rest is subtracted from A and added back to answers."""
        return self.rest_relative or self.rest_own

    @property
    def rest_b(self) -> bool:
        """The partner's rest is subtracted from the model's partner input."""
        return self.rest_relative or self.rest_partner

    @property
    def active(self) -> bool:
        return (self.size_normalised or self.velocity or self.rest_a or self.rest_b
                or self.partner_in_my_frame)

    @property
    def two_halves(self) -> bool:
        """B arrives as [partner in their own frame, partner in the controlled person's frame]."""
        return self.partner_relative or self.partner_in_my_frame

    # -- first-frame statistics ----------------------------------------------------------
    def causal_stats(self, X, joint_names, rest=None, before=None, fallback=None):
        """(scale (T, 1), rest (T, D)): the factor REFERENCE_SIZE_M / size (:func:`measure_size`;
        1 where the segments disagree) and the rest posture known at each frame
        (:func:`measure_rest`, :func:`rest_track`; 1 and 0 when the option is off). ``rest``:
        subtract the rest posture (default: the A side's); ``before``: the frame where the
        trial's interaction starts, if marked; ``fallback`` (D,): the rest of a refused person
        (None: no rest is subtracted from them)."""
        X = np.asarray(X, dtype=np.float64)
        rest_on = self.rest_a if rest is None else bool(rest)
        T, D = X.shape
        scale, rest = np.ones((T, 1)), np.zeros((T, D))
        k = max(1, min(self.size_frames, T))
        if self.size_normalised:
            for t in range(k):
                scale[t] = measure_size(X[:t + 1].reshape(t + 1, -1, 3), joint_names).factor
            scale[k:] = scale[k - 1]
        if rest_on:
            rest = rest_track(X, self.rest_estimate(X, before), fallback, self.size_frames)
        return scale, rest

    def size_estimate(self, X, joint_names) -> SizeEstimate:
        """The frozen :class:`SizeEstimate` of the person in X (body-frame features (T, J*3))
        over the first ``size_frames`` frames."""
        X = np.asarray(X, dtype=np.float64)
        k = max(1, min(self.size_frames, len(X)))
        return measure_size(X[:k].reshape(k, -1, 3), joint_names)

    def size(self, X, joint_names) -> float:
        """The frozen size (m) of the person in X (REFERENCE_SIZE_M when not scaled)."""
        return self.size_estimate(X, joint_names).size

    def rest_estimate(self, X, before=None) -> RestEstimate:
        """The :class:`RestEstimate` of the person in X (body-frame features (T, J*3)): the
        first still ``size_frames`` window of the first :data:`REST_FRAMES` frames (and
        before the interaction, frame ``before``, when the trial marks it)."""
        return measure_rest(X, self.size_frames, before=before)

    def partner_input(self, B) -> np.ndarray:
        """The partner channels the model's input is made of: the partner in the controlled
        person's frame (``partner_in_my_frame``) or in their own."""
        B = np.asarray(B, dtype=np.float64)
        if not self.two_halves:
            return B
        half = B.shape[-1] // 2
        return B[..., half:] if self.partner_in_my_frame else B[..., :half]

    # -- batch ---------------------------------------------------------------------------
    def transform_b(self, B, joint_names_b, rest_fallback=None) -> np.ndarray:
        """The partner's features; ``rest_fallback``: the rest of a partner whose start is not
        still (with ``rest_b``; None: none subtracted). No ``active`` mark is read here: the
        engine, online, has none."""
        B = np.asarray(B, dtype=np.float64)
        out = self._transform_own_b(self.partner_input(B), joint_names_b, rest_fallback)
        if self.partner_relative:
            return np.concatenate([out, B[:, B.shape[1] // 2:]], axis=1)
        return out

    def _transform_own_b(self, B, joint_names_b, rest_fallback=None) -> np.ndarray:
        scale, rest = self.causal_stats(B, joint_names_b, rest=self.rest_b, fallback=rest_fallback)
        Bn = (B - rest) * scale
        if self.velocity:
            V = np.zeros_like(Bn)
            V[1:] = Bn[1:] - Bn[:-1]
            Bn = np.concatenate([Bn, V], axis=1)
        return Bn

    def transform_a(self, A, joint_names_a, before=None, rest_fallback=None):
        """(normalised A, its exact inverse: the :class:`AMap` of this person). ``before``: the
        frame where the trial's interaction starts (its ``active`` mark), ``rest_fallback``:
        the rest of a person whose start is not still (see :meth:`causal_stats`)."""
        A = np.asarray(A, dtype=np.float64)
        scale, rest = self.causal_stats(A, joint_names_a, rest=self.rest_a, before=before,
                                        fallback=rest_fallback)
        return (A - rest) * scale, AMap(scale, rest)

    def run_time_map(self, size_a=None, rest_a=None) -> "AMap":
        """The :class:`AMap` of :meth:`inverse_transform_a` (constant over frames)."""
        s = REFERENCE_SIZE_M / float(size_a) if self.size_normalised else 1.0
        r = np.asarray(rest_a, dtype=np.float64) if self.rest_a else np.zeros(1)
        return AMap(np.full((1, 1), s), r.reshape(1, -1))

    def inverse_transform_a(self, A_n, size_a=None, rest_a=None) -> np.ndarray:
        """Normalised predictions -> metres of a person of size ``size_a`` (m) standing at
        rest in ``rest_a`` (D,) (the run-time mapping; offline use transform_a's inverse)."""
        M = np.asarray(A_n, dtype=np.float64)
        if self.size_normalised:
            M = M * (float(size_a) / REFERENCE_SIZE_M)
        if self.rest_a:
            M = M + np.asarray(rest_a, dtype=np.float64)
        return M

    # -- streaming (the inference engine) -----------------------------------------------
    def reset(self):
        """A new stream: the calibration starts again (``rest_fallback_b`` is kept)."""
        self._first = []
        self._scale, self._rest = 1.0, 0.0
        self._prev = None
        self.rest_estimate_b_ = None
        self.size_estimate_b_ = None

    def step_b(self, b, joint_names_b) -> np.ndarray:
        """One partner frame (J*3,) -> its features, as :meth:`transform_b` gives for it."""
        b = np.asarray(b, dtype=np.float64)
        out = self._step_own_b(self.partner_input(b), joint_names_b)
        if self.partner_relative:
            return np.concatenate([out, b[b.shape[0] // 2:]])
        return out

    def _step_own_b(self, b, joint_names_b) -> np.ndarray:
        # calibration: the size over the first size_frames frames, the rest over the first
        # REST_FRAMES, each frame as the batch transform computes it for that frame
        n = len(self._first)
        calibrating = n < max(REST_FRAMES, self.size_frames)
        if (self.size_normalised and n < self.size_frames) or (self.rest_b and calibrating):
            self._first.append(b)
            F = np.stack(self._first)
            if self.size_normalised and n < self.size_frames:
                self.size_estimate_b_ = measure_size(F.reshape(len(F), -1, 3), joint_names_b)
                self._scale = self.size_estimate_b_.factor
            if self.rest_b:
                self.rest_estimate_b_ = measure_rest(F, self.size_frames)
                self._rest = rest_track(F, self.rest_estimate_b_, self.rest_fallback_b,
                                        self.size_frames)[-1]
        bn = (b - self._rest) * self._scale
        if self.velocity:
            v = np.zeros_like(bn) if self._prev is None else bn - self._prev
            self._prev = bn
            bn = np.concatenate([bn, v])
        return bn


    @property
    def calibration_frames(self) -> int:
        """Partner frames after which the stream's size and rest are frozen (0: none used)."""
        n = self.size_frames if self.size_normalised else 0
        return max(n, REST_FRAMES, self.size_frames) if self.rest_b else n

    def describe_calibration(self) -> str | None:
        """One line on the partner's frozen size and rest once :attr:`calibration_frames`
        frames are in (None before, or when neither is used): which segments gave the size or
        why nobody is scaled, and whether the rest was taken or refused (and then what is
        subtracted instead), as ``train`` prints for the training people."""
        if not self.calibration_frames or len(self._first) < self.calibration_frames:
            return None
        line = describe_one_person(self.size_estimate_b_,
                                   self.rest_estimate_b_ if self.rest_b else None,
                                   self.rest_fallback_b is not None)
        return None if line is None else "partner calibrated: " + line

    @property
    def calibration_refused(self) -> bool:
        """The stream's partner was left unscaled or their rest was refused."""
        e, r = self.size_estimate_b_, self.rest_estimate_b_
        return bool((e is not None and not e.scaled) or
                    (self.rest_b and r is not None and r.rest is None))


def interaction_start(active, n_frames):
    """The frame where a trial's interaction starts (its ``active`` mark), None unmarked (a
    mark over the whole trial is what the readers give an unmarked one)."""
    if active is None or (int(active[0]) <= 0 and int(active[1]) >= n_frames):
        return None
    return int(active[0])


def transform_demos(demos, options, joint_names_a, joint_names_b, return_maps=False,
                    actives=None):
    """Training data through :class:`FeatureTransform`: ({behaviour: [(A_n, B_n)]}, the options
    to record in the model file, with ``size_a`` (the trained controlled people's mean size, m),
    ``rest_a`` (their mean rest posture, J*3) for the run-time mapping, and ``size_report``
    (:func:`size_report` of both sides: which segments were measured, who was left unscaled)).
    With ``return_maps`` also {behaviour: [:class:`AMap` per trial]} (None when nothing is
    transformed): each demonstrator's answers back to their metres, what the contact model
    measures in (``InteractionLibrary.fit(a_maps=...)``).

    The rest postures (:func:`measure_rest`; ``actives`` {behaviour: [(start, end) or None]}:
    the trials' ``active`` marks, the frames before the interaction): a person whose start
    is not still gets the still people's mean rest (:func:`rest_fallback`; nobody still: no
    rest for anyone), recorded as ``rest_a`` / ``rest_b`` (what the run time answers with),
    and ``rest_report`` says who was refused and why."""
    ft = FeatureTransform.from_options(options)
    opts = {k: v for k, v in check_feature_options(options).items() if k in _TRANSFORM_KEYS and v}
    if not ft.active:
        return (demos, {}, None) if return_maps else (demos, {})
    acts = {name: list((actives or {}).get(name) or [None] * len(trials))
            for name, trials in demos.items()}
    rest_est = {"controlled": [], "partner": []}
    fb_a = fb_b = None
    if ft.rest_a or ft.rest_b:
        for name, trials in demos.items():
            for (A, B), act in zip(trials, acts[name]):
                rest_est["controlled"].append(ft.rest_estimate(A, interaction_start(act, len(A))))
                rest_est["partner"].append(ft.rest_estimate(ft.partner_input(B)))
        fb_a, fb_b = rest_fallback(rest_est["controlled"]), rest_fallback(rest_est["partner"])
    out, maps, sizes, est_a, est_b = {}, {}, [], [], []
    for name, trials in demos.items():
        for (A, B), act in zip(trials, acts[name]):
            An, back = ft.transform_a(A, joint_names_a, interaction_start(act, len(A)), fb_a)
            out.setdefault(name, []).append((An, ft.transform_b(B, joint_names_b, fb_b)))
            maps.setdefault(name, []).append(back)
            if ft.size_normalised:
                est_a.append(ft.size_estimate(A, joint_names_a))
                est_b.append(ft.size_estimate(ft.partner_input(B), joint_names_b))
                sizes.append(est_a[-1].size)
    if ft.size_normalised:
        opts["size_a"] = float(np.mean(sizes))
        opts["size_report"] = {"controlled": size_report(est_a), "partner": size_report(est_b)}
    d = sum(A.shape[1] for A, _ in next(iter(demos.values()))[:1])
    if ft.rest_a:
        opts["rest_a"] = [float(v) for v in (np.zeros(d) if fb_a is None else fb_a)]
    if ft.rest_b:
        fb_b = np.zeros(len(joint_names_b) * 3) if fb_b is None else fb_b
        opts["rest_b"] = [float(v) for v in fb_b]
    if ft.rest_a or ft.rest_b:
        opts["rest_report"] = {who: rest_report(rest_est[who]) for who, on in
                               (("controlled", ft.rest_a), ("partner", ft.rest_b)) if on}
    thr = check_feature_options(options).get("hold_idle_m")
    if thr:
        opts["hold_idle_m"] = float(thr)
        opts["idle_joints"] = {b: [joint_names_a[j] for j in js] for b, js in
                               idle_joints(out, acts, thr).items()}
    return (out, opts, maps) if return_maps else (out, opts)


class AMap:
    """The affine map of one person's normalised answers back to their metres,
    ``metres = M / scale + rest``, per frame: ``scale`` (T, 1), ``rest`` (T, D) (the causal
    first-frame statistics of :meth:`FeatureTransform.causal_stats`; one row = constant, the
    run-time map). Calling it maps a whole trial (T, D); :meth:`row` gives frame t's factors
    (the last row for t beyond T), for the per-frame path."""

    __slots__ = ("scale", "rest")

    def __init__(self, scale, rest):
        self.scale = np.asarray(scale, dtype=np.float64)
        self.rest = np.asarray(rest, dtype=np.float64)

    @classmethod
    def identity(cls) -> "AMap":
        return cls(np.ones((1, 1)), np.zeros((1, 1)))

    def __call__(self, M) -> np.ndarray:
        return np.asarray(M, dtype=np.float64) / self.scale + self.rest

    def row(self, t: int) -> tuple:
        """(scale (), rest (D,) or ()) of frame ``t``."""
        i = min(int(t), len(self.scale) - 1)
        return float(self.scale[i, 0]), self.rest[i] if self.rest.shape[1] > 1 else float(self.rest[i, 0])


__all__ += ["AMap"]


# -- partner-relative input -------------------------------------------------------------------
def partner_relative(frame: BodyFrame, partner_world) -> np.ndarray:
    """The partner's world joints (..., K, 3) in the controlled person's body ``frame``,
    flattened (..., K*3): where the partner is relative to the robot's part."""
    return frame.apply(partner_world)


def own_channels(B) -> np.ndarray:
    """B without its partner-relative half (:func:`with_partner_relative`): the partner in
    their own frame, what the interaction model and the baselines see."""
    B = np.asarray(B)
    return B[..., : B.shape[-1] // 2]


def with_partner_relative(B, frame: BodyFrame, partner_world) -> np.ndarray:
    """B (T, K*3) (the partner in their own frame) with the partner-relative channels appended:
    (T, 2*K*3) = [B, partner_relative(frame, partner_world)]; the contact model reads the second
    half (:class:`interaction_learning.contact.ContactModel`)."""
    B = np.asarray(B, dtype=np.float64)
    rel = partner_relative(frame, partner_world)
    if rel.shape != B.shape:
        raise ValueError(f"partner-relative channels {rel.shape} do not match B {B.shape}")
    return np.concatenate([B, rel], axis=-1)


__all__ += ["partner_relative", "with_partner_relative", "own_channels"]
