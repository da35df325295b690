"""The methods :func:`interaction_learning.evaluation.evaluate` compares, behind one interface.

:class:`Method` (``fit(demos)``, ``run(B)``) wraps a registered algorithm (run frame by frame
through :class:`~interaction_learning.library.InteractionLibrary`: its stepper, the window
evidence, the hysteresis selection, optionally a contact model) or a baseline of
:mod:`interaction_learning.baselines`; :func:`make_method` builds one by name with its
hyper-parameters. :func:`lookahead_variants` gives the answers ``evaluate(lookahead_s=...)``
scores. No rclpy.
"""
from __future__ import annotations

import dataclasses
import inspect
import warnings

import numpy as np

from .baselines import BASELINES

__all__ = ["Method", "make_method", "method_names", "method_params", "lookahead_variants",
           "LOOKAHEAD_VARIANTS", "POSITION_PARAMS", "with_position_params"]

#: Hyper-parameters the command-line tools give an algorithm with ``--features positions``
#: unless told otherwise (what the development protocol on new partners keeps,
#: doc/new_partners.md): PM-IM's states as stages of the behaviour in time order (``init``
#: time, transitions still ergodic) instead of the paper's K-means clusters of poses, which on
#: the paper's own angle data keep their recognition edge and stay its default.
POSITION_PARAMS = {"pm_im": {"init": "time"}}


def with_position_params(params: dict, methods, features: str) -> dict:
    """``params`` {method: {name: value}} with :data:`POSITION_PARAMS` filled in where unset,
    for position features (angles: unchanged)."""
    out = {m: dict(p) for m, p in (params or {}).items()}
    if features != "positions":
        return out
    for m in methods:
        for k, v in POSITION_PARAMS.get(m, {}).items():
            out.setdefault(m, {}).setdefault(k, v)
    return out


class Method:
    """A named way of answering: ``fit(demos)`` then ``run(B)`` -> (mean (T, Da), selected
    behaviour index per frame (T,) or None); ``behaviors`` the fitted behaviours' order.
    ``run(B, frames_ahead=k)``: row t predicted at t for frame t + k (only methods that
    ``anticipates``: the registered algorithms). ``fit(demos, a_maps=, groups=)`` and
    ``run(B, a_map=)``: what a registered algorithm's contact model needs (see
    :class:`~interaction_learning.library.InteractionLibrary`); the baselines ignore them.
    ``run_contact(B, a_map)``: (adapted answer, the model's answer before the contact model,
    selection) of a method with a contact model, else None."""

    def __init__(self, name, fit, run, run_ahead=None, run_contact=None):
        self.name = name
        self._fit, self._run, self._run_ahead = fit, run, run_ahead
        self._run_contact = run_contact
        self.behaviors = []

    @property
    def anticipates(self) -> bool:
        return self._run_ahead is not None

    def fit(self, demos, **contact_data):
        self.behaviors = list(demos)
        self._state = self._fit(demos, **contact_data)
        return self

    def run(self, B, frames_ahead=0, a_map=None):
        if frames_ahead:
            if self._run_ahead is None:
                raise ValueError(f"{self.name} cannot predict ahead")
            return self._run_ahead(self._state, B, frames_ahead, a_map)
        return self._run(self._state, B, a_map)

    def run_contact(self, B, a_map=None):
        return None if self._run_contact is None else self._run_contact(self._state, B, a_map)


def method_names() -> tuple:
    """Every method name evaluate knows: the registered algorithms, then the baselines."""
    from .models import algorithm_names
    return tuple(algorithm_names()) + tuple(BASELINES)


def method_params(name) -> set:
    """The hyper-parameter names method ``name`` accepts."""
    if name in BASELINES:
        return set(inspect.signature(BASELINES[name]).parameters)
    from .models import get_algorithm
    return {p.name for p in get_algorithm(name).PARAMS}


