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

* ``recognition_evidence`` / ``recognition_combined`` (and their ``decision_s_*``; with
  ``lookalike_evidence`` only): the same figures of the look-alike evidence recogniser alone
  and of its combination with the method's selection (:func:`evaluate`).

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

How it runs: the options (:class:`EvaluationConfig`) and the trials are checked and split once
(``_prepare``); each fold (``run_fold``: fit every method on its training trials, score it on
its test trials) is independent, run here or as one task of a Dask cluster (``scheduler``,
:mod:`interaction_learning.cluster`); the folds' figures are pooled in fold order
(``_Totals``), so both give the same result. The methods are :mod:`interaction_learning.methods`,
the per-trial figures :mod:`interaction_learning.scoring`.
"""
from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass

import numpy as np

from .contract import MODEL_RATE_HZ
from .methods import (LOOKAHEAD_VARIANTS, Method, make_method, method_names, method_params,  # noqa: F401
                      lookahead_variants)
from .scoring import Pooled, recognition, trial_errors, wrist_positions
from .evidence_scoring import evidence_fold, evidence_recognition, evidence_views

__all__ = ["Trial", "Method", "make_splits", "evaluate", "EvaluationConfig", "make_method",
           "method_names", "method_params", "trial_errors", "recognition", "check_trials",
           "wrist_positions", "split_single_trials", "lookahead_variants", "LOOKAHEAD_VARIANTS"]

from .trials import (Trial, _feature_views, _with_partner_relative,  # noqa: E402,F401
                     check_trials, make_splits, split_single_trials)


# -- the cross-validation: its options, the folds, the pooled figures --------------------------
@dataclass
class EvaluationConfig:
    """The options of :func:`evaluate` (its docstring says what each one does)."""

    features: str = "positions"
    group_by: str | None = None
    rate: float = MODEL_RATE_HZ
    params: dict | None = None
    window: int = 10
    hysteresis: float = 2.0
    seed: int = 0
    feature_options: dict | None = None
    joint_names: tuple | None = None
    factories: dict | None = None
    lookahead_s: float | None = None
    contact: list | None = None
    reach_radius_m: float | None = None
    partner_relative: bool = False
    contact_model: dict | None = None
    lookalike_evidence: dict | None = None
    scheduler: object = None


@dataclass
class _Plan:
    """What every fold needs, prepared once from the trials and the options."""

    cfg: EvaluationConfig
    trials: list
    views: list               # per trial (A, B the methods see, answer -> metres of the recorded A)
    splits: list              # make_splits
    methods: list
    behaviors: list
    keys: dict                # {method: the rows it is reported as: NAME[, NAME/variant...]}
    with_contact: set         # methods whose library has a contact model
    frames_ahead: int | None  # the lookahead in frames (lookahead_s at the rate)
    pairs: list               # the contact metric's joint-name pairs
    pair_idx: list            # per trial, their joint indices
    reach_radius_m: float | None  # the contact metric's scoring radius, m
    rests: list | None = None  # per trial (controlled, partner) RestEstimate, when one is refused
    feature_options: dict | None = None  # as the views were made
    hold: dict | None = None  # this fold's idle joints {behaviour: [joint index]} (hold_idle_m)
    evidence: list | None = None  # per trial the look-alike evidence's view (lookalike_evidence)
    evidence_names: tuple | None = None  # the partner's joint names the evidence reads

    @property
    def every(self) -> list:
        return [key for m in self.methods for key in self.keys[m]]

    @property
    def scored_contact(self) -> list:
        return [key for key in self.every if key in self.methods or key.endswith("/no_contact")]


def _prepare(trials, methods, cfg: EvaluationConfig, say) -> _Plan:
    """Check the trials and the options, make the splits and the feature views."""
    frames_ahead = None
    if cfg.lookahead_s is not None:
        if not (np.isfinite(cfg.lookahead_s) and cfg.lookahead_s >= 0):
            raise ValueError(f"lookahead_s must be >= 0 s, got {cfg.lookahead_s!r}")
        frames_ahead = int(round(float(cfg.lookahead_s) * cfg.rate))
    trials = check_trials(list(trials), report=say)
    if not trials:
        raise ValueError("no usable trials")
    feature_options = cfg.feature_options
    if cfg.partner_relative or cfg.contact_model is not None:
        from .features import check_feature_options
        feature_options = check_feature_options(dict(feature_options or {}, partner_relative=True))
        trials = _with_partner_relative(trials)
    elif (feature_options or {}).get("partner_in_my_frame"):
        trials = _with_partner_relative(trials)    # the model input is B's second half
    behaviors = sorted({t.behavior for t in trials})
    pairs = [tuple(p) for p in (cfg.contact or [])]
    reach_radius_m, pair_idx = None, []
    if pairs:
        from .contact import DEFAULT_RADIUS, resolve_pairs
        if cfg.features != "positions":
            raise ValueError("contact: needs features 'positions' (joints in a world frame)")
        reach_radius_m = DEFAULT_RADIUS if cfg.reach_radius_m is None else float(cfg.reach_radius_m)
        if not (np.isfinite(reach_radius_m) and reach_radius_m > 0):
            raise ValueError(f"contact: the reach radius must be a positive number of metres, "
                             f"got {reach_radius_m!r}")
        pair_idx = [resolve_pairs(pairs, tr.world, tr.name or tr.behavior) for tr in trials]
    splits = make_splits(trials, cfg.group_by)
    rests = []
    views = _feature_views(trials, cfg.features, feature_options, cfg.joint_names, say, rests)
    methods = list(methods)
    known = method_names()
    for m in methods:
        if m not in known:
            raise ValueError(f"unknown method {m!r}; known: {', '.join(known)}")
    from .models import algorithm_names
    with_contact = set(algorithm_names()) if cfg.contact_model is not None else set()
    keys = {m: [m] + ([m + v for v in ("/hold_last", "/const_velocity", "/now")]
                      if frames_ahead is not None else [])
            + ([m + "/no_contact"] if m in with_contact and frames_ahead is None else [])
            for m in methods}
    refused = any(not e.still for r in rests for e in r)
    evidence, evidence_names = (evidence_views(trials, cfg) if cfg.lookalike_evidence is not None
                                else (None, None))
    return _Plan(cfg, trials, views, splits, methods, behaviors, keys, with_contact, frames_ahead,
                 pairs, pair_idx, reach_radius_m, rests if refused else None, feature_options,
                 evidence=evidence, evidence_names=evidence_names)


def _fold_views(plan: _Plan, train) -> _Plan:
    """The plan with the views of the people whose rest was refused remade for this fold:
    they get the mean rest of the fold's still training people (nobody still on a side: no
    rest on that side for anyone in the fold), as a model trained on these people records
    it (``features.transform_demos``) and answers with at run time."""
    if plan.rests is None:
        return plan
    from .features import FeatureTransform, interaction_start, rest_fallback
    ft = FeatureTransform.from_options(plan.feature_options)
    fb = [rest_fallback([plan.rests[j][k] for j in train]) for k in (0, 1)]
    names_a, names_b = plan.cfg.joint_names
    views = list(plan.views)
    for i, (ea, eb) in enumerate(plan.rests):
        still = [not ft.rest_a or ea.still, not ft.rest_b or eb.still]
        none = ft.rest_a and fb[0] is None
        if all(still) and not none:
            continue
        tr = plan.trials[i]
        # nobody still on a side: no rest there for anyone (the still people too)
        An, back = (ft.transform_a(tr.A, names_a, 0, None) if none else
                    ft.transform_a(tr.A, names_a, interaction_start(tr.active, len(tr.A)), fb[0]))
        # the partner's side as the engine streams it: a refused partner gets the trained
        # partners' mean rest (none still: none subtracted from them)
        Bn = views[i][1] if still[1] else ft.transform_b(tr.B, names_b, fb[1])
        views[i] = (An, Bn, back)
    return dataclasses.replace(plan, views=views)


def _training_data(plan: _Plan, train) -> tuple:
    """The fold's training demonstrations {behaviour: [(A, B)]} (behaviours sorted) and, alike,
    their answer maps, groups and active ranges."""
    demos, maps, groups, actives = {}, {}, {}, {}
    for j in train:
        tr, view = plan.trials[j], plan.views[j]
        demos.setdefault(tr.behavior, []).append(view[:2])
        maps.setdefault(tr.behavior, []).append(view[2])
        groups.setdefault(tr.behavior, []).append(tr.group if tr.group is not None else tr.name)
        actives.setdefault(tr.behavior, []).append(tr.active)
    return {b: demos[b] for b in sorted(demos)}, maps, groups, actives


def _fit_method(plan: _Plan, m, data, log, out):
    """Method ``m`` fitted on the fold's training ``data``; a tuned method's record goes to
    ``out["tuning"]`` (kept even when its scoring fails later)."""
    demos, maps, groups, actives = data
    cfg = plan.cfg
    contact_data = {"a_maps": maps, "groups": groups} if m in plan.with_contact else {}
    calibration = _calibration_args(plan, m)
    if calibration is not None:
        contact_data.update(groups=groups, actives=actives)
    if cfg.factories and m in cfg.factories:
        meth = cfg.factories[m](log)
        meth.fit(demos, groups, actives, **({"a_maps": maps} if contact_data else {}))
        out["tuning"] = meth.record()
        return meth
    return make_method(m, (cfg.params or {}).get(m), cfg.window, cfg.hysteresis, cfg.seed,
                       lambda line: log(line, once=True), cfg.contact_model,
                       calibration).fit(demos, **contact_data)


def _calibration_args(plan: _Plan, m):
    """The ResponseCalibration arguments of method ``m`` (feature option ``recalibrate``, the
    registered algorithms only), or None."""
    if not (plan.feature_options or {}).get("recalibrate"):
        return None
    from .models import algorithm_names
    if m not in algorithm_names():
        return None
    from .recalibration import calibration_params
    return calibration_params(plan.cfg.features)


def _answers(plan: _Plan, m, meth, i) -> tuple:
    """{row suffix: (answer in the test person's metres, selection or None)} of the fitted
    method ``m`` on test trial ``i``, and that trial as scored (its active part shifted by the
    lookahead)."""
    tr = plan.trials[i]
    An, Bn, back = plan.views[i]
    if plan.frames_ahead is None:
        both = meth.run_contact(Bn, back) if m in plan.with_contact else None
        answers = ({"": meth.run(Bn, a_map=back)} if both is None else
                   {"": (both[0], both[2]), "/no_contact": (both[1], both[2])})
        scored = tr
    else:
        answers, shifted = lookahead_variants(
            meth, dataclasses.replace(tr, A=An, B=Bn), plan.frames_ahead, back)
        scored = dataclasses.replace(tr, active=shifted.active)
    out = {}
    hold = None
    if plan.hold is not None and getattr(meth, "behaviors", None):
        from .features import hold_mask
        hold = hold_mask(plan.hold, meth.behaviors, range(An.shape[1] // 3))
    for suffix, (mean, sel) in answers.items():
        mean = np.asarray(mean)
        if mean.shape != An.shape:
            raise ValueError(f"answered {mean.shape} for a trial of shape {An.shape}")
        if hold is not None and sel is not None:      # idle joints at the own rest
            mean = mean * hold[np.asarray(sel)]
        out[suffix] = (back(mean), sel)
    return out, scored


def _score_trial(plan: _Plan, m, meth, i, ev=None, ev_rows=None) -> list:
    """[(row, trial index, errors, recognition or None, contact figures or None)] of the fitted
    method ``m`` on test trial ``i``: one row per answer it is reported by. With the fold's
    look-alike evidence ``ev`` (:func:`evidence_fold`), ``ev_rows`` gets (trial index,
    :func:`evidence_recognition`) of the method's own selection."""
    from .contact_metrics import contact_trial
    cfg, tr = plan.cfg, plan.trials[i]
    answers, scored = _answers(plan, m, meth, i)
    rows = []
    for suffix, (mean, sel) in answers.items():
        err = trial_errors(mean, scored, cfg.features)
        rec = (None if sel is None else
               recognition(sel, meth.behaviors, tr.behavior, scored.active_slice(), cfg.rate))
        if ev is not None and suffix == "" and sel is not None:
            ev_rows.append((i, evidence_recognition(ev, meth, i, sel, scored, cfg)))
        con = (contact_trial(mean, tr.world, plan.pair_idx[i], scored.active_slice(),
                             plan.reach_radius_m, cfg.rate)
               if plan.pairs and suffix in ("", "/no_contact") else None)
        rows.append((m + suffix, i, err, rec, con))
    return rows


def _run_method(plan: _Plan, m, fold, data, test, log, ev=None) -> dict:
    """Method ``m`` fitted on one fold and scored on its test trials: {"rows": see
    :func:`_score_trial`, "error": message or None, "tuning": record or None, "seconds"[,
    "evidence_rows": with the fold's look-alike evidence ``ev``]}."""
    t0 = time.perf_counter()
    out = {"rows": [], "error": None, "tuning": None}
    ev_rows = [] if ev is not None else None
    try:
        meth = _fit_method(plan, m, data, log, out)
        out["rows"] = [row for i in test for row in _score_trial(plan, m, meth, i, ev, ev_rows)]
        if ev is not None:
            out["evidence_rows"] = ev_rows
    except Exception as exc:  # one failing fold/method is reported, never a traceback
        out["error"] = f"{type(exc).__name__}: {exc}"
        log(f"[evaluate] fold {fold}: {m} failed ({out['error']}); skipped")
    out["seconds"] = time.perf_counter() - t0
    return out


def run_fold(plan: _Plan, k: int, log=None) -> dict:
    """Fold ``k`` of the plan, every method: {"fold", "test", "behaviors", "methods": {name:
    :func:`_run_method`'s dict}, "skipped" (no training trials), "log"}. ``log(line, once)``
    gets the progress lines as they come; None: they are kept in "log" (a cluster worker's
    fold, replayed by the caller)."""
    fold, test, train = plan.splits[k]
    lines = []
    log = log or (lambda line, once=False: lines.append((line, once)))
    res = {"fold": fold, "test": [plan.trials[i].name for i in test],
           "behaviors": sorted({plan.trials[i].behavior for i in test}), "methods": {},
           "skipped": False, "log": lines}
    plan = _fold_views(plan, train)
    data = _training_data(plan, train)
    thr = (plan.feature_options or {}).get("hold_idle_m")
    if thr and data[0]:
        from .features import idle_joints
        plan = dataclasses.replace(plan, hold=idle_joints(data[0], data[3], thr))
    if not data[0]:
        res["skipped"] = True
        log(f"[evaluate] fold {fold}: no training trials, skipped")
        return res
    ev = evidence_fold(plan, train, test, log, fold) if plan.evidence is not None else None
    if ev is not None:
        res["evidence"] = {"confidence_level": None if np.isinf(ev["level"]) else ev["level"],
                           "cross_fitted": ev["cross_fitted"]}
    for m in plan.methods:
        res["methods"][m] = _run_method(plan, m, fold, data, test, log, ev)
    return res


def _fold_results(plan: _Plan, log):
    """Every fold's :func:`run_fold` result, in fold order: here, or on the Dask cluster."""
    if plan.cfg.scheduler is None:
        for k in range(len(plan.splits)):
            yield run_fold(plan, k, log)
        return
    from .cluster import connect, ordered_results
    with connect(plan.cfg.scheduler) as client:
        shared = client.scatter(plan, broadcast=True)
        yield from ordered_results(client, run_fold, shared, [(k,) for k in range(len(plan.splits))])


def _fold_figures(m, s) -> str:
    err = (f"{s['rmse_cm']:.1f} cm" if s["rmse_cm"] is not None else
           f"{s['rmse_rad']:.3f} rad" if s.get("rmse_rad") is not None else "-")
    return f"{m} {err}" + (f" {100 * s['recognition']:.0f} %" if s.get("recognition") is not None else "")


#: the look-alike evidence's rows beside each method's: the evidence alone, the combination
EVIDENCE_KINDS = ("evidence", "combined")
_NO_ERRORS = {"sq_cm": 0.0, "n_cm": 0}     # the evidence answers no pose: recognition only


class _Totals:
    """The figures of every reported row pooled over the folds (added in fold order)."""

    def __init__(self, plan: _Plan):
        self.plan = plan
        every, behaviors = plan.every, plan.behaviors
        self.overall = {m: Pooled() for m in every}
        self.per_b = {m: {b: Pooled() for b in behaviors} for m in every}
        self.recognises = {m: False for m in every}
        self.seconds = {m: 0.0 for m in plan.methods}
        self.folds, self.errors = [], []
        self.confusion = {}      # {method: {true behaviour: {selected behaviour: frames}}}
        # the look-alike evidence beside each method: {kind: {method: Pooled}}, per behaviour too
        self.ev_all = {k: {m: Pooled() for m in plan.methods} for k in EVIDENCE_KINDS}
        self.ev_beh = {k: {m: {b: Pooled() for b in behaviors} for m in plan.methods}
                       for k in EVIDENCE_KINDS}
        if plan.pairs:
            from .contact_metrics import ContactAccumulator
            n = len(plan.pairs)
            self.c_all = {m: ContactAccumulator(n) for m in plan.scored_contact}
            self.c_beh = {m: {b: ContactAccumulator(n) for b in behaviors} for m in plan.scored_contact}

    def add_fold(self, res) -> str | None:
        """Pool one :func:`run_fold` result; returns its methods' figures for the progress line
        (None for a skipped fold)."""
        if res["skipped"]:
            self.errors.append({"fold": res["fold"], "method": None, "error": "no training trials"})
            return None
        entry = {"fold": res["fold"], "test": res["test"], "behaviors": res["behaviors"],
                 "methods": {}}
        if "evidence" in res:
            entry["lookalike_evidence"] = res["evidence"]
        line = []
        for m, r in res["methods"].items():
            if r["tuning"] is not None:
                entry.setdefault("tuning", {})[m] = r["tuning"]
            self.seconds[m] += r["seconds"]
            if r["error"] is not None:
                self.errors.append({"fold": res["fold"], "method": m, "error": r["error"]})
                continue
            acc = Pooled()
            for key, i, err, rec, con in r["rows"]:
                beh = self.plan.trials[i].behavior
                if con is not None:
                    self.c_all[key].add(con)
                    self.c_beh[key][beh].add(con)
                self.recognises[key] |= rec is not None
                if key == m:
                    if rec is not None:
                        row = self.confusion.setdefault(m, {}).setdefault(beh, {})
                        for name, c in rec.get("selected", {}).items():
                            row[name] = row.get(name, 0) + c
                    acc.add(err, rec)
                self.overall[key].add(err, rec)
                self.per_b[key][beh].add(err, rec)
            for i, recs in r.get("evidence_rows", ()):
                beh = self.plan.trials[i].behavior
                for kind, rec in zip(EVIDENCE_KINDS, recs):
                    self.ev_all[kind][m].add(_NO_ERRORS, rec)
                    self.ev_beh[kind][m][beh].add(_NO_ERRORS, rec)
            entry["methods"][m] = acc.summary(self.plan.cfg.features, self.recognises[m])
            line.append(_fold_figures(m, entry["methods"][m]))
        self.folds.append(entry)
        return ", ".join(line)

    def result(self) -> dict:
        plan, cfg = self.plan, self.plan.cfg
        behaviors = plan.behaviors
        summaries = {m: self.overall[m].summary(cfg.features, self.recognises[m]) for m in plan.every}
        per_behavior = {m: {b: self.per_b[m][b].summary(cfg.features, self.recognises[m])
                            for b in behaviors} for m in plan.every}
        if plan.pairs:
            names = [f"{a}:{b}" for a, b in plan.pairs]
            for m in plan.scored_contact:
                for s, acc in [(summaries[m], self.c_all[m])] + [
                        (per_behavior[m][b], self.c_beh[m][b]) for b in behaviors]:
                    s["contact"] = acc.summary()
                    if len(plan.pairs) > 1:
                        s["contact_pairs"] = dict(zip(names, acc.per_pair()))
        if plan.evidence is not None:
            for kind in EVIDENCE_KINDS:
                for m in plan.methods:
                    pairs_ = [(summaries[m], self.ev_all[kind][m])] + [
                        (per_behavior[m][b], self.ev_beh[kind][m][b]) for b in behaviors]
                    for s, acc in pairs_:
                        fig = acc.summary(cfg.features, self.recognises[m])
                        s[f"recognition_{kind}"] = fig["recognition"]
                        s[f"decision_s_{kind}"] = fig["decision_s"]
        out = {"methods": summaries, "per_behavior": per_behavior,
               "folds": self.folds, "errors": self.errors, "behaviors": behaviors,
               "seconds": self.seconds, "features": cfg.features, "confusion": self.confusion,
               "split": "leave-one-group-out" if cfg.group_by else "leave-one-trial-out",
               "contact_radius": plan.reach_radius_m if plan.pairs else None}
        if plan.frames_ahead is not None:
            out["lookahead_s"] = float(cfg.lookahead_s)
            out["lookahead_frames"] = plan.frames_ahead
            for m in plan.methods:
                out["methods"][m]["anticipates"] = make_method(m, (cfg.params or {}).get(m)).anticipates
        return out


#: deprecated keyword arguments of :func:`evaluate` -> their names now (they were ambiguous)
_RENAMED_OPTIONS = {"lookahead": "lookahead_s", "contact_radius": "reach_radius_m"}


def _renamed_options(options: dict) -> dict:
    """``options`` with each deprecated name replaced by its new one (a DeprecationWarning)."""
    out = dict(options)
    for old, new in _RENAMED_OPTIONS.items():
        if old in out:
            if new in out:
                raise TypeError(f"evaluate: give {new}= only ({old}= is its deprecated name)")
            warnings.warn(f"evaluate({old}=) is deprecated: pass {new}=", DeprecationWarning,
                          stacklevel=3)
            out[new] = out.pop(old)
    return out


def once_log(say):
    """``log(line, once=False)`` for the folds' progress lines: ``once`` lines (the same
    warning from every fold) reach ``say`` the first time only."""
    said = set()

    def log(line, once=False):
        if once:
            if line in said:
                return
            said.add(line)
        say(line)
    return log


def evaluate(trials, methods, progress=None, config: EvaluationConfig | None = None,
             **options) -> dict:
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

    ``lookahead_s`` (seconds, None: off; ``lookahead`` is its deprecated former name): score
    the response predicted at t for t + S against the truth at t + S (S rounded to whole
    frames at ``rate``), on the frames t + S inside the active part; each method NAME is then reported as NAME (its prediction ahead, see
    :func:`lookahead_variants`) next to NAME/hold_last, NAME/const_velocity and NAME/now (the
    error at +0 s on the same frames); the result gains ``lookahead_s`` and
    ``lookahead_frames``.

    ``contact``: [(controlled joint, partner joint)] names (positions features, every trial
    with ``world``): each method's summary (overall and per behaviour) then has ``"contact"``
    (:mod:`interaction_learning.contact`: frames, reach_rate, median_miss_cm, mean_miss_cm,
    onset_lag_s, never_reached, episodes) within ``reach_radius_m`` m (default 0.10;
    ``contact_radius`` is its deprecated former name; the result's ``"contact_radius"``), and with
    more than one pair ``"contact_pairs"`` ({"A:B": the same figures}).

    ``partner_relative``: B gets the partner's joints in the controlled person's frame appended
    (:func:`~interaction_learning.features.with_partner_relative`; every trial needs ``world``).
    ``contact_model``: a dict of :class:`~interaction_learning.contact.ContactModel` arguments
    (implies ``partner_relative``): every registered algorithm's library adapts its responses
    to the partner's real joints (see :mod:`interaction_learning.contact`), and is also
    reported as NAME/no_contact: the same fitted model's answers before the adaptation, so
    the two rows differ by the contact model only. Both combine with ``feature_options``
    (not velocity): the partner-relative channels stay in metres, the contact model adapts
    the answers in the test person's metres (their AMap, as scored).

    ``lookalike_evidence``: a dict of
    :class:`~interaction_learning.lookalike_evidence.EvidenceRecognizer` hyper-parameters
    (``{}``: its defaults, with this evaluation's window, hysteresis and rate; positions
    features; the partner's joint names from ``joint_names`` or the trials' ``world``): each
    fold also fits the look-alike evidence recogniser on its training trials (their groups, for
    its cross-fitted confidence level) and every method that selects a behaviour gets, beside
    its own (eq. 4's) figures and without changing them, ``recognition_evidence`` /
    ``decision_s_evidence`` (the evidence alone, its window and hysteresis selection: the same
    recogniser for every method, pooled over the folds that method was scored on; a fold where
    it cannot be fitted is said and left out of these figures) and
    ``recognition_combined`` / ``decision_s_combined`` (per frame the evidence's own pick
    where its probability reaches the fold's confidence level, else the method's selection),
    overall and per behaviour (None for methods that select none); each fold's entry gets
    ``lookalike_evidence`` {"confidence_level" (None: no level could be cross-fitted, never
    confident), "cross_fitted"}.

    ``scheduler``: a Dask scheduler's address (or a ``distributed.Client``): the folds run as
    tasks on that cluster (:mod:`interaction_learning.cluster`), each fitting and scoring every
    method; the result is the same as a serial run's but for ``seconds``. The options may be
    given as one :class:`EvaluationConfig` (``config=``) instead of keywords."""
    if config is not None and options:
        raise TypeError(f"evaluate: give the options as config= or as keywords, not both "
                        f"({', '.join(sorted(options))})")
    cfg = config if config is not None else EvaluationConfig(**_renamed_options(options))
    say = progress or (lambda s: None)
    plan = _prepare(trials, methods, cfg, say)
    log = once_log(say)
    totals = _Totals(plan)
    t_start = time.perf_counter()
    for k, res in enumerate(_fold_results(plan, log)):
        for line, once in res["log"]:        # a cluster worker's lines
            log(line, once)
        figures = totals.add_fold(res)
        if figures is not None:
            say(f"[evaluate] fold {k + 1}/{len(plan.splits)} {res['fold']} "
                f"({time.perf_counter() - t_start:.0f} s): " + figures)
    return totals.result()

