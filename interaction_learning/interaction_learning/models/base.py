"""The model protocol: what every interaction-learning algorithm implements.

An *algorithm* (PPCA-IM, PM-IM, the HMM with PPCA-IM emissions, ...) is an estimator in the
scikit-learn sense: hyper-parameters in the constructor (declared once in ``PARAMS``, from which
``train``/``evaluate`` build their flags and ``model_io`` validates model files), fitted state in
attributes ending in ``_``. It is fitted on *all* behaviours at once, so an algorithm may keep one
model per behaviour (the paper's libraries) or pool them; what it must give at run time is an
online :class:`Stepper` that, per partner frame, returns one predictive log-likelihood per
behaviour and, for any behaviour, the controlled agent's mean and per-dimension variance.

Behaviour selection (window evidence, hysteresis) is *not* the algorithm's business: the library
(:class:`interaction_learning.library.InteractionLibrary`) does it the same way for every
algorithm, from the per-frame log-likelihoods the stepper returns.

Data: ``demos`` maps behaviour name -> list of trials ``(A, B)``; ``A`` (T, Da) the controlled
agent (the part the robot plays), ``B`` (T, Db) the observed partner, at the model rate, float64.

Model files: ``to_arrays()`` returns ``(arrays, info)`` (float/int numpy arrays and a JSON-able
dict); ``from_arrays(params, arrays, info, n_features_a, n_features_b)`` rebuilds a fitted model
and must validate every array it reads (shape, dtype, finiteness, value ranges) and raise
``ValueError`` naming the array (:func:`read_array` does the common checks); ``model_io`` adds
the file name and stores the arrays under the algorithm's name as a prefix. ``info`` handed to
``from_arrays`` always carries ``"behaviors"`` (the fitted ``behaviors_``).

Adding an algorithm = one module in this package with a subclass of :class:`InteractionModel`,
and one line in ``models/__init__.py``'s registry.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .codecs import read_array

__all__ = ["Param", "InteractionModel", "Stepper", "PerBehaviorModel", "read_array", "store_params",
           "check_trials", "check_demos", "check_frames_ahead"]


@dataclass(frozen=True)
class Param:
    """One hyper-parameter: its default, type, a one-line help, optional choices / bounds.

    ``kind`` is one of "int", "float", "str", "bool", "int_or_none" (``None`` = automatic),
    "int_or_list" (an int or a list of ints to cross-validate). ``check(value)`` raises
    ValueError with the parameter's name when the value is not allowed; ``parse(text)`` turns a
    command-line word into a value. ``flag`` is the command-line name (default: ``name`` with
    dashes); ``runtime`` marks a parameter that only the stepper reads, so it may be changed on
    a fitted (loaded) model, e.g. PM-IM's response rule."""

    name: str
    default: Any
    kind: str
    help: str
    choices: tuple = ()
    low: float | None = None          # inclusive lower bound for numbers
    high: float | None = None         # inclusive upper bound for numbers
    flag: str = ""                    # command-line flag without dashes; default from the name
    runtime: bool = False             # may be changed on a fitted model (read by the stepper only)

    @property
    def cli_flag(self) -> str:
        return "--" + (self.flag or self.name.replace("_", "-"))

    def parse(self, text: str):
        """A command-line word -> checked value ("auto" = None for int_or_none; "MIN:MAX[:STEP]"
        or "a,b,c" = a list for int_or_list; true/false/1/0/yes/no for bool)."""
        t = str(text).strip()
        if self.kind == "bool":
            low = t.lower()
            if low not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(f"{self.name} must be true or false, got {text!r}")
            return low in ("true", "1", "yes")
        if self.kind == "str":
            return self.check(t)
        if self.kind == "int_or_none" and t.lower() in ("auto", "none", ""):
            return None
        if self.kind == "int_or_list" and (":" in t or "," in t):
            if ":" in t:
                parts = [self._word(int, p) for p in t.split(":")]
                if len(parts) not in (2, 3) or parts[1] < parts[0] or (len(parts) == 3 and parts[2] < 1):
                    raise ValueError(f"{self.name}: bad range {text!r} (use MIN:MAX[:STEP])")
                step = parts[2] if len(parts) == 3 else 10
                return self.check(list(range(parts[0], parts[1] + 1, step)))
            return self.check([self._word(int, p) for p in t.split(",")])
        conv = float if self.kind == "float" else int
        return self.check(self._word(conv, t))

    def _word(self, conv, t):
        try:
            return conv(t)
        except ValueError:
            raise ValueError(f"{self.name} must be {'a number' if conv is float else 'a whole number'}, "
                             f"got {t!r}") from None

    def check(self, value):
        import math
        n = self.name
        if self.kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{n} must be true or false, got {value!r}")
            return bool(value)
        if self.kind == "str":
            if not isinstance(value, str):
                raise ValueError(f"{n} must be a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ValueError(f"{n} must be one of {list(self.choices)}, got {value!r}")
            return value
        if self.kind == "int_or_none" and value is None:
            return None
        if self.kind == "int_or_list" and isinstance(value, (list, tuple)):
            if not value:
                raise ValueError(f"{n}: empty list")
            return [self._number(int, v) for v in value]
        conv = float if self.kind == "float" else int
        v = self._number(conv, value)
        if conv is float and not math.isfinite(v):
            raise ValueError(f"{n} must be finite, got {value!r}")
        return v

    def _number(self, conv, value):
        n = self.name
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"{n} must be a number, got {value!r}")
        if conv is int and float(value) != int(value):
            raise ValueError(f"{n} must be a whole number, got {value!r}")
        v = conv(value)
        if self.low is not None and not v >= self.low:
            raise ValueError(f"{n} must be >= {self.low}, got {value!r}")
        if self.high is not None and not v <= self.high:
            raise ValueError(f"{n} must be <= {self.high}, got {value!r}")
        return v


