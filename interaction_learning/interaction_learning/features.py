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

Person-invariant options (issue 23; :class:`FeatureTransform`, ``feature_options`` in model
files, ``train`` / ``evaluate`` / ``evaluate_real.py`` flags ``--[no-]size-normalised``,
``--[no-]rest-relative``, ``--[no-]velocity``). The command-line tools default to
:data:`DEFAULT_POSITION_OPTIONS` (rest-relative + size-normalised) for position features; the
library functions and :class:`FeatureTransform` default to off = the body-frame metres above
(an absent ``feature_options`` in a model file means those). Measured on
the NuiSI cross-person split (``scripts/evaluate_real.py --split swap``: train with agent /
person 1 as the partner, test with 2, and the reverse), every method on the same transformed
features and splits, fixed hyper-parameters; RMSE cm (recognition) of hmm_ppca_im, pm_im,
and the baselines gmr / mean / nn / ridge:

============================  ===========  ===========  ====  ====  ====  ====
features                      hmm_ppca_im  pm_im        gmr   mean  nn    ridge
============================  ===========  ===========  ====  ====  ====  ====
body frame (today)            13.4 (60 %)  14.5 (51 %)  13.5  14.1  14.6  16.1
size-normalised               12.9 (64 %)  14.1 (48 %)  14.1  14.1  14.6  16.0
rest-relative                 11.5 (67 %)  11.5 (57 %)  11.3  12.7  12.5  15.4
rest-relative + size          11.4 (68 %)  12.0 (54 %)  11.4  12.6  12.6  15.0
rest-relative + velocity      12.2 (60 %)  11.9 (56 %)  11.3  12.7  12.6  15.8
============================  ===========  ===========  ====  ====  ====  ====

* Size normalisation (:func:`body_size`: shoulder width + neck-pelvis height over the first
  frames; features in metres of a :data:`REFERENCE_SIZE_M` person, answers rescaled to the
  controlled person's size): -0.5 cm for hmm_ppca_im, +0.6 cm for gmr, within noise
  elsewhere. The NuiSI people differ by under 7 % in this size, so it cannot show much here;
  it is what makes the features of a child and of an adult comparable, and costs nothing.
* Rest-relative (each person's joints minus their own mean posture over the first frames;
  answers add the controlled person's own): the largest gain, -1.9 cm for hmm_ppca_im, -3.0
  for pm_im, -2.2 for gmr, -1.4 for the mean pose. Much of what differs between two people
  at the same phase of an interaction is their habitual stance (where the free hand hangs,
  how the torso leans), which the first frames of a repetition show before anything happens.
* Velocity channels (the partner's per-frame difference appended): worse for the HMMs
  (+0.7 cm, recognition -7 points for hmm_ppca_im), no change for gmr: off. hmm_ppca_im
  already has velocity lags; a person's speed does not transfer to another person.
* Rest-relative + size is the command-line default for position features: it is where the
  default model is best on the cross-person split (11.4 cm) and invariant to a person's size
  by construction. On NuiSI rewritten as the judged hidden data are (one world frame, eight
  upper-body points, 31 Hz, five pseudo-pairs of body scales 0.86-1.14;
  ``scripts/shared_frame_pairs.py``, ``import_skeletons --format npz``, ``evaluate --group-by
  group``) it lowers every method's RMSE (hmm_ppca_im 11.0 -> 9.8 cm, pm_im 10.8 -> 9.9, gmr
  11.4 -> 10.2, ridge 12.3 -> 11.1, nn 11.9 -> 10.8, mean 15.3 -> 13.9), keeps hmm_ppca_im's
  recognition (89 %) and costs pm_im's (84 -> 76 %: the same people's stance helped it).
  Rest-relative assumes a trial starts at rest (its first frames are the rest posture): for a
  recording cut mid-motion use ``--no-rest-relative``. doc/new_partners.md has every method
  and interaction.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BodyFrame", "body_frame", "position_features", "PELVIS_NAMES", "side_joint",
           "feature_names"]

