"""Behaviour libraries: one fitted interaction model (any registered algorithm) plus the
behaviour selection, behind one ``predict`` / ``online`` API.

Selection (paper eq. 4 picks the model with the highest likelihood of the opponent's
observations). The algorithm's stepper gives, per partner frame, one log-likelihood per
behaviour (e.g. PM-IM's forward-filter increments ``log p(b_t | b_<t, h)``, PPCA-IM's density
of the frame's temporal embedding ``log p(b*_t | h)``); the evidence of behaviour h at frame t is
their sum over the recent window of ``window`` frames. The selected behaviour changes only when
another one beats it by more than ``hysteresis`` nats, so near ties do not flip-flop. This module
never names an algorithm: it works through :mod:`interaction_learning.models`.
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from .features import own_channels
from .models import InteractionModel, Param, get_algorithm

__all__ = ["InteractionLibrary", "OnlinePredictor", "BehaviorSelector", "SELECTION_PARAMS"]

# The selection's hyper-parameters (one default each; train builds its flags from them).
SELECTION_PARAMS = (
    Param("window", 10, "int", "behaviour-selection window, frames", low=1),
    Param("hysteresis", 2.0, "float", "selection hysteresis: another behaviour must lead by this "
          "many nats to take over", low=0.0),
)
_SEL = {p.name: p.default for p in SELECTION_PARAMS}


class BehaviorSelector:
    """Argmax with hysteresis over per-behaviour scores."""

    def __init__(self, hysteresis: float = _SEL["hysteresis"]):
        if not hysteresis >= 0:
            raise ValueError(f"hysteresis must be >= 0, got {hysteresis!r}")
        self.hysteresis = float(hysteresis)
        self.current = -1

    def reset(self) -> None:
        self.current = -1

    def update(self, scores: np.ndarray) -> int:
        best = int(np.argmax(scores))
        if self.current < 0 or scores[best] > scores[self.current] + self.hysteresis:
            self.current = best
        return self.current


class InteractionLibrary:
    """One interaction model over all behaviours plus the behaviour selection.

    Parameters
    ----------
    model : an :class:`~interaction_learning.models.InteractionModel` (fitted or not), or a
        registered algorithm name (then ``**params`` are its hyper-parameters).
    window, hysteresis : behaviour selection (see module docstring).
    contact : optional :class:`~interaction_learning.contact.ContactModel` (partner-relative
        position features): fitted with the model, it adapts every response, online and so in
        ``predict``.
    calibration : optional :class:`~interaction_learning.recalibration.ResponseCalibration`:
        learnt in ``fit`` from the model's cross-fitted answers to each group's partners
        (``groups`` of :data:`~interaction_learning.recalibration.MIN_GROUPS` or more, else it
        is dropped: ``calibration`` None and ``calibration_report_`` says why); it maps every
        answer before the contact model adapts it.

    ``fit(demos, progress=None, a_maps=None, groups=None)`` fits the model (and the contact
    model); ``behaviors_``, ``n_features_a_``, ``n_features_b_`` are the model's;
    ``fit_seconds_`` the training time.

    ``evidence``: None, or a fitted
    :class:`~interaction_learning.lookalike_evidence.EvidenceRecognizer` of the same behaviours
    (``train --lookalike-evidence``): saved with the library, and the engine reports its pick
    beside eq. 4's; it never changes the selection.

    With person-invariant features (:class:`~interaction_learning.features.FeatureTransform`)
    the model answers in normalised units while the contact model measures metres of the
    controlled person's body frame: ``a_maps`` {behaviour: [:class:`~interaction_learning.
    features.AMap` per demonstration]} maps each demonstrator's normalised A back to metres
    for the contact model's fit, and ``predict(..., a_map=)`` / ``OnlinePredictor.a_map`` the
    answers at run time (identity when None).
    """

    def __init__(self, model, window=_SEL["window"], hysteresis=_SEL["hysteresis"], contact=None,
                 calibration=None, **params):
        if isinstance(model, str):
            model = get_algorithm(model)(**params)
        elif params:
            raise ValueError(f"algorithm parameters {sorted(params)} given with a model instance")
        if not isinstance(model, InteractionModel):
            raise TypeError(f"model must be an InteractionModel or an algorithm name, got {model!r}")
        self.model = model
        self.window = SELECTION_PARAMS[0].check(window)
        self.hysteresis = SELECTION_PARAMS[1].check(hysteresis)
        self.contact = contact
        self.calibration = calibration
        self.evidence = None

    @property
    def algorithm(self) -> str:
        return self.model.name

    def selection_params(self) -> dict:
        return {"window": self.window, "hysteresis": self.hysteresis}

    def fit(self, demos, progress=None, a_maps=None, groups=None, actives=None) -> "InteractionLibrary":
        """``demos``: mapping behaviour name -> list of (A, B) trials; ``a_maps`` (see the class
        docstring) and ``groups`` {behaviour: [group per trial]} (the cross-fitting folds:
        persons or pairs where known) matter only with a contact model or a calibration;
        ``actives`` {behaviour: [(start, end) or None per trial]}: the frames the calibration
        learns from (the interaction, not the rest around it; None: every frame)."""
        t0 = time.perf_counter()
        self.model.fit(self._model_demos(demos), progress)
        answers = folds = None
        if self.calibration is not None:
            answers, folds = self._calibrate(demos, groups, progress, actives)
        if self.contact is not None:
            if answers is None:
                answers, folds = self._cross_fitted(demos, groups, progress)
            predictions = None if answers is None else {
                h: [a_maps[h][i](r["mean"]) if a_maps else r["mean"] for i, r in enumerate(rs)]
                for h, rs in answers.items()}
            metres = {h: [(a_maps[h][i](A) if a_maps else A, B) for i, (A, B) in enumerate(ts)]
                      for h, ts in demos.items()}
            self.contact.fit(metres, self.model.behaviors_, predictions=predictions, folds=folds)
            self.contact_folds_ = "groups" if folds else "repetitions" if predictions else None
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    def _calibrate(self, demos, groups, progress, actives=None):
        """Fit the calibration on leave-one-group-out answers (up to MAX_FOLDS folds), or
        drop it with the reason when the demonstrations have fewer than MIN_GROUPS groups.
        Returns the calibrated cross-fitted answers and their folds (the contact model learns
        from them: it adapts calibrated answers at run time), or (None, None)."""
        from .recalibration import MAX_FOLDS, MIN_GROUPS
        distinct = sorted({str(g) for h in demos for g in (groups or {}).get(h, []) if g is not None})
        if len(distinct) < MIN_GROUPS:
            self.calibration = None
            self.calibration_report_ = {
                "on": False, "groups": len(distinct),
                "reason": f"the demonstrations have {len(distinct)} group(s); the calibration "
                          f"learns from answers to people the model never saw, which needs "
                          f"{MIN_GROUPS} or more"}
            return None, None
        k = min(len(distinct), MAX_FOLDS)
        answers, folds = self._cross_fitted(demos, groups, progress, k=k, label="calibration")
        behaviors = list(self.model.behaviors_)
        flat = [(demos[h][i][0], r, (actives or {}).get(h, [None] * len(demos[h]))[i])
                for h in demos for i, r in enumerate(answers[h])]
        self.calibration.fit([r["mean"] for _, r, _ in flat], [r["selected"] for _, r, _ in flat],
                             [A for A, _, _ in flat], len(behaviors),
                             actives=[None if a is None else slice(int(a[0]), int(a[1]))
                                      for _, _, a in flat])
        for rs in answers.values():
            for r in rs:
                r["mean"] = self.calibration.apply_all(r["selected"], r["mean"])
        self.calibration_report_ = {"on": True, "groups": len(distinct), "folds": k,
                                    "frames": dict(zip(behaviors, self.calibration.frames_.tolist()))}
        return answers, folds

    def _cross_fitted(self, demos, groups, progress, k=None, label="contact model"):
        """({behaviour: [{"mean", "selected"}: the model's answers to each demonstration]} from
        models fitted without that demonstration's fold (``k`` folds, default the contact
        model's ``cross_fit``: by ``groups`` where there are at least k, else round robin),
        {behaviour: [its fold]} when the folds are by group, else None), or (None, None) when
        cross-fitting is off. Folds of one person's repetitions say how the model misses that
        person, not a new one, so they do not choose the contact model's regularisation (it
        keeps its default). The contact model learns its phase and the model's error from what
        the model answers to partners it was not fitted on, as at run time, not from the
        demonstrator's own joints; the calibration learns the same way."""
        k = int(self.contact.cross_fit if k is None else k)
        if k < 2:
            return None, None
        trials = [(h, i) for h in demos for i in range(len(demos[h]))]
        keys = [groups[h][i] if groups else None for h, i in trials]
        distinct = sorted({str(g) for g in keys if g is not None})
        by_group = len(distinct) >= k
        if by_group:
            fold = [distinct.index(str(g)) % k if g is not None else n % k for n, g in enumerate(keys)]
        else:
            fold = [i % k for _, i in trials]
        out = {h: [None] * len(ts) for h, ts in demos.items()}
        model_demos = self._model_demos(demos)
        for f in range(k):
            held = [n for n, fo in enumerate(fold) if fo == f]
            if not held:
                continue
            # a behaviour whose demonstrations are all in this fold keeps them (in-sample
            # answers): every model must know every behaviour to select among them
            whole = {h for h, _ in trials} - {trials[n][0] for n, fo in enumerate(fold) if fo != f}
            train = {}
            for n, (h, i) in enumerate(trials):
                if fold[n] != f or h in whole:
                    train.setdefault(h, []).append(model_demos[h][i])
            model = type(self.model)(**self.model.get_params())
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")          # tau / states lowered for less data
                model.fit({h: train[h] for h in demos if h in train})
            lib = InteractionLibrary(model, window=self.window, hysteresis=self.hysteresis)
            for n in held:
                h, i = trials[n]
                r = lib.predict(model_demos[h][i][1])
                out[h][i] = {"mean": r["mean"], "selected": r["selected"]}
            if progress:
                progress(f"{label}: cross-fitted answers, fold {f + 1}/{k}")
        if not by_group:
            return out, None
        folds = {h: [None] * len(ts) for h, ts in demos.items()}
        for n, (h, i) in enumerate(trials):
            folds[h][i] = fold[n]
        return out, folds

    @property
    def _split(self) -> bool:
        """The model sees only the first half of B (the contact model reads the rest)."""
        c = self.contact
        return c is not None and not c.model_sees_relative

    def _model_demos(self, demos):
        if not self._split:
            return demos
        return {h: [(A, own_channels(B)) for A, B in ts]
                for h, ts in demos.items()}

    def _check_fitted(self):
        self.model.check_fitted()

    @property
    def behaviors_(self) -> list:
        self._check_fitted()
        return self.model.behaviors_

    @property
    def n_features_a_(self) -> int:
        self._check_fitted()
        return self.model.n_features_a_

    @property
    def n_features_b_(self) -> int:
        self._check_fitted()
        return self.model.n_features_b_ * (2 if self._split else 1)

    def predict(self, B, behavior: str | None = None, frames_ahead: float = 0.0, a_map=None, *,
                lookahead: float | None = None):
        """Offline run over one opponent trial B (T, Db), identical to feeding ``online()``
        frame by frame. Returns dict with ``mean`` (T, Da), ``variance`` (T, Da),
        ``log_likelihoods`` (T, H) window evidence, ``selected`` (T,) behaviour indices, and
        with a contact model ``model_mean`` (T, Da), the answers before the contact
        adaptation. ``frames_ahead`` (frames at the model rate, >= 0, may be fractional): row t
        is the response predicted at t for frame t + frames_ahead (see :class:`OnlinePredictor`).
        ``lookahead`` is its deprecated former name (a DeprecationWarning, then the same).
        ``a_map``: this person's normalised answers -> metres (see the class docstring)."""
        if lookahead is not None:
            warnings.warn("InteractionLibrary.predict(lookahead=) is deprecated: it counts frames, "
                          "pass frames_ahead=", DeprecationWarning, stacklevel=2)
            frames_ahead = lookahead
        online = self.online(behavior=behavior)
        online.frames_ahead = frames_ahead
        online.a_map = a_map
        B = np.asarray(B, dtype=np.float64)
        if B.ndim != 2:
            raise ValueError(f"B must be (frames, {self.n_features_b_}), got shape {B.shape}")
        T, H, Da = len(B), len(self.behaviors_), self.n_features_a_
        out = {"mean": np.empty((T, Da)), "variance": np.empty((T, Da)),
               "log_likelihoods": np.empty((T, H)), "selected": np.empty(T, dtype=int)}
        if self.contact is not None:
            out["model_mean"] = np.empty((T, Da))
        for t, b in enumerate(B):
            r = online.step(b)
            out["mean"][t], out["variance"][t] = r.mean, r.variance
            out["log_likelihoods"][t], out["selected"][t] = r.log_likelihoods, r.selected
            if self.contact is not None:
                out["model_mean"][t] = r.model_mean
        return out

    def online(self, behavior: str | None = None) -> "OnlinePredictor":
        self._check_fitted()
        return OnlinePredictor(self, behavior)


class _Result:
    __slots__ = ("mean", "variance", "log_likelihoods", "selected", "contact", "model_mean")

    def __init__(self, mean, variance, log_likelihoods, selected, contact=None, model_mean=None):
        self.mean, self.variance = mean, variance
        self.log_likelihoods, self.selected = log_likelihoods, selected
        self.contact = contact      # p(contact) (n,) of the selected behaviour's pairs, or None
        self.model_mean = mean if model_mean is None else model_mean   # before the contact model


class OnlinePredictor:
    """Per-frame inference over a whole library. ``step(b)`` absorbs one opponent frame and
    returns the response (every frame, from the first); ``reset()`` forgets the history (e.g.
    on tracking loss).

    ``frames_ahead`` (the lookahead in frames at the model rate, >= 0; settable at any time;
    ``lookahead`` is its deprecated former name): the response is the selected behaviour's
    prediction that many frames ahead (the stepper's ``response(h, frames_ahead=k)``); a
    fractional value interpolates linearly between the
    responses at its two neighbouring whole frames. 0 (default) is the plain response.
    ``forecast(steps)`` is the partner's predicted trajectory under the selected behaviour.

    ``a_map`` (settable; None = identity): an :class:`~interaction_learning.features.AMap`
    from the model's normalised answers to metres of the controlled body frame, where the
    contact model adapts them (its row t at the stream's frame t). With a lookahead the
    contact model meets the partner where they will be then (:meth:`_contact_frame`)."""

    _frames_ahead = 0.0
    a_map = None
    _k0, _frac = 0, 0.0

    @property
    def frames_ahead(self) -> float:
        return self._frames_ahead

    @frames_ahead.setter
    def frames_ahead(self, frames) -> None:
        f = float(frames)
        if not (np.isfinite(f) and f >= 0):
            raise ValueError(f"frames_ahead (the lookahead in frames) must be >= 0, got {frames!r}")
        problem = self.stepper.anticipation_problem() if f > 0 else None
        if problem:
            raise ValueError(problem)
        self._frames_ahead = f
        self._k0 = int(np.floor(f))
        self._frac = f - self._k0

    @property
    def lookahead(self) -> float:
        """Deprecated former name of :attr:`frames_ahead` (it counts frames, not seconds)."""
        warnings.warn("OnlinePredictor.lookahead is deprecated: use frames_ahead",
                      DeprecationWarning, stacklevel=2)
        return self.frames_ahead

    @lookahead.setter
    def lookahead(self, frames) -> None:
        warnings.warn("OnlinePredictor.lookahead is deprecated: use frames_ahead",
                      DeprecationWarning, stacklevel=2)
        self.frames_ahead = frames

    def forecast(self, steps: int):
        """(means (steps, Db), variances (steps, Db)) of the partner 1..steps frames ahead under
        the behaviour selected at the last step."""
        if self._n == 0:
            raise RuntimeError("forecast() before the first step()")
        return self.stepper.forecast(self.selector.current if self.fixed is None else self.fixed,
                                     steps)

    def __init__(self, library: InteractionLibrary, behavior: str | None = None):
        self.library = library
        self.behaviors = list(library.behaviors_)
        H = len(self.behaviors)
        if behavior is not None and behavior not in self.behaviors:
            raise ValueError(f"unknown behaviour {behavior!r}; the library has {self.behaviors}")
        self.fixed = None if behavior is None else self.behaviors.index(behavior)
        self.selector = BehaviorSelector(library.hysteresis)
        self.stepper = library.model.stepper()
        self._db = library.n_features_b_
        self.contact = getattr(library, "contact", None)
        self.calibration = getattr(library, "calibration", None)
        self._model_db = library.model.n_features_b_
        self._ring = np.zeros((int(library.window), H))
        self._ring_sum = np.zeros(H)
        self.reset()

    def _evidence(self, inc: np.ndarray) -> int:
        """Window sum of per-frame log-likelihoods, then the (hysteresis) selection."""
        self._ring_sum += inc - self._ring[self._ring_pos]
        self._ring[self._ring_pos] = inc
        self._ring_pos = (self._ring_pos + 1) % self._ring.shape[0]
        self._n += 1
        if self._n % 1000 == 0:  # re-sum now and then so rounding never accumulates
            self._ring_sum = self._ring.sum(axis=0)
        if self.fixed is not None:
            return self.fixed
        return self.selector.update(self._ring_sum)

    def reset(self) -> None:
        self._ring[:] = 0.0
        self._ring_sum[:] = 0.0
        self._ring_pos = 0
        self._n = 0
        self.selector.reset()
        self.stepper.reset()
        # the contact phase filter restarts with the stream (tracking loss, a new partner)
        self._contact_state = None if self.contact is None else self.contact.initial_state()
        self._prev_rel = None

    def _contact_frame(self, b):
        """The partner frame the contact model meets: ``b`` itself, or with a lookahead its
        partner-relative half where it will be then (constant velocity over the last frame:
        those channels are the contact model's, the interaction model forecasts only its own
        half), so the hand is sent to where the partner's hand will be when the robot gets
        there, not where it was."""
        if not self._frames_ahead:
            self._prev_rel = None
            return b
        half = self._db // 2
        rel = b[half:]
        prev, self._prev_rel = self._prev_rel, rel.copy()
        if prev is None:
            return b
        out = b.copy()
        out[half:] = rel + self._frames_ahead * (rel - prev)
        return out

    def step(self, b) -> _Result:
        b = np.asarray(b, dtype=np.float64)
        if b.shape != (self._db,):
            raise ValueError(f"frame must have {self._db} values, got shape {b.shape}")
        sel = self._evidence(self.stepper.step(b[: self._model_db]))
        if self._frames_ahead == 0.0:
            mean, var = self.stepper.response(sel)
        else:
            mean, var = self.stepper.response(sel, frames_ahead=self._k0)
            if self._frac:
                m1, v1 = self.stepper.response(sel, frames_ahead=self._k0 + 1)
                f = self._frac
                mean = (1.0 - f) * mean + f * m1
                var = (1.0 - f) * var + f * v1
        if self.calibration is not None:
            mean, var = self.calibration.apply(sel, mean, var)
        phase = model_mean = None
        if self.contact is not None:
            model_mean = mean
            b = self._contact_frame(b)
            if self.a_map is None:
                mean, phase = self.contact.adapt(mean, b, sel, var, return_phase=True,
                                                 state=self._contact_state)
            else:
                s, rest = self.a_map.row(self._n - 1)
                m, phase = self.contact.adapt(mean / s + rest, b, sel, var / (s * s),
                                              return_phase=True, state=self._contact_state)
                mean = (m - rest) * s
        return _Result(mean, var, self._ring_sum.copy(), sel, phase, model_mean)