class Stepper(ABC):
    """Online, causal inference for all behaviours of one fitted model.

    ``step(b)`` absorbs one partner frame (Db,) and returns the per-frame predictive
    log-likelihood ``log p(b_t | b_<t, behaviour h)`` for every behaviour, shape (H,). It answers
    from the very first frame (history is primed, e.g. a temporal embedding repeats the first
    frame), so an offline ``predict`` over T frames gives T answers. ``response(h)`` is the
    controlled agent's (mean (Da,), variance (Da,)) under behaviour h after the last step.
    ``reset()`` forgets the history (tracking loss). Per-frame paths allocate nothing large.

    Anticipation (the paper's first future-work item is predicting the partner):
    ``response(h, frames_ahead=k)`` is the controlled agent's predicted (mean, variance) ``k``
    frames (model rate, an int >= 0) after the last step, from the state the filter holds now
    (an HMM propagates its filtered posterior k steps through its transitions, alpha A^k);
    ``frames_ahead=0`` is the plain response, by the same code path. ``forecast(h, steps)`` is the
    partner's predicted trajectory over the next ``steps`` frames, (means (steps, Db), variances
    (steps, Db)), row i at i + 1 frames ahead. A stepper that cannot anticipate raises
    ValueError saying why.
    """

    behaviors: list

    #: run-time parameter (``Param.runtime``) -> the attribute of this stepper that holds it, for
    #: those the stepper copies at construction: :meth:`set_runtime_params` changes them in place
    RUNTIME_ATTRS: ClassVar[dict] = {}

    def set_runtime_params(self, **params) -> bool:
        """Apply run-time parameters (values already checked by their :class:`Param`) to this
        running stepper, keeping its state: True when every one is in :attr:`RUNTIME_ATTRS`;
        False (nothing changed) when the caller must build a new stepper from the model."""
        if not set(params) <= set(self.RUNTIME_ATTRS):
            return False
        for name, value in params.items():
            setattr(self, self.RUNTIME_ATTRS[name], value)
        return True

    @abstractmethod
    def reset(self) -> None: ...

    @abstractmethod
    def step(self, b: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def response(self, h: int, frames_ahead: int = 0) -> tuple[np.ndarray, np.ndarray]: ...

    def forecast(self, h: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
        raise ValueError(f"{type(self).__name__} does not forecast the partner")

    def anticipation_problem(self) -> str | None:
        """Why this stepper cannot answer with a lookahead > 0 (e.g. an old model file), or None.
        Default: None if its ``response`` takes a ``frames_ahead`` argument."""
        import inspect
        if "frames_ahead" not in inspect.signature(self.response).parameters:
            return f"{type(self).__name__}.response() takes no frames_ahead: this algorithm cannot anticipate"
        return None


def check_frames_ahead(k) -> int:
    """A lookahead in frames (``frames_ahead``): an int >= 0 (ValueError otherwise)."""
    if isinstance(k, (bool, np.bool_)) or int(k) != k or k < 0:
        raise ValueError(f"frames_ahead (a lookahead in frames) must be a whole number >= 0, got {k!r}")
    return int(k)


class InteractionModel(ABC):
    """Base class of every algorithm (see the module docstring).

    Subclasses set ``name`` (registry key, e.g. "pm_im"), ``title`` (e.g. "PM-IM") and ``PARAMS``
    (tuple of :class:`Param`); the constructor takes exactly those as keyword arguments.
    Fitted attributes every algorithm sets: ``behaviors_`` (list of str), ``n_features_a_``,
    ``n_features_b_``.
    """

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    PARAMS: ClassVar[tuple] = ()

    def __init__(self, **params):
        spec = {p.name: p for p in self.PARAMS}
        unknown = sorted(set(params) - set(spec))
        if unknown:
            raise ValueError(f"{self.name}: unknown parameter(s) {unknown}; "
                             f"known: {sorted(spec)}")
        for p in self.PARAMS:
            setattr(self, p.name, params.get(p.name, p.default))

    @classmethod
    def defaults(cls) -> dict:
        return {p.name: p.default for p in cls.PARAMS}

    def get_params(self) -> dict:
        return {p.name: getattr(self, p.name) for p in self.PARAMS}

    @classmethod
    def param(cls, name: str) -> Param:
        for p in cls.PARAMS:
            if p.name == name:
                return p
        raise ValueError(f"{name!r} is not a parameter of {cls.name}; known: "
                         f"{[p.name for p in cls.PARAMS]}")

    def set_runtime_params(self, **params) -> None:
        """Change run-time parameters (``Param.runtime``) of a fitted model; others are refused."""
        for k, v in params.items():
            p = self.param(k)
            if not p.runtime:
                raise ValueError(f"{k} of {self.name} is fixed at training time; it cannot be changed "
                                 f"on a fitted model")
            setattr(self, k, p.check(v))

    def describe_behavior(self, h: int) -> str:
        """One line about behaviour h's fitted model (training progress and summaries)."""
        return ""

    def validate_params(self) -> None:
        """Check every hyper-parameter against its :class:`Param` (raises ValueError)."""
        for p in self.PARAMS:
            setattr(self, p.name, p.check(getattr(self, p.name)))

    @abstractmethod
    def fit(self, demos: dict, progress=None) -> "InteractionModel":
        """Fit on ``{behaviour: [(A, B), ...]}``; ``progress(str)`` receives progress lines."""

    @abstractmethod
    def stepper(self) -> Stepper:
        """A fresh online stepper over all behaviours."""

    @abstractmethod
    def to_arrays(self) -> tuple[dict, dict]:
        """(arrays, info) for the model file."""

    @classmethod
    @abstractmethod
    def from_arrays(cls, params: dict, arrays: dict, info: dict,
                    n_features_a: int, n_features_b: int) -> "InteractionModel":
        """Rebuild a fitted model from a file's content; validates everything it reads."""

    def check_fitted(self) -> None:
        if not hasattr(self, "behaviors_"):
            raise RuntimeError(f"this {type(self).__name__} is not fitted yet: call fit() first")


def check_trials(trials, allow_nan: bool = False, why: str = ""):
    """Validated training trials: [(A (T, Da), B (T, Db)) float64], Da, Db; every trial 2-D,
    non-empty, A and B of equal length, the same dimensions in every trial, finite (NaN
    allowed as "missing" when ``allow_nan``; ``why`` is added to the message otherwise)."""
    out, da, db = [], None, None
    for i, (A, B) in enumerate(trials):
        A = np.asarray(A, dtype=np.float64)
        B = np.asarray(B, dtype=np.float64)
        if A.ndim != 2 or B.ndim != 2 or 0 in A.shape or 0 in B.shape:
            raise ValueError(f"trial {i}: A and B must be non-empty 2-D arrays (frames x values), "
                             f"got shapes {A.shape} and {B.shape}")
        if A.shape[0] != B.shape[0]:
            raise ValueError(f"trial {i}: A has {A.shape[0]} frames, B {B.shape[0]}")
        if allow_nan:
            if np.isinf(A).any() or np.isinf(B).any():
                raise ValueError(f"trial {i} contains inf (NaN marks missing values; inf is not allowed)")
        elif not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise ValueError(f"trial {i} contains NaN or inf{why}")
        if da is None:
            da, db = A.shape[1], B.shape[1]
        elif (A.shape[1], B.shape[1]) != (da, db):
            raise ValueError(f"trial {i}: dimensions {A.shape[1]}/{B.shape[1]} differ from the first "
                             f"trial's {da}/{db}")
        out.append((A, B))
    if not out:
        raise ValueError("no trials given")
    return out, da, db


def check_demos(demos) -> tuple[dict, int, int]:
    """Validate ``{behaviour: [(A, B), ...]}``; returns (demos as float arrays, Da, Db)."""
    if not isinstance(demos, dict) or not demos:
        raise ValueError("demos must be a non-empty dict {behaviour: [(A, B), ...]}")
    out, da, db = {}, None, None
    for name, trials in demos.items():
        trials = list(trials)
        if not trials:
            raise ValueError(f"behaviour {name!r} has no trials")
        for i, trial in enumerate(trials):
            if not isinstance(trial, (tuple, list)) or len(trial) != 2:
                raise ValueError(f"behaviour {name!r} trial {i}: expected a pair (A, B)")
        try:
            conv, a, b = check_trials(trials)
        except ValueError as exc:
            raise ValueError(f"behaviour {name!r} {exc}") from None
        if da is not None and (a, b) != (da, db):
            raise ValueError(f"behaviour {name!r}: {a}/{b} features, the first behaviour has {da}/{db}")
        da, db = a, b
        out[str(name)] = conv
    return out, da, db


def store_params(obj, arguments: dict) -> None:
    """scikit-learn style constructors: keep every argument as an attribute of the same name
    (``store_params(self, locals())`` as a constructor's only line)."""
    for k, v in arguments.items():
        if k not in ("self", "__class__"):
            setattr(obj, k, v)


class PerBehaviorModel(InteractionModel):
    """Helper base for algorithms that keep one estimator per behaviour (the paper's libraries):
    ``fit`` builds ``estimators_`` (same order as ``behaviors_``) with :meth:`_new_estimator`
    and fits each on its behaviour's trials. Subclasses may regroup the trials
    (:meth:`_groups`, e.g. one shared model over all behaviours)."""

    def _new_estimator(self, behavior: str, trials: list):
        raise NotImplementedError

    def _groups(self, demos: dict) -> dict:
        return demos

    def _check_demos(self, demos) -> dict:
        demos = {str(k): list(v) for k, v in dict(demos).items()}
        if not demos:
            raise ValueError("no behaviours given")
        for name, trials in demos.items():
            if not trials:
                raise ValueError(f"behaviour {name!r} has no trials")
        return demos

    def fit(self, demos: dict, progress=None):
        import time
        self.validate_params()
        groups = self._groups(self._check_demos(demos))
        self.behaviors_, self.estimators_ = [], []
        self.n_trials_, self.n_frames_ = {}, {}
        for i, (name, trials) in enumerate(groups.items()):
            frames = int(sum(len(a) for a, _ in trials))
            if progress:
                progress(f"{self.title} behaviour {i + 1}/{len(groups)} {name!r}: "
                         f"{len(trials)} trials, {frames} frames")
            t0 = time.perf_counter()
            try:
                est = self._new_estimator(name, trials).fit(trials)
            except ValueError as exc:
                raise ValueError(f"behaviour {name!r}: {exc}") from None
            self.behaviors_.append(name)
            self.estimators_.append(est)
            self.n_trials_[name], self.n_frames_[name] = len(trials), frames
            if progress:
                progress(f"  done in {time.perf_counter() - t0:.2f} s ({self.describe_behavior(i)})")
        self.n_features_a_ = self.estimators_[0].n_features_a_
        self.n_features_b_ = self.estimators_[0].n_features_b_
        return self

    # -- model files: one set of arrays ``b<i>/...`` and one info entry per behaviour ----------
    def _estimator_arrays(self, i: int, estimator) -> tuple[dict, dict]:
        """(arrays {name: array}, info {...}) of behaviour i's fitted estimator; the arrays are
        stored as ``b<i>/<name>``."""
        raise NotImplementedError

    def _estimator_from_arrays(self, i: int, arrays: dict, entry: dict, n_features_a: int,
                               n_features_b: int):
        """Behaviour i's estimator rebuilt from ``arrays[f"b{i}/..."]`` and its info ``entry``;
        validates what it reads (:func:`read_array`), ValueError naming the array."""
        raise NotImplementedError

    def to_arrays(self):
        self.check_fitted()
        arrays, per = {}, []
        for i, (name, est) in enumerate(zip(self.behaviors_, self.estimators_)):
            own, entry = self._estimator_arrays(i, est)
            arrays.update({f"b{i}/{k}": v for k, v in own.items()})
            per.append({"name": name, "trials": int(self.n_trials_.get(name, 0)),
                        "frames": int(self.n_frames_.get(name, 0)), **entry})
        return arrays, {"behaviors": list(self.behaviors_), "per_behavior": per}

    @classmethod
    def from_arrays(cls, params, arrays, info, n_features_a, n_features_b):
        self = cls(**params)
        self.validate_params()
        behaviors = list(info["behaviors"])
        per = info.get("per_behavior", [])
        if not behaviors or not isinstance(per, list) or len(per) != len(behaviors):
            raise ValueError(f"{len(behaviors)} behaviours but {len(per)} per-behaviour entries")
        da, db = int(n_features_a), int(n_features_b)
        estimators = [self._estimator_from_arrays(i, arrays, dict(entry), da, db)
                      for i, entry in enumerate(per)]
        self._set_fitted(behaviors, estimators, da, db)
        self.n_trials_ = {b: int(e.get("trials", 0)) for b, e in zip(behaviors, per)}
        self.n_frames_ = {b: int(e.get("frames", 0)) for b, e in zip(behaviors, per)}
        return self

    def _set_fitted(self, behaviors, estimators, n_features_a, n_features_b) -> None:
        self.behaviors_, self.estimators_ = list(behaviors), list(estimators)
        self.n_features_a_, self.n_features_b_ = int(n_features_a), int(n_features_b)

    @classmethod
    def merge(cls, models) -> "PerBehaviorModel":
        """One model holding the behaviours of several fitted models of this algorithm (same
        hyper-parameters), e.g. to swap one behaviour's estimator in leave-one-out evaluation."""
        import copy
        models = list(models)
        if not models:
            raise ValueError("merge needs at least one model")
        for m in models:
            m.check_fitted()
            if type(m) is not cls or (m.n_features_a_, m.n_features_b_) != (
                    models[0].n_features_a_, models[0].n_features_b_):
                raise ValueError("merge needs fitted models of one algorithm and the same dimensions")
        out = copy.copy(models[0])
        out._set_fitted([b for m in models for b in m.behaviors_],
                        [e for m in models for e in m.estimators_],
                        models[0].n_features_a_, models[0].n_features_b_)
        if len(set(out.behaviors_)) != len(out.behaviors_):
            raise ValueError(f"merge: duplicate behaviours {out.behaviors_}")
        out.n_trials_ = {k: v for m in models for k, v in getattr(m, "n_trials_", {}).items()}
        out.n_frames_ = {k: v for m in models for k, v in getattr(m, "n_frames_", {}).items()}
        return out

    def replicate(self, n_behaviors: int) -> "PerBehaviorModel":
        """A copy whose ``n_behaviors`` behaviours all reuse behaviour 0's fitted estimator
        (for latency benchmarks over many behaviours without training them all)."""
        import copy
        self.check_fitted()
        other = copy.copy(self)
        other._set_fitted([f"b{i}" for i in range(n_behaviors)], self.estimators_[:1] * n_behaviors,
                          self.n_features_a_, self.n_features_b_)
        return other