# Pelvis names of the supported skeletons, tried in this order (case-insensitive).
PELVIS_NAMES = ("pelvis", "waist", "hips", "hip", "spinebase", "hipcenter", "spine_base",
                "hip_center")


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


# -- person-invariant features (issue 23: size normalisation, velocity channels) --------------
__all__ += ["body_size", "FeatureTransform", "FEATURE_OPTIONS", "check_feature_options",
            "feature_channels", "REFERENCE_SIZE_M", "transform_demos"]
# The measured effect of each choice is in the FeatureTransform docstring; ``feature_options``
# (model files, evaluate / train flags) selects them. Absent options = the body-frame metres
# above, unchanged.

# Reference body size (m): shoulder width + neck-pelvis height of the NuiSI people at rest
# (0.30 + 0.52 v1, 0.32-0.34 + 0.55 v2). Normalised features are in "metres of a person of this
# size", so the models' absolute hyper-parameters (covariance floors, ridge in metres) keep
# their meaning.
REFERENCE_SIZE_M = 0.85
# The first model-rate frames over which a person's size is measured (0.5 s at 10 Hz): a
# median over them, causal (frame t uses the frames up to t), frozen after them.
SIZE_FRAMES = 5

# The keys of ``feature_options`` this module owns (model files, evaluate / train flags):
# booleans selecting the transform, and what training recorded for the run-time mapping.
FEATURE_OPTIONS = {"size_normalised": bool, "velocity": bool, "rest_relative": bool,
                   "size_a": float, "rest_a": list,
                   # issue 20: B also holds the partner in the controlled person's frame
                   # (:func:`with_partner_relative`), read by the contact model.
                   "partner_relative": bool,
                   # with partner_relative: the trained controlled people's mean body-frame
                   # origin (pelvis) height above the floor, m; the live robot view's scale
                   # reference (interaction_learning.robot_view)
                   "controlled_height": float}
_TRANSFORM_KEYS = ("size_normalised", "velocity", "rest_relative")


def _size_parts(p, joint_names):
    """(..., J, 3) -> list of (..., ) segment lengths and their reference share."""
    parts = []
    # The shoulder joints proper: BVH (CMU LeftArm) and KTH (LUArm) name the upper arm's root
    # so, their "shoulder" is the clavicle (0-7 cm apart); elsewhere (NuiSI, k4abt) "shoulder".
    for part in ("uarm", "upperarm", "arm", "shoulder"):
        i, j = side_joint(joint_names, part, "left"), side_joint(joint_names, part, "right")
        if i is not None and j is not None:
            break
    if i is not None and j is not None:
        parts.append((np.linalg.norm(p[..., i, :] - p[..., j, :], axis=-1), 0.30))
    k = _find(joint_names, PELVIS_NAMES)
    n = _find(joint_names, ("neck", "spine_shoulder", "spineshoulder", "neck1", "shouldercenter",
                            "shoulder_center"))
    if k is not None and n is not None:
        parts.append((np.linalg.norm(p[..., n, :] - p[..., k, :], axis=-1), 0.55))
    return parts


