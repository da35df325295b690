"""Evaluation harness: project models and baselines on identical cross-validation splits.

No rclpy; importable and fast (vectorised, nothing parallel) so a model can be tuned with it::

    from interaction_learning.evaluation import Trial, evaluate
    res = evaluate(trials, methods=["ppca_im", "ridge", "promp"], features="positions",
                   group_by="group", rate=10.0, progress=print)
    res["methods"]["promp"]["rmse_cm"], res["per_behavior"]["promp"]["wave"]["recognition"]

Splits. ``group_by=None``: leave-one-trial-out (every trial is the test set once, all the
others train). ``group_by="group"``: leave-one-group-out by the trials' ``group`` (e.g. the
pair or the repetition). The splits are made once and every method sees exactly the same
training and test trials. A behaviour absent from a fold's training set is still evaluated
(its recognition is then necessarily wrong).

Metrics, computed only inside each test trial's ``active`` [start, stop) frames when given
(else all frames):

* ``features="positions"`` (A is J 3-D joints, flattened J*3, metres): ``rmse_cm`` is the root
  of the mean, over active frames *and* joints, of the squared Euclidean distance between the
  predicted and the recorded joint, in cm: ``100 sqrt(mean_{t,j} ||a^_tj - a_tj||^2)``.
* ``features="angles"`` (A the 54 canonical Euler angles): ``rmse_rad`` is the RMS over active
  frames and all angles; ``wrist_cm`` is the same RMS Euclidean error as above over the two
  wrists, from canonical forward kinematics with the demonstrator's offsets (the bag's length
  unit times ``cm_per_unit``; None when that unit is unknown); ``rmse_cm`` equals ``wrist_cm``.
  ``joint_rmse_cm`` lists the same RMS error per joint (in the order of A's joints), so that
  ``rmse_cm ** 2`` is the mean of their squares.
* ``recognition``: the fraction of active frames whose selected behaviour is the trial's.
* ``confusion`` (in the result, per recognising method): active frames per true and selected
  behaviour, pooled over folds.
* ``decision_s``: seconds from the active start to the first frame after which the selection
  stays correct to the end of the active part; a trial never decided (wrong on its last active
  frame) counts as the whole active length (and is counted in ``undecided``).

Aggregation: errors pool squared errors over all test frames of all folds (an RMSE over every
evaluated frame), recognition pools frames, decision time is the mean over trials. The same
figures are reported per behaviour. Methods that select no behaviour report ``None`` for
recognition and decision time.

Methods: the registered algorithms (:func:`interaction_learning.models.algorithm_names`; each
fitted on all behaviours of the fold's training trials and run frame by frame through
:class:`~interaction_learning.library.InteractionLibrary`, i.e. its stepper plus the window
evidence and hysteresis selection) and the baselines of :mod:`interaction_learning.baselines`.
Short training data lower the models' tau / state counts with a warning (the models do it;
the warnings appear as progress lines). A fold where a method fails is reported (in
``errors``) and skipped for that method; a trial too short or with bad values is reported and
left out before splitting.
"""
from __future__ import annotations

import dataclasses
import inspect
import time
import warnings
from dataclasses import dataclass

import numpy as np

from . import skeleton as sk
from .contract import MODEL_RATE_HZ
from .baselines import BASELINES

__all__ = ["Trial", "Method", "make_splits", "evaluate", "make_method", "method_names", "method_params",
           "trial_errors", "recognition", "check_trials", "wrist_positions", "split_single_trials",
           "lookahead_variants", "LOOKAHEAD_VARIANTS"]

@dataclass
class Trial:
    """One test/training trial: A (T, Da) controlled agent, B (T, Db) partner, model rate."""

    behavior: str
    A: np.ndarray
    B: np.ndarray
    name: str = ""
    group: str | None = None
    active: tuple | None = None          # [start, stop) frames of the interaction
    offsets: dict | None = None          # demonstrator's skeleton offsets (angle features)
    cm_per_unit: float = 1.0             # length unit of the offsets, in cm
    world: dict | None = None            # both people in one world frame (contact.world_info)

    def active_slice(self) -> slice:
        T = len(self.A)
        if self.active is None:
            return slice(0, T)
        s, e = int(self.active[0]), int(self.active[1])
        return slice(max(0, min(s, T)), max(0, min(e, T)))


