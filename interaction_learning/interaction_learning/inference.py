"""Online inference over a loaded model library, without ROS: name mapping, reset, per-frame
timing. The ROS node (``nodes/interaction_inference.py``) is a thin adapter."""
from __future__ import annotations

import time

import numpy as np

from interaction_ros.stamps import ns_to_seconds, seconds_to_ns
from .contract import NameIndex
from .model_io import load_library
from .plausibility import MAX_ABS_ANGLE, MAX_ABS_POSITION, check_plausible, limit_for

__all__ = ["InteractionEngine", "Response", "StateReset"]


_ABSURD_LOG_LIKELIHOOD = 1e12   # |window log-likelihood| beyond this is a poisoned state


class StateReset(ValueError):
    """The model's state became non-finite on a frame: it was reset, the frame dropped."""


class Response:
    """One frame's answer. ``behavior`` / ``selected``: eq. 4's selection, which drives the
    response. With the look-alike evidence in the model file (``train --lookalike-evidence``),
    beside it and changing nothing: ``evidence_behavior`` (the evidence recogniser's window and
    hysteresis selection) and ``combined_behavior`` (the evidence's own pick of this frame where
    it reaches its cross-fitted confidence level, else eq. 4's); None without it."""
    __slots__ = ("mean", "variance", "log_likelihoods", "selected", "behavior", "seconds",
                 "contact", "evidence_behavior", "combined_behavior")

    def __init__(self, mean, variance, log_likelihoods, selected, behavior, seconds, contact=None,
                 evidence_behavior=None, combined_behavior=None):
        self.mean, self.variance = mean, variance
        self.log_likelihoods, self.selected = log_likelihoods, selected
        self.behavior, self.seconds = behavior, seconds
        self.contact = contact      # p(contact) per pair of the selected behaviour (contact model)
        self.evidence_behavior, self.combined_behavior = evidence_behavior, combined_behavior