def _fit_reporting(fit, name, report):
    """Run ``fit()``; the UserWarnings it raises (e.g. tau or states lowered for short data)
    become progress lines."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fit()
    for w in caught:
        if issubclass(w.category, UserWarning) and report:
            report(f"[evaluate] {name}: {w.message}")
    return out


def make_method(name, params=None, window=10, hysteresis=2.0, seed=0, report=None,
                contact_model=None, calibration=None) -> Method:
    """The method ``name`` with hyper-parameters ``params`` (a dict of constructor arguments;
    unknown ones are an error naming the method). Registered algorithms run through
    :class:`~interaction_learning.library.InteractionLibrary` (``window``, ``hysteresis``);
    ``contact_model`` (a dict of :class:`~interaction_learning.contact.ContactModel` arguments)
    gives that library a contact model; a baseline has none and then sees, like the library's
    model, only the partner in their own frame (B's first half), not the partner-relative
    channels. ``calibration`` (a dict of :class:`~interaction_learning.recalibration.
    ResponseCalibration` arguments) gives a registered algorithm's library the calibration of
    its answers (learnt in ``fit`` from ``groups``; the baselines have none)."""
    params = dict(params or {})
    if name in BASELINES:
        cls = BASELINES[name]
        if "random_state" in inspect.signature(cls).parameters:
            params.setdefault("random_state", seed)
        from .features import own_channels
        own = own_channels if contact_model is not None else (lambda B: B)

        def fit(demos, **_):
            demos = {h: [(A, own(B)) for A, B in ts] for h, ts in demos.items()}
            return _fit_reporting(lambda: cls(**params).fit(demos), name, report)

        def run(est, B, a_map=None):
            B = own(B)
            if hasattr(est, "predict_behavior"):
                mean, sel, _, _ = est.predict_behavior(B)
                return mean, sel
            return est.predict(B), None
        return Method(name, fit, run)

    from .library import InteractionLibrary
    from .models import algorithm_names, get_algorithm
    if name not in algorithm_names():
        raise ValueError(f"unknown method {name!r}; known: {', '.join(method_names())}")
    cls = get_algorithm(name)
    if "random_state" in {p.name for p in cls.PARAMS}:
        params.setdefault("random_state", seed)

    def fit(demos, a_maps=None, groups=None, actives=None):
        contact = cal = None
        if contact_model is not None:
            from .contact import ContactModel
            contact = ContactModel(**contact_model)
        if calibration is not None:
            from .recalibration import ResponseCalibration
            cal = ResponseCalibration(**calibration)
        lib = InteractionLibrary(cls(**params), window=window, hysteresis=hysteresis,
                                 contact=contact, calibration=cal)
        lib = _fit_reporting(lambda: lib.fit(demos, a_maps=a_maps, groups=groups, actives=actives),
                             name, report)
        rep = getattr(lib, "calibration_report_", None)
        if calibration is not None and report:
            report(f"[evaluate] {name}: answers recalibrated on cross-fitted answers to unseen "
                   f"groups ({rep['groups']} groups, {rep['folds']} folds)" if rep["on"] else
                   f"[evaluate] {name}: answers not recalibrated ({rep['reason']})")
        return lib

    def run(lib, B, a_map=None):
        r = lib.predict(B, a_map=a_map)
        return r["mean"], r["selected"]

    def run_ahead(lib, B, frames_ahead, a_map=None):
        r = lib.predict(B, frames_ahead=frames_ahead, a_map=a_map)
        return r["mean"], r["selected"]

    def run_contact(lib, B, a_map=None):
        if lib.contact is None:
            return None
        r = lib.predict(B, a_map=a_map)
        return r["mean"], r["model_mean"], r["selected"]
    return Method(name, fit, run, run_ahead, run_contact)


# -- anticipation ----------------------------------------------------------------------------
LOOKAHEAD_VARIANTS = ("hold_last", "const_velocity", "now")


def lookahead_variants(meth: Method, trial, frames_ahead: int, a_map=None):
    """The answers ``evaluate(lookahead_s=...)`` scores for one test trial, ``frames_ahead`` (k)
    frames ahead:
    {suffix: (prediction for frame t (T, Da), selection or None)} and the trial restricted to
    the frames t >= k (where a prediction made at t - k exists). Suffix "" is the method's own
    prediction made at t - k for t (a method that cannot anticipate: its answer at t - k, i.e.
    hold-last); "/hold_last" the answer at t - k; "/const_velocity" the answer at t - k
    extrapolated at its velocity then, ``a_{t-k} + k (a_{t-k} - a_{t-k-1})``; "/now" the
    answer at t itself (the error at +0 s on the same frames)."""
    k = frames_ahead
    now, sel = meth.run(trial.B, a_map=a_map)
    now = np.asarray(now, dtype=np.float64)
    T = len(now)
    sl = trial.active_slice()
    shifted = dataclasses.replace(trial, active=(max(sl.start, k), max(sl.stop, max(sl.start, k))))

    def later(P):           # row t = P[t - k]; the first k rows (never scored) repeat row 0
        return np.concatenate([np.repeat(P[:1], k, axis=0), P[:T - k]]) if k else P
    vel = np.diff(now, axis=0, prepend=now[:1])
    out = {"/hold_last": (later(now), None), "/const_velocity": (later(now + k * vel), None),
           "/now": (now, None)}
    if meth.anticipates:
        ahead, sel_a = meth.run(trial.B, frames_ahead=k, a_map=a_map)
        out[""] = (later(np.asarray(ahead, dtype=np.float64)), None if sel_a is None else later(sel_a))
    else:
        out[""] = (later(now), None if sel is None else later(np.asarray(sel)))
    return out, shifted