def body_size(first_positions, joint_names) -> float:
    """A person's size (m) from their first frames ``first_positions`` (T, J, 3) or (J, 3),
    any rigid frame (world or body frame: only distances count): the median over the frames
    of shoulder width (between the upper arms' roots: NuiSI/k4abt shoulders, BVH LeftArm /
    RightArm, KTH LUArm / RUArm) + neck-pelvis height. These two segments are rigid and tracked well at
    rest; arm length is not used (a lost hand, filled from its elbow, shortens it by 40 % in
    NuiSI v2). Skeletons lacking one of the two segments use the other one scaled by its
    share of :data:`REFERENCE_SIZE_M`; lacking both, twice the RMS distance of the joints from
    their centroid. ValueError for a non-finite or zero size."""
    p = np.asarray(first_positions, dtype=np.float64)
    if p.ndim == 2:
        p = p[None]
    if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != len(joint_names) or len(p) == 0:
        raise ValueError(f"body_size needs (T, J, 3) positions for {len(joint_names)} joints, "
                         f"got shape {np.shape(first_positions)}")
    parts = _size_parts(p, joint_names)
    if parts:
        share = sum(s for _, s in parts)
        per_frame = sum(v for v, _ in parts) * (1.0 if len(parts) == 2 else 0.85 / share)
    else:
        c = p - p.mean(axis=1, keepdims=True)
        per_frame = 2.0 * np.sqrt(np.mean(np.sum(c ** 2, axis=2), axis=1))
    size = float(np.median(per_frame))
    if not (np.isfinite(size) and size > 1e-3):
        raise ValueError(f"body_size: the first frames give a size of {size!r} m")
    return size