class InteractionEngine:
    """A loaded model library plus its online predictor.

    ``InteractionEngine.load(path, algorithm=None, behavior=None, overrides=None)`` raises
    ModelFileError / ValueError with a clear message; ``overrides`` sets run-time parameters of
    the algorithm (e.g. ``{"response": "map"}`` for PM-IM; a parameter the algorithm lacks or
    fixes at training time is an error). ``step(names, values)`` maps the frame onto the
    model's opponent joints by name and returns a :class:`Response` (every frame);
    ``reset()`` forgets the history (tracking loss).

    One bad frame never poisons the next: a non-finite value, or one beyond the plausibility
    limit (``max_abs_angle`` rad, or ``max_abs_position`` m for position features; 0 = none),
    is refused before it reaches the model (ValueError naming the joint), and a frame that
    still drives the model's state or answer non-finite resets the state (:class:`StateReset`),
    so the next valid frame answers as after a tracking loss."""

    def __init__(self, library, meta, path, behavior=None, max_abs_angle=MAX_ABS_ANGLE,
                 max_abs_position=MAX_ABS_POSITION):
        self.library, self.meta, self.path = library, meta, path
        self.algorithm = meta["algorithm"]
        self.behaviors = list(library.behaviors_)
        self.joint_names_a = list(meta["joint_names_a"])
        self.joint_names_b = list(meta["joint_names_b"])
        self.features = meta.get("features", "angles")
        # The names a posture carries: one per value ("<joint>.x|y|z" for position features).
        if self.features == "positions":
            from .features import feature_names
            self.value_names_a = feature_names(self.joint_names_a)
            self.value_names_b = feature_names(self.joint_names_b)
            fo = meta.get("feature_options") or {}
            if fo.get("partner_relative") or fo.get("partner_in_my_frame"):
                # the partner seen from the robot: skeleton_ingest computes them
                from .robot_view import partner_relative_names
                self.value_names_b = self.value_names_b + partner_relative_names(self.joint_names_b)
        else:
            self.value_names_a, self.value_names_b = self.joint_names_a, self.joint_names_b
        self.predictor = library.online(behavior=behavior or None)
        # the look-alike evidence reads the partner's own joints (the first values of b)
        rec = getattr(library, "evidence", None)
        self.evidence = None if rec is None else rec.online()
        self._n_own_b = 3 * len(self.joint_names_b)
        self.sample_rate = float(meta["sample_rate"])
        self.period_ns = seconds_to_ns(1.0 / self.sample_rate)
        self._name_index = NameIndex(self.value_names_b, what="posture")
        self._last_stamp = None
        self.limit, self.limit_unit = limit_for(meta.get("features", "angles"), max_abs_angle,
                                                max_abs_position)
        self._limit_param = "max_abs_position" if self.limit_unit == "m" else "max_abs_angle"
        # Person-invariant features (the model file's feature_options): the partner's frames
        # go through the same FeatureTransform as in training, answers are mapped back to the
        # trained controlled person's size and rest posture (features.FeatureTransform).
        from .features import REFERENCE_SIZE_M, FeatureTransform
        fo = meta.get("feature_options") or {}
        self.transform = FeatureTransform.from_options(fo)
        if not self.transform.active:
            self.transform = None
        else:
            self._size_a = float(fo.get("size_a", REFERENCE_SIZE_M))
            self._rest_a = np.asarray(fo.get("rest_a", np.zeros(len(self.value_names_a))))
            # a partner whose start is not still gets the trained partners' mean rest, as
            # in training and evaluation (features.measure_rest)
            if "rest_b" in fo:
                self.transform.rest_fallback_b = np.asarray(fo["rest_b"], dtype=np.float64)
            # the joints the selected behaviour does not use stay at the own rest (as trained)
            self._hold = None
            if fo.get("idle_joints"):
                from .features import hold_mask
                self._hold = hold_mask(fo["idle_joints"], self.behaviors, self.joint_names_a)
            self._var_scale = (self._size_a / REFERENCE_SIZE_M) ** 2 if self.transform.size_normalised else 1.0
            # the contact model adapts in metres of the trained controlled person, as trained
            self.predictor.a_map = self.transform.run_time_map(self._size_a, self._rest_a)
        self._calibration_pending = self.transform is not None and self.transform.calibration_frames > 0

    @classmethod
    def load(cls, path, algorithm=None, behavior=None, overrides=None, **limits):
        library, meta = load_library(path)
        if algorithm and algorithm != meta["algorithm"]:
            raise ValueError(f"{path}: the file holds a {meta['algorithm']} library, "
                             f"but algorithm={algorithm!r} was asked for")
        if behavior and behavior not in library.behaviors_:
            raise ValueError(f"{path}: no behaviour {behavior!r} (the library has {library.behaviors_})")
        if overrides:
            library.model.set_runtime_params(**overrides)
        return cls(library, meta, path, behavior, **limits)

    def runtime_params(self) -> list:
        """The loaded algorithm's run-time parameters (:class:`~.models.base.Param` with
        ``runtime``), in declaration order."""
        return [p for p in type(self.library.model).PARAMS if p.runtime]

    def set_runtime_params(self, **params) -> bool:
        """Change run-time parameters of the running model, on the running stepper: all are
        checked first (ValueError naming the parameter and the rule; nothing changed), then set
        on the model and on its stepper. Returns True when the stepper took them in place (its
        state kept); False when it had to be rebuilt from the model (its state restarts, as
        after a tracking loss)."""
        model = self.library.model
        checked = {}
        for name, value in params.items():
            p = model.param(name)
            if not p.runtime:
                raise ValueError(f"{name} of {model.name} is fixed at training time; it cannot be "
                                 f"changed on a loaded model")
            checked[name] = p.check(value)
        model.set_runtime_params(**checked)
        if self.predictor.stepper.set_runtime_params(**checked):
            return True
        self.predictor.stepper = model.stepper()
        self.predictor.reset()
        return False

    def reset_state(self) -> None:
        """The model's state after a poisoned frame: the partner's measured size and rest
        posture are kept (a tracking loss, :meth:`reset`, measures them afresh)."""
        self.predictor.reset()
        if self.transform is not None:
            self.transform._prev = None

    def reset(self) -> None:
        self.predictor.reset()
        self._last_stamp = None
        if self.evidence is not None:
            self.evidence.reset()
        if self.transform is not None:
            self.transform.reset()
            self._calibration_pending = self.transform.calibration_frames > 0

    def pop_calibration(self):
        """Once per stream, when the partner's size and rest are frozen: (one line saying what
        was measured or refused, True when a size or rest was refused); None otherwise. A
        node logs it, so a partner left unscaled or without a rest online is never silent."""
        if not self._calibration_pending:
            return None
        note = self.transform.describe_calibration()
        if note is None:
            return None
        self._calibration_pending = False
        return note, self.transform.calibration_refused

    @property
    def lookahead_s(self) -> float:
        """The response's lookahead in seconds (frames at the model rate / rate)."""
        return self.predictor.frames_ahead / self.sample_rate

    def set_lookahead_s(self, seconds: float) -> None:
        """Answer ``seconds`` ahead (>= 0; fractional frames interpolate): takes effect from the
        next frame, the model's state is kept."""
        s = float(seconds)
        if not (np.isfinite(s) and s >= 0):
            raise ValueError(f"lookahead must be >= 0 s, got {seconds!r}")
        self.predictor.frames_ahead = s * self.sample_rate

    def forecast(self, horizon: float):
        """The partner's predicted values over ``horizon`` s after the last frame, one row per
        model period: (means (steps, Db), variances (steps, Db)); steps >= 1."""
        steps = max(1, int(round(float(horizon) * self.sample_rate)))
        return self.predictor.forecast(steps)

    def check_period(self, stamp_ns: int) -> str | None:
        """The contract's rate check: consecutive postures must be one model period apart
        (within 25 %); returns a message saying what disagrees, or None. A gap longer than
        three periods (a dropped frame, tracking loss) is not a rate mismatch."""
        last, self._last_stamp = self._last_stamp, int(stamp_ns)
        if last is None:
            return None
        dt = stamp_ns - last
        if dt > 3 * self.period_ns or abs(dt - self.period_ns) <= 0.25 * self.period_ns:
            return None
        return (f"postures {ns_to_seconds(dt) * 1e3:.1f} ms apart, but the model {self.path} was "
                f"trained at {self.sample_rate:g} Hz ({ns_to_seconds(self.period_ns) * 1e3:.1f} ms): "
                f"ingest at the model's rate (skeleton_ingest -p model:=...)")

    def step(self, names, angles):
        t0 = time.perf_counter()
        try:
            idx = self._name_index.index(names)
        except ValueError as exc:
            hint = ""
            if len(self.value_names_b) > 3 * len(self.joint_names_b):
                hint = (" and their partner-relative channels (robot/<joint>.x|y|z: run "
                        "skeleton_ingest with -p model:= this file)")
            raise ValueError(f"{exc}; the model {self.path} was trained on {len(self.joint_names_b)} "
                             f"partner joints{hint}") from None
        a = np.asarray(angles, dtype=np.float64)
        if a.shape != (len(names),):
            raise ValueError(f"{len(names)} joint names but {a.size} angles")
        b = a[idx]
        if not np.all(np.isfinite(b)):
            bad = int(np.flatnonzero(~np.isfinite(b))[0])
            raise ValueError(f"posture value of {self.value_names_b[bad]!r} is {b[bad]}")
        check_plausible(b, self.value_names_b, self.limit, self.limit_unit,
                        "position" if self.limit_unit == "m" else "angle", self._limit_param)
        try:
            with np.errstate(all="ignore"):
                if self.transform is None:
                    r = self.predictor.step(b)
                    mean, var = r.mean, r.variance
                else:
                    r = self.predictor.step(self.transform.step_b(b, self.joint_names_b))
                    m = r.mean if self._hold is None else r.mean * self._hold[r.selected]
                    mean = self.transform.inverse_transform_a(m, self._size_a, self._rest_a)
                    var = r.variance * self._var_scale
        except (FloatingPointError, ValueError, np.linalg.LinAlgError) as exc:
            self.reset_state()
            raise StateReset(f"the model failed on this frame ({exc}); its state was reset") from None
        # Finite is not enough: window evidence of 1e200 would swallow every later frame's
        # increments (a + x - a = 0 in floating point) and an answer of 1e100 rad is no posture.
        with np.errstate(invalid="ignore"):
            sane = (np.all(np.abs(r.log_likelihoods) < _ABSURD_LOG_LIKELIHOOD)
                    and np.all(np.isfinite(var))
                    and np.all(np.abs(mean) <= (self.limit if self.limit > 0 else np.inf)))
        if not sane:
            self.reset_state()
            raise StateReset("the model's state or answer became non-finite or absurd on this "
                             "frame; its state was reset (the next valid frame starts afresh)")
        ev = comb = None
        if self.evidence is not None:      # a frame the model dropped is dropped here too
            _, sel_e, own = self.evidence.step(b[:self._n_own_b])
            ev, comb = self.behaviors[sel_e], self.behaviors[own if own >= 0 else r.selected]
        return Response(mean, var, r.log_likelihoods, r.selected,
                        self.behaviors[r.selected], time.perf_counter() - t0, r.contact, ev, comb)

    def contact_pairs(self, selected) -> tuple:
        """(controlled joint names, partner joint names) of behaviour ``selected``'s contact
        pairs (the order of :attr:`Response.contact`); empty without a contact model."""
        c = self.library.contact
        if c is None:
            return [], []
        pairs = c.pairs_of(selected)
        return ([self.joint_names_a[j] for j in pairs[:, 0]],
                [self.joint_names_b[k] for k in pairs[:, 1]])
