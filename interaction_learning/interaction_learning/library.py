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

import numpy as np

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

    ``fit(demos, progress=None)`` fits the model; ``behaviors_``, ``n_features_a_``,
    ``n_features_b_`` are the model's; ``fit_seconds_`` the training time.
    """

    def __init__(self, model, window=_SEL["window"], hysteresis=_SEL["hysteresis"], contact=None,
                 **params):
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

    @property
    def algorithm(self) -> str:
        return self.model.name

    def selection_params(self) -> dict:
        return {"window": self.window, "hysteresis": self.hysteresis}

    def fit(self, demos, progress=None) -> "InteractionLibrary":
        """``demos``: mapping behaviour name -> list of (A, B) trials."""
        t0 = time.perf_counter()
        self.model.fit(self._model_demos(demos), progress)
        if self.contact is not None:
            self.contact.fit(demos, self.model.behaviors_)
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    @property
    def _split(self) -> bool:
        """The model sees only the first half of B (the contact model reads the rest)."""
        c = self.contact
        return c is not None and not c.model_sees_relative

    def _model_demos(self, demos):
        if not self._split:
            return demos
        return {h: [(A, np.asarray(B)[:, : np.asarray(B).shape[1] // 2]) for A, B in ts]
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

    def predict(self, B, behavior: str | None = None, lookahead: float = 0.0):
        """Offline run over one opponent trial B (T, Db), identical to feeding ``online()``
        frame by frame. Returns dict with ``mean`` (T, Da), ``variance`` (T, Da),
        ``log_likelihoods`` (T, H) window evidence, ``selected`` (T,) behaviour indices.
        ``lookahead`` (frames at the model rate, >= 0, may be fractional): row t is the
        response predicted at t for frame t + lookahead (see :class:`OnlinePredictor`)."""
        online = self.online(behavior=behavior)
        online.lookahead = lookahead
        B = np.asarray(B, dtype=np.float64)
        if B.ndim != 2:
            raise ValueError(f"B must be (frames, {self.n_features_b_}), got shape {B.shape}")
        T, H, Da = len(B), len(self.behaviors_), self.n_features_a_
        out = {"mean": np.empty((T, Da)), "variance": np.empty((T, Da)),
               "log_likelihoods": np.empty((T, H)), "selected": np.empty(T, dtype=int)}
        for t, b in enumerate(B):
            r = online.step(b)
            out["mean"][t], out["variance"][t] = r.mean, r.variance
            out["log_likelihoods"][t], out["selected"][t] = r.log_likelihoods, r.selected
        return out

    def online(self, behavior: str | None = None) -> "OnlinePredictor":
        self._check_fitted()
        return OnlinePredictor(self, behavior)


class _Result:
    __slots__ = ("mean", "variance", "log_likelihoods", "selected", "contact")

    def __init__(self, mean, variance, log_likelihoods, selected, contact=None):
        self.mean, self.variance = mean, variance
        self.log_likelihoods, self.selected = log_likelihoods, selected
        self.contact = contact      # p(contact) (n,) of the selected behaviour's pairs, or None


class OnlinePredictor:
    """Per-frame inference over a whole library. ``step(b)`` absorbs one opponent frame and
    returns the response (every frame, from the first); ``reset()`` forgets the history (e.g.
    on tracking loss).

    ``lookahead`` (frames at the model rate, >= 0; settable at any time): the response is the
    selected behaviour's prediction that many frames ahead (the stepper's
    ``response(h, lookahead=k)``); a fractional lookahead interpolates linearly between the
    responses at its two neighbouring whole frames. 0 (default) is the plain response.
    ``forecast(steps)`` is the partner's predicted trajectory under the selected behaviour."""

    _lookahead = 0.0
    _k0, _frac = 0, 0.0

    @property
    def lookahead(self) -> float:
        return self._lookahead

    @lookahead.setter
    def lookahead(self, frames) -> None:
        f = float(frames)
        if not (np.isfinite(f) and f >= 0):
            raise ValueError(f"lookahead must be >= 0 frames, got {frames!r}")
        problem = self.stepper.anticipation_problem() if f > 0 else None
        if problem:
            raise ValueError(problem)
        self._lookahead = f
        self._k0 = int(np.floor(f))
        self._frac = f - self._k0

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

    def step(self, b) -> _Result:
        b = np.asarray(b, dtype=np.float64)
        if b.shape != (self._db,):
            raise ValueError(f"frame must have {self._db} values, got shape {b.shape}")
        sel = self._evidence(self.stepper.step(b[: self._model_db]))
        if self._lookahead == 0.0:
            mean, var = self.stepper.response(sel)
        else:
            mean, var = self.stepper.response(sel, lookahead=self._k0)
            if self._frac:
                m1, v1 = self.stepper.response(sel, lookahead=self._k0 + 1)
                f = self._frac
                mean = (1.0 - f) * mean + f * m1
                var = (1.0 - f) * var + f * v1
        phase = None
        if self.contact is not None:
            mean, phase = self.contact.adapt(mean, b, sel, var, return_phase=True)
        return _Result(mean, var, self._ring_sum.copy(), sel, phase)
