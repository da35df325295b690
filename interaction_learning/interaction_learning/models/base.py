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
``ValueError`` naming the array; ``model_io`` adds the file name.

Adding an algorithm = one module in this package with a subclass of :class:`InteractionModel`,
and one line in ``models/__init__.py``'s registry.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

__all__ = ["Param", "InteractionModel", "Stepper"]


@dataclass(frozen=True)
class Param:
    """One hyper-parameter: its default, type, a one-line help, optional choices / bounds.

    ``kind`` is one of "int", "float", "str", "bool", "int_or_none" (``None`` = automatic),
    "int_or_list" (an int or a list of ints to cross-validate). ``check(value)`` raises
    ValueError with the parameter's name when the value is not allowed."""

    name: str
    default: Any
    kind: str
    help: str
    choices: tuple = ()
    low: float | None = None          # inclusive lower bound for numbers
    high: float | None = None         # inclusive upper bound for numbers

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
    """

    behaviors: list

    @abstractmethod
    def reset(self) -> None: ...

    @abstractmethod
    def step(self, b: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def response(self, h: int) -> tuple[np.ndarray, np.ndarray]: ...


class InteractionModel(ABC):
    """Base class of every algorithm (see the module docstring).

    Subclasses set ``name`` (registry key, e.g. "pmim"), ``title`` (e.g. "PM-IM") and ``PARAMS``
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