def check_trials(trials, min_frames=2, report=None) -> list:
    """Trials usable for evaluation; each bad one is reported (``report(str)``) and left out."""
    good = []
    dims = None
    for tr in trials:
        why = None
        A, B = np.asarray(tr.A, dtype=np.float64), np.asarray(tr.B, dtype=np.float64)
        if A.ndim != 2 or B.ndim != 2 or len(A) != len(B):
            why = f"A {A.shape} and B {B.shape} are not two frame-aligned 2-D arrays"
        elif len(A) < min_frames:
            why = f"{len(A)} frames, fewer than {min_frames}"
        elif not (np.isfinite(A).all() and np.isfinite(B).all()):
            why = "NaN or inf values"
        elif dims is not None and (A.shape[1], B.shape[1]) != dims:
            why = f"{A.shape[1]}/{B.shape[1]} features where the others have {dims[0]}/{dims[1]}"
        else:
            sl = tr.active_slice()
            if tr.active is not None and sl.stop - sl.start < 1:
                why = f"active range {tuple(tr.active)} is empty inside {len(A)} frames"
        if why:
            if report:
                report(f"[evaluate] skipping trial {tr.name or tr.behavior!r}: {why}")
            continue
        dims = (A.shape[1], B.shape[1])
        tr.A, tr.B = A, B
        good.append(tr)
    return good


def split_single_trials(trials, parts=2, report=None) -> list:
    """A behaviour with a single trial cannot be left out and learned: cut that trial into
    ``parts`` consecutive segments that serve as its trials (reported)."""
    by = {}
    for tr in trials:
        by.setdefault(tr.behavior, []).append(tr)
    out = []
    for name, ts in by.items():
        if len(ts) == 1 and parts > 1 and len(ts[0].A) >= 2 * parts:
            tr = ts[0]
            cuts = np.array_split(np.arange(len(tr.A)), parts)
            if report:
                report(f"[evaluate] {name}: one trial, cut into {parts} segments of "
                       f"~{len(cuts[0])} frames")
            for k, c in enumerate(cuts):
                act = None
                if tr.active is not None:
                    s = max(tr.active[0] - c[0], 0)
                    e = min(tr.active[1] - c[0], len(c))
                    act = (s, e) if e > s else (0, len(c))
                out.append(Trial(name, tr.A[c], tr.B[c], f"{tr.name}#part{k}",
                                 f"{tr.group}#part{k}" if tr.group is not None else f"part{k}",
                                 act, tr.offsets, tr.cm_per_unit,
                                 world=_slice_world(tr.world, c)))
        else:
            out.extend(ts)
    return out


def _slice_world(world, index):
    from .contact import slice_world
    return slice_world(world, index)


def _with_partner_relative(trials) -> list:
    """Copies of ``trials`` whose B carries the partner-relative channels."""
    import dataclasses
    from .contact import check_world
    from .features import with_partner_relative
    out = []
    for tr in trials:
        check_world(tr.name or tr.behavior, tr.world)
        out.append(dataclasses.replace(tr, B=with_partner_relative(
            tr.B, tr.world["A_frame"], tr.world["B_world"])))
    return out


def make_splits(trials, group_by=None) -> list:
    """[(fold name, test indices, train indices)], deterministic. ``group_by=None``:
    leave-one-trial-out; ``"group"``: leave-one-group-out by ``Trial.group`` (trials without a
    group are each their own group)."""
    if group_by is None:
        return [(trials[i].name or f"trial{i}", [i], [j for j in range(len(trials)) if j != i])
                for i in range(len(trials))]
    if group_by != "group":
        raise ValueError(f"group_by must be None or 'group', got {group_by!r}")
    keys = [tr.group if tr.group is not None else f"#{i}" for i, tr in enumerate(trials)]
    folds = []
    for g in dict.fromkeys(keys):
        test = [i for i, k in enumerate(keys) if k == g]
        folds.append((str(g), test, [i for i, k in enumerate(keys) if k != g]))
    return folds