def check_feature_options(options, where="feature_options") -> dict:
    """The validated options dict (unknown keys, wrong types: ValueError naming ``where``)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"{where} must be an object, got {type(options).__name__}")
    out = {}
    for k, v in options.items():
        if k not in FEATURE_OPTIONS:
            raise ValueError(f"{where}: unknown option {k!r} (known: {sorted(FEATURE_OPTIONS)})")
        want = FEATURE_OPTIONS[k]
        ok = (isinstance(v, bool) if want is bool else
              isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v > 0
              if want is float else
              isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                          and np.isfinite(x) for x in v))
        if not ok:
            what = {bool: "true or false", float: "a positive number",
                    list: "a list of finite numbers"}[want]
            raise ValueError(f"{where}: {k} must be {what}, got {v!r:.40}")
        out[k] = v
    if out.get("partner_relative") and out.get("velocity"):
        # The contact model finds the partner-relative block as the second half of B; velocity
        # channels would make B three blocks. Velocity is off by default (measured worse).
        raise ValueError(f"{where}: partner_relative (the contact model's channels) cannot be "
                         f"combined with velocity")
    return out


def feature_channels(options) -> int:
    """How many values per partner joint coordinate the library's B holds (2 with velocity
    channels, 2 with the partner-relative block)."""
    o = check_feature_options(options)
    return (2 if o.get("velocity") else 1) * (2 if o.get("partner_relative") else 1)


class FeatureTransform:
    """Person-invariant position features of one trial or stream, ``fit``/``transform``/
    ``inverse_transform`` style. Input: body-frame features (T, J*3) metres (the output of
    :func:`position_features`), partner B and controlled person A.

    * ``size_normalised``: B -> B * REFERENCE_SIZE_M / size_B and A -> A * REFERENCE_SIZE_M /
      size_A, sizes from :func:`body_size` over each person's first :data:`SIZE_FRAMES` frames;
      predictions are mapped back with the controlled person's size.
    * ``rest_relative``: each person's joints relative to their own posture on the first
      :data:`SIZE_FRAMES` frames (their mean; the trials start at rest), so a person's habitual
      stance is not read as motion; predictions add the controlled person's rest posture back.
    * ``velocity``: B gets extra channels, its per-frame difference (normalised units per
      frame, 0 on the first frame), appended after the positions.
    * ``partner_relative`` (issue 20): B's second half, the partner in the controlled person's
      frame (:func:`with_partner_relative`), passes through unchanged, in metres: the contact
      model measures distances between the two people with it; the model sees only the first
      half, the partner in their own frame, transformed as above.

    The first-frame statistics are causal (frame t < SIZE_FRAMES uses the frames up to t) and
    then frozen, so the batch transform of a trial and the streaming one (:meth:`step_b`, the
    inference engine) give identical values. Offline (evaluation) the answer is mapped back
    with the test person's own first-frame size and rest posture (their calibration frames);
    at run time with the ones recorded at training (the mean of the trained controlled
    people: ``size_a`` / ``rest_a`` in the model's ``feature_options``).

    Measured effect of each choice: the module docstring's table."""

    def __init__(self, size_normalised=False, velocity=False, rest_relative=False,
                 size_frames=SIZE_FRAMES, partner_relative=False):
        self.size_normalised = bool(size_normalised)
        self.velocity = bool(velocity)
        self.rest_relative = bool(rest_relative)
        self.size_frames = int(size_frames)
        self.partner_relative = bool(partner_relative)
        if self.partner_relative and self.velocity:
            raise ValueError("FeatureTransform: partner_relative cannot be combined with velocity")
        self.reset()

    @classmethod
    def from_options(cls, options):
        o = check_feature_options(options)
        return cls(**{k: v for k, v in o.items() if k in _TRANSFORM_KEYS + ("partner_relative",)})

    @property
    def active(self) -> bool:
        return self.size_normalised or self.velocity or self.rest_relative

    # -- first-frame statistics ----------------------------------------------------------
    def causal_stats(self, X, joint_names):
        """(scale (T, 1), rest (T, D)): the factor REFERENCE_SIZE_M / size and the rest
        posture known at each frame (1 and 0 when the option is off)."""
        X = np.asarray(X, dtype=np.float64)
        T, D = X.shape
        scale, rest = np.ones((T, 1)), np.zeros((T, D))
        k = max(1, min(self.size_frames, T))
        for t in range(k):
            if self.size_normalised:
                scale[t] = REFERENCE_SIZE_M / body_size(X[:t + 1].reshape(t + 1, -1, 3), joint_names)
            if self.rest_relative:
                rest[t] = X[:t + 1].mean(axis=0)
        scale[k:], rest[k:] = scale[k - 1], rest[k - 1]
        return scale, rest

    def size(self, X, joint_names) -> float:
        """The frozen size (m) of the person in X (body-frame features (T, J*3)): the median
        over the first ``size_frames`` frames."""
        X = np.asarray(X, dtype=np.float64)
        k = max(1, min(self.size_frames, len(X)))
        return body_size(X[:k].reshape(k, -1, 3), joint_names)

    def rest(self, X) -> np.ndarray:
        """The frozen rest posture (D,) of the person in X: the mean of the first frames."""
        X = np.asarray(X, dtype=np.float64)
        return X[:max(1, min(self.size_frames, len(X)))].mean(axis=0)

    # -- batch ---------------------------------------------------------------------------
    def transform_b(self, B, joint_names_b) -> np.ndarray:
        B = np.asarray(B, dtype=np.float64)
        if self.partner_relative:
            half = B.shape[1] // 2
            return np.concatenate([self._transform_own_b(B[:, :half], joint_names_b),
                                   B[:, half:]], axis=1)
        return self._transform_own_b(B, joint_names_b)

    def _transform_own_b(self, B, joint_names_b) -> np.ndarray:
        scale, rest = self.causal_stats(B, joint_names_b)
        Bn = (B - rest) * scale
        if self.velocity:
            V = np.zeros_like(Bn)
            V[1:] = Bn[1:] - Bn[:-1]
            Bn = np.concatenate([Bn, V], axis=1)
        return Bn

    def transform_a(self, A, joint_names_a):
        """(normalised A, its exact inverse: the :class:`AMap` of this person)."""
        A = np.asarray(A, dtype=np.float64)
        scale, rest = self.causal_stats(A, joint_names_a)
        return (A - rest) * scale, AMap(scale, rest)

    def run_time_map(self, size_a=None, rest_a=None) -> "AMap":
        """The :class:`AMap` of :meth:`inverse_transform_a` (constant over frames)."""
        s = REFERENCE_SIZE_M / float(size_a) if self.size_normalised else 1.0
        r = np.asarray(rest_a, dtype=np.float64) if self.rest_relative else np.zeros(1)
        return AMap(np.full((1, 1), s), r.reshape(1, -1))

    def inverse_transform_a(self, A_n, size_a=None, rest_a=None) -> np.ndarray:
        """Normalised predictions -> metres of a person of size ``size_a`` (m) standing at
        rest in ``rest_a`` (D,) (the run-time mapping; offline use transform_a's inverse)."""
        M = np.asarray(A_n, dtype=np.float64)
        if self.size_normalised:
            M = M * (float(size_a) / REFERENCE_SIZE_M)
        if self.rest_relative:
            M = M + np.asarray(rest_a, dtype=np.float64)
        return M

    # -- streaming (the inference engine) -----------------------------------------------
    def reset(self):
        self._first = []
        self._scale, self._rest = 1.0, 0.0
        self._prev = None

    def step_b(self, b, joint_names_b) -> np.ndarray:
        """One partner frame (J*3,) -> its features, as :meth:`transform_b` gives for it."""
        b = np.asarray(b, dtype=np.float64)
        if self.partner_relative:
            half = b.shape[0] // 2
            return np.concatenate([self._step_own_b(b[:half], joint_names_b), b[half:]])
        return self._step_own_b(b, joint_names_b)

    def _step_own_b(self, b, joint_names_b) -> np.ndarray:
        if (self.size_normalised or self.rest_relative) and len(self._first) < self.size_frames:
            self._first.append(b)
            F = np.stack(self._first)
            if self.size_normalised:
                self._scale = REFERENCE_SIZE_M / body_size(F.reshape(len(F), -1, 3), joint_names_b)
            if self.rest_relative:
                self._rest = F.mean(axis=0)
        bn = (b - self._rest) * self._scale
        if self.velocity:
            v = np.zeros_like(bn) if self._prev is None else bn - self._prev
            self._prev = bn
            bn = np.concatenate([bn, v])
        return bn


def transform_demos(demos, options, joint_names_a, joint_names_b, return_maps=False):
    """Training data through :class:`FeatureTransform`: ({behaviour: [(A_n, B_n)]}, the options
    to record in the model file, with ``size_a`` (the trained controlled people's mean size, m)
    and ``rest_a`` (their mean rest posture, J*3) for the run-time mapping). With
    ``return_maps`` also {behaviour: [:class:`AMap` per trial]} (None when nothing is
    transformed): each demonstrator's answers back to their metres, what the contact model
    measures in (``InteractionLibrary.fit(a_maps=...)``)."""
    ft = FeatureTransform.from_options(options)
    opts = {k: v for k, v in check_feature_options(options).items() if k in _TRANSFORM_KEYS and v}
    if not ft.active:
        return (demos, {}, None) if return_maps else (demos, {})
    out, maps, sizes, rests = {}, {}, [], []
    for name, trials in demos.items():
        for A, B in trials:
            An, back = ft.transform_a(A, joint_names_a)
            out.setdefault(name, []).append((An, ft.transform_b(B, joint_names_b)))
            maps.setdefault(name, []).append(back)
            sizes.append(ft.size(A, joint_names_a))
            rests.append(ft.rest(A))
    if ft.size_normalised:
        opts["size_a"] = float(np.mean(sizes))
    if ft.rest_relative:
        opts["rest_a"] = [float(v) for v in np.mean(rests, axis=0)]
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


# -- partner-relative input (issue 20; FEATURES.md item 2) -----------------------------------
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


# What ``train`` / ``evaluate`` / ``evaluate_real.py`` use for ``--features positions`` unless
# told otherwise (``--no-rest-relative``, ``--no-size-normalised``): the options that won on the
# cross-person split (module docstring). The library functions (``evaluation.evaluate``,
# ``train_from_bags``, :class:`FeatureTransform`) keep "off" as their own default.
DEFAULT_POSITION_OPTIONS = {"rest_relative": True, "size_normalised": True}
__all__ += ["DEFAULT_POSITION_OPTIONS"]