# -- methods ---------------------------------------------------------------------------------
class Method:
    """A named way of answering: ``fit(demos)`` then ``run(B)`` -> (mean (T, Da), selected
    behaviour index per frame (T,) or None); ``behaviors`` the fitted behaviours' order.
    ``run(B, lookahead=k)``: row t predicted at t for frame t + k (only methods that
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

    def run(self, B, lookahead=0, a_map=None):
        if lookahead:
            if self._run_ahead is None:
                raise ValueError(f"{self.name} cannot predict ahead")
            return self._run_ahead(self._state, B, lookahead, a_map)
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
                contact_model=None) -> Method:
    """The method ``name`` with hyper-parameters ``params`` (a dict of constructor arguments;
    unknown ones are an error naming the method). Registered algorithms run through
    :class:`~interaction_learning.library.InteractionLibrary` (``window``, ``hysteresis``);
    ``contact_model`` (a dict of :class:`~interaction_learning.contact.ContactModel` arguments)
    gives that library a contact model; a baseline has none and then sees, like the library's
    model, only the partner in their own frame (B's first half), not the partner-relative
    channels."""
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

    def fit(demos, a_maps=None, groups=None):
        contact = None
        if contact_model is not None:
            from .contact import ContactModel
            contact = ContactModel(**contact_model)
        lib = InteractionLibrary(cls(**params), window=window, hysteresis=hysteresis,
                                 contact=contact)
        return _fit_reporting(lambda: lib.fit(demos, a_maps=a_maps, groups=groups), name, report)

    def run(lib, B, a_map=None):
        r = lib.predict(B, a_map=a_map)
        return r["mean"], r["selected"]

    def run_ahead(lib, B, k, a_map=None):
        r = lib.predict(B, lookahead=k, a_map=a_map)
        return r["mean"], r["selected"]

    def run_contact(lib, B, a_map=None):
        if lib.contact is None:
            return None
        r = lib.predict(B, a_map=a_map)
        return r["mean"], r["model_mean"], r["selected"]
    return Method(name, fit, run, run_ahead, run_contact)


# -- anticipation (issue 22) -----------------------------------------------------------------
LOOKAHEAD_VARIANTS = ("hold_last", "const_velocity", "now")


def lookahead_variants(meth: Method, trial: Trial, k: int, a_map=None):
    """The answers ``evaluate(lookahead=...)`` scores for one test trial, ``k`` frames ahead:
    {suffix: (prediction for frame t (T, Da), selection or None)} and the trial restricted to
    the frames t >= k (where a prediction made at t - k exists). Suffix "" is the method's own
    prediction made at t - k for t (a method that cannot anticipate: its answer at t - k, i.e.
    hold-last); "/hold_last" the answer at t - k; "/const_velocity" the answer at t - k
    extrapolated at its velocity then, ``a_{t-k} + k (a_{t-k} - a_{t-k-1})``; "/now" the
    answer at t itself (the error at +0 s on the same frames)."""
    import dataclasses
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
        ahead, sel_a = meth.run(trial.B, lookahead=k, a_map=a_map)
        out[""] = (later(np.asarray(ahead, dtype=np.float64)), None if sel_a is None else later(sel_a))
    else:
        out[""] = (later(now), None if sel is None else later(np.asarray(sel)))
    return out, shifted


# -- metrics ---------------------------------------------------------------------------------
def wrist_positions(A, offsets=None) -> np.ndarray:
    """(T, 2, 3) left and right wrist positions (canonical FK, root at the origin)."""
    p, _ = sk.forward_kinematics(A, offsets, root_positions=np.zeros((len(A), 3)))
    return p[:, [sk.JOINTS.index("LeftHand"), sk.JOINTS.index("RightHand")]]


def trial_errors(pred, trial: Trial, features: str) -> dict:
    """Sums of squared errors and counts over the trial's active frames (pooled later):
    ``sq_cm`` / ``n_cm`` (squared Euclidean joint errors in cm^2, per joint and frame); for
    positions also ``sq_cm_joint`` (J,) (the same sums per joint) and ``n_frames``; for
    angles ``sq_rad`` / ``n_rad``."""
    sl = trial.active_slice()
    P, A = np.asarray(pred)[sl], trial.A[sl]
    if features == "positions":
        if A.shape[1] % 3:
            raise ValueError(f"positions features need J*3 columns, got {A.shape[1]}")
        d2 = np.sum(((P - A) * 100.0).reshape(len(A), -1, 3) ** 2, axis=2)   # (T, J) cm^2
        return {"sq_cm": float(d2.sum()), "n_cm": int(d2.size),
                "sq_cm_joint": d2.sum(axis=0), "n_frames": int(len(A))}
    if features != "angles":
        raise ValueError(f"features must be 'angles' or 'positions', got {features!r}")
    err = (np.linalg.norm(wrist_positions(P, trial.offsets) - wrist_positions(A, trial.offsets),
                          axis=2) * trial.cm_per_unit)
    return {"sq_cm": float(np.sum(err ** 2)), "n_cm": int(err.size),
            "sq_rad": float(np.sum((P - A) ** 2)), "n_rad": int(A.size)}


def recognition(selected, names, truth, active: slice, rate) -> dict:
    """Correct active frames, their count, and the decision time [s] (see module docstring)."""
    sel = np.asarray(selected)[active]
    n = sel.size
    if n == 0:
        return {"correct": 0, "frames": 0, "decision_s": None, "decided": False}
    correct = np.array([names[i] == truth if 0 <= i < len(names) else False for i in sel])
    wrong = np.flatnonzero(~correct)
    decided = not (wrong.size and wrong[-1] == n - 1)
    first = 0 if wrong.size == 0 else int(wrong[-1]) + 1
    counts = {}
    for i in sel:                  # the selected behaviours' frames (the confusion matrix's row)
        key = names[i] if 0 <= i < len(names) else "none"
        counts[key] = counts.get(key, 0) + 1
    return {"correct": int(correct.sum()), "frames": int(n),
            "decision_s": (first if decided else n) / float(rate), "decided": bool(decided),
            "selected": counts}


class _Acc:
    """Pooled figures of one method (overall or for one behaviour)."""

    def __init__(self):
        self.sq_cm = self.sq_rad = 0.0
        self.n_cm = self.n_rad = 0
        self.correct = self.frames = 0
        self.decisions = []
        self.undecided = 0
        self.trials = 0
        self.sq_joint = None              # (J,) per-joint sums (positions)
        self.n_frames = 0

    def add(self, err, rec):
        self.trials += 1
        if "sq_cm_joint" in err:
            sj = np.asarray(err["sq_cm_joint"], dtype=np.float64)
            self.sq_joint = sj.copy() if self.sq_joint is None else self.sq_joint + sj
            self.n_frames += err["n_frames"]
        self.sq_cm += err["sq_cm"]
        self.n_cm += err["n_cm"]
        self.sq_rad += err.get("sq_rad", 0.0)
        self.n_rad += err.get("n_rad", 0)
        if rec is not None:
            self.correct += rec["correct"]
            self.frames += rec["frames"]
            if rec["decision_s"] is not None:
                self.decisions.append(rec["decision_s"])
                self.undecided += 0 if rec["decided"] else 1

    def summary(self, features, recognises):
        def root(sq, n):    # None when nothing was scored or the length unit is unknown
            v = float(np.sqrt(sq / n)) if n else float("nan")
            return v if np.isfinite(v) else None
        out = {"rmse_cm": root(self.sq_cm, self.n_cm),
               "recognition": (self.correct / self.frames if recognises and self.frames else None),
               "decision_s": (float(np.mean(self.decisions))
                              if recognises and self.decisions else None)}
        if self.sq_joint is not None and self.n_frames:
            out["joint_rmse_cm"] = [float(v) for v in np.sqrt(self.sq_joint / self.n_frames)]
        if features == "angles":
            out["rmse_rad"] = root(self.sq_rad, self.n_rad)
            out["wrist_cm"] = out["rmse_cm"]
        out["trials"] = self.trials
        if recognises:
            out["undecided"] = self.undecided
        return out


def _feature_views(trials, features, feature_options, joint_names, report=None) -> list:
    """Per trial (A the models see, B the models see, answer -> metres of the recorded A);
    with size normalisation ``report(line)`` says which segments were measured and who was
    left unscaled (:func:`features.describe_size_report`)."""
    from .features import AMap, FeatureTransform, describe_size_report, size_report
    ft = FeatureTransform.from_options(feature_options)
    if not ft.active:
        return [(tr.A, tr.B, AMap.identity()) for tr in trials]
    if features != "positions":
        raise ValueError(f"feature_options {feature_options} need position features, not {features!r}")
    if joint_names is None:
        raise ValueError("feature_options need joint_names = (controlled joints, partner joints)")
    names_a, names_b = joint_names
    out = []
    for tr in trials:
        An, back = ft.transform_a(tr.A, names_a)     # back: the exact inverse for this person
        out.append((An, ft.transform_b(tr.B, names_b), back))
    if ft.size_normalised and report:
        for who, names, X in (("the controlled people", names_a, [tr.A for tr in trials]),
                              ("the partners", names_b, [ft.partner_input(tr.B) for tr in trials])):
            report("[evaluate] " + describe_size_report(
                size_report([ft.size_estimate(x, names) for x in X]), who))
    return out


def evaluate(trials, methods, features="positions", group_by=None, rate=MODEL_RATE_HZ, params=None,
             window=10, hysteresis=2.0, seed=0, progress=None, feature_options=None,
             joint_names=None, factories=None, lookahead=None, contact=None,
             contact_radius=None, partner_relative=False, contact_model=None) -> dict:
    """Cross-validate ``methods`` (names, see :func:`method_names`) on ``trials``.

    ``params``: {method name: {constructor argument: value}}. ``progress(str)`` gets one line
    per fold and every skipped trial or failed fold. Returns ``{"methods": {name: summary},
    "per_behavior": {name: {behaviour: summary}}, "folds": [...], "errors": [...],
    "behaviors": [...], "seconds": {name: fit+run seconds}}`` (see the module docstring for the
    figures).

    ``feature_options`` (positions only; :class:`features.FeatureTransform`, e.g.
    ``{"size_normalised": True}``) and ``joint_names`` = (controlled, partner) joint names:
    every method -- models and baselines alike -- is fitted and run on the transformed
    features of each trial, and its answer is mapped back to the test person's metres (their
    own size from their first frames) before it is scored against the recorded A.

    ``factories`` {method name: factory(report) -> unfitted method}: build that method so
    instead of :func:`make_method` (e.g. :func:`tuning.tuned_factories`: hyper-parameters by
    inner cross-validation on each fold's training trials; such a method's ``fit`` gets the
    training trials' groups and active ranges too, and its ``record()`` lands in the fold's
    ``tuning``).

    ``lookahead`` (seconds, None: off): score the response predicted at t for t + S against the
    truth at t + S (S rounded to whole frames at ``rate``), on the frames t + S inside the
    active part; each method NAME is then reported as NAME (its prediction ahead, see
    :func:`lookahead_variants`) next to NAME/hold_last, NAME/const_velocity and NAME/now (the
    error at +0 s on the same frames); the result gains ``lookahead_s`` and
    ``lookahead_frames``.

    ``contact``: [(controlled joint, partner joint)] names (positions features, every trial
    with ``world``): each method's summary (overall and per behaviour) then has ``"contact"``
    (:mod:`interaction_learning.contact`: frames, reach_rate, median_miss_cm, mean_miss_cm,
    onset_lag_s, never_reached, episodes) within ``contact_radius`` m (default 0.10), and with
    more than one pair ``"contact_pairs"`` ({"A:B": the same figures}).

    ``partner_relative``: B gets the partner's joints in the controlled person's frame appended
    (:func:`~interaction_learning.features.with_partner_relative`; every trial needs ``world``).
    ``contact_model``: a dict of :class:`~interaction_learning.contact.ContactModel` arguments
    (implies ``partner_relative``): every registered algorithm's library adapts its responses
    to the partner's real joints (see :mod:`interaction_learning.contact`), and is also
    reported as NAME/no_contact: the same fitted model's answers before the adaptation, so
    the two rows differ by the contact model only. Both combine with ``feature_options``
    (not velocity): the partner-relative channels stay in metres, the contact model adapts
    the answers in the test person's metres (their AMap, as scored)."""
    say = progress or (lambda s: None)
    k_ahead = None
    if lookahead is not None:
        if not (np.isfinite(lookahead) and lookahead >= 0):
            raise ValueError(f"lookahead must be >= 0 s, got {lookahead!r}")
        k_ahead = int(round(float(lookahead) * rate))
    params = params or {}
    trials = check_trials(list(trials), report=say)
    if not trials:
        raise ValueError("no usable trials")
    if partner_relative or contact_model is not None:
        from .features import check_feature_options
        feature_options = check_feature_options(dict(feature_options or {}, partner_relative=True))
        trials = _with_partner_relative(trials)
    elif (feature_options or {}).get("partner_in_my_frame"):
        trials = _with_partner_relative(trials)    # the model input is B's second half
    behaviors = sorted({t.behavior for t in trials})
    pairs = [tuple(p) for p in (contact or [])]
    if pairs:
        from .contact import DEFAULT_RADIUS, ContactAccumulator, contact_trial, resolve_pairs
        if features != "positions":
            raise ValueError("contact: needs features 'positions' (joints in a world frame)")
        radius = DEFAULT_RADIUS if contact_radius is None else float(contact_radius)
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"contact: the radius must be a positive number of metres, got {radius!r}")
        pair_idx = [resolve_pairs(pairs, tr.world, tr.name or tr.behavior) for tr in trials]
    splits = make_splits(trials, group_by)
    views = _feature_views(trials, features, feature_options, joint_names, say)
    methods = list(methods)
    known = method_names()
    for m in methods:
        if m not in known:
            raise ValueError(f"unknown method {m!r}; known: {', '.join(known)}")
    from .models import algorithm_names
    with_contact = set(algorithm_names()) if contact_model is not None else set()
    keys = {m: [m] + ([m + v for v in ("/hold_last", "/const_velocity", "/now")]
                      if k_ahead is not None else [])
            + ([m + "/no_contact"] if m in with_contact and k_ahead is None else [])
            for m in methods}
    every = [key for m in methods for key in keys[m]]
    scored_contact = [key for key in every if key in methods or key.endswith("/no_contact")]
    if pairs:
        c_all = {m: ContactAccumulator(len(pairs)) for m in scored_contact}
        c_beh = {m: {b: ContactAccumulator(len(pairs)) for b in behaviors} for m in scored_contact}
    overall = {m: _Acc() for m in every}
    per_b = {m: {b: _Acc() for b in behaviors} for m in every}
    recognises = {m: False for m in every}
    seconds = {m: 0.0 for m in methods}
    folds, errors = [], []
    confusion = {}               # {method: {true behaviour: {selected behaviour: frames}}}
    said = set()

    def say_once(line):      # the same warning from every fold is said once
        if line not in said:
            said.add(line)
            say(line)
    t_start = time.perf_counter()
    for k, (fold, test, train) in enumerate(splits):
        demos, groups, actives, maps = {}, {}, {}, {}
        for j in train:
            demos.setdefault(trials[j].behavior, []).append(views[j][:2])
            maps.setdefault(trials[j].behavior, []).append(views[j][2])
            groups.setdefault(trials[j].behavior, []).append(
                trials[j].group if trials[j].group is not None else trials[j].name)
            actives.setdefault(trials[j].behavior, []).append(trials[j].active)
        demos = {b: demos[b] for b in sorted(demos)}
        entry = {"fold": fold, "test": [trials[i].name for i in test],
                 "behaviors": sorted({trials[i].behavior for i in test}), "methods": {}}
        if not demos:
            errors.append({"fold": fold, "method": None, "error": "no training trials"})
            say(f"[evaluate] fold {fold}: no training trials, skipped")
            continue
        line = []
        for m in methods:
            t0 = time.perf_counter()
            acc = _Acc()
            try:
                contact_data = ({"a_maps": maps, "groups": groups} if m in with_contact else {})
                if factories and m in factories:
                    meth = factories[m](say)
                    meth.fit(demos, groups, actives, **({"a_maps": maps} if contact_data else {}))
                    entry.setdefault("tuning", {})[m] = meth.record()
                else:
                    meth = make_method(m, params.get(m), window, hysteresis, seed, say_once,
                                       contact_model).fit(demos, **contact_data)
                results = []
                for i in test:
                    tr = trials[i]
                    An, Bn, back = views[i]
                    if k_ahead is None:
                        both = meth.run_contact(Bn, back) if m in with_contact else None
                        answers = ({"": meth.run(Bn, a_map=back)} if both is None else
                                   {"": (both[0], both[2]), "/no_contact": (both[1], both[2])})
                        scored = tr
                    else:
                        answers, shifted = lookahead_variants(
                            meth, dataclasses.replace(tr, A=An, B=Bn), k_ahead, back)
                        scored = dataclasses.replace(tr, active=shifted.active)
                    for suffix, (mean, sel) in answers.items():
                        mean = np.asarray(mean)
                        if mean.shape != An.shape:
                            raise ValueError(f"answered {mean.shape} for a trial of shape {An.shape}")
                        mean = back(mean)
                        err = trial_errors(mean, scored, features)
                        rec = (None if sel is None else
                               recognition(sel, meth.behaviors, tr.behavior, scored.active_slice(), rate))
                        con = (contact_trial(mean, tr.world, pair_idx[i], scored.active_slice(),
                                             radius, rate)
                               if pairs and suffix in ("", "/no_contact") else None)
                        results.append((m + suffix, tr, err, rec, con))
            except Exception as exc:  # one failing fold/method is reported, never a traceback
                msg = f"{type(exc).__name__}: {exc}"
                errors.append({"fold": fold, "method": m, "error": msg})
                say(f"[evaluate] fold {fold}: {m} failed ({msg}); skipped")
                seconds[m] += time.perf_counter() - t0
                continue
            for key, tr, err, rec, con in results:
                if con is not None:
                    c_all[key].add(con)
                    c_beh[key][tr.behavior].add(con)
                recognises[key] |= rec is not None
                if key == m:
                    if rec is not None:
                        row = confusion.setdefault(m, {}).setdefault(tr.behavior, {})
                        for name, c in rec.get("selected", {}).items():
                            row[name] = row.get(name, 0) + c
                    acc.add(err, rec)
                overall[key].add(err, rec)
                per_b[key][tr.behavior].add(err, rec)
            seconds[m] += time.perf_counter() - t0
            entry["methods"][m] = acc.summary(features, recognises[m])
            s = entry["methods"][m]
            err_txt = (f"{s['rmse_cm']:.1f} cm" if s["rmse_cm"] is not None else
                       f"{s['rmse_rad']:.3f} rad" if s.get("rmse_rad") is not None else "-")
            line.append(f"{m} {err_txt}" + (
                f" {100 * s['recognition']:.0f} %" if s.get("recognition") is not None else ""))
        folds.append(entry)
        say(f"[evaluate] fold {k + 1}/{len(splits)} {fold} ({time.perf_counter() - t_start:.0f} s): "
            + ", ".join(line))
    summaries = {m: overall[m].summary(features, recognises[m]) for m in every}
    per_behavior = {m: {b: per_b[m][b].summary(features, recognises[m]) for b in behaviors}
                    for m in every}
    if pairs:
        names = [f"{a}:{b}" for a, b in pairs]
        for m in scored_contact:
            for s, acc in [(summaries[m], c_all[m])] + [(per_behavior[m][b], c_beh[m][b])
                                                          for b in behaviors]:
                s["contact"] = acc.summary()
                if len(pairs) > 1:
                    s["contact_pairs"] = dict(zip(names, acc.per_pair()))
    out = {"methods": summaries, "per_behavior": per_behavior,
           "folds": folds, "errors": errors, "behaviors": behaviors,
           "seconds": seconds, "features": features, "confusion": confusion,
           "split": "leave-one-group-out" if group_by else "leave-one-trial-out",
           "contact_radius": radius if pairs else None}
    if k_ahead is not None:
        out["lookahead_s"] = float(lookahead)
        out["lookahead_frames"] = k_ahead
        for m in methods:
            out["methods"][m]["anticipates"] = make_method(m, params.get(m)).anticipates
    return out

