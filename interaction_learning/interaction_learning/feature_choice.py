"""Feature options chosen on the data by inner cross-validation over its groups
(``train --tune-features``, ``evaluate --tune-features``).

Where a user's recordings differ from every development set the defaults were chosen on, the
position features can be chosen on them: each candidate (the command line's options and
:data:`FEATURE_CHOICES`) is scored by a leave-one-group-out :func:`evaluation.evaluate` of the
method over the training trials, and the lowest pooled RMSE wins (ties: the earlier
candidate, so the command line's). :func:`evaluate_choosing_features` does that inside every
outer fold of an evaluation, per method, so the test fold never takes part in the choice.
No rclpy.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from .evaluation import EvaluationConfig, _prepare, _Totals, evaluate, once_log, run_fold
from .features import check_feature_options
from .trials import check_trials

__all__ = ["FEATURE_CHOICES", "feature_candidates", "inner_choice", "evaluate_choosing_features"]

#: The alternatives chosen among beside the command line's options.
FEATURE_CHOICES = {"metres": {}, "rest_own": {"rest_own": True, "hold_idle_m": 0.1},
                   "size": {"size_normalised": True},
                   "rest+size": {"rest_relative": True, "size_normalised": True}}


def feature_candidates(options: dict, names=None) -> list:
    """[``options``, then the :data:`FEATURE_CHOICES` named (None or empty: all)], each
    alternative keeping the answers' ``recalibrate`` of ``options`` (not a feature)."""
    keep = {"recalibrate": True} if options.get("recalibrate") else {}
    return [dict(options)] + [dict(FEATURE_CHOICES[n], **keep) for n in (names or FEATURE_CHOICES)]


def inner_choice(trials, methods, candidates, cfg: EvaluationConfig, progress=None) -> dict | None:
    """{method: (index of the candidate with the lowest pooled RMSE of a leave-one-group-out
    evaluation over ``trials``, [RMSE cm per candidate])}; None when the trials have fewer
    than two groups (nobody to leave out). One evaluation per candidate serves every method
    (each is fitted on its own); the contact metric, the look-alike evidence and the cluster
    are left out of it, they do not change an RMSE. ``progress(line)``: one line per candidate."""
    groups = len({t.group for t in trials if t.group is not None})
    if groups < 2:
        return None
    scores = {m: [] for m in methods}
    for i, c in enumerate(candidates):
        if progress:
            progress(f"feature options {i + 1}/{len(candidates)} {c}: leave-one-group-out over "
                     f"{groups} groups")
        inner = dataclasses.replace(cfg, feature_options=c, group_by="group", contact=None,
                                    lookalike_evidence=None, scheduler=None)
        r = evaluate(trials, list(methods), config=inner)
        for m in methods:
            s = r["methods"].get(m, {}).get("rmse_cm")
            scores[m].append(float("inf") if s is None else float(s))
    return {m: (int(np.argmin(s)), s) for m, s in scores.items()}


def evaluate_choosing_features(trials, methods, candidates, progress=None,
                               config: EvaluationConfig | None = None, **options) -> dict:
    """:func:`evaluation.evaluate` where in each outer fold each method gets the candidate
    feature options :func:`inner_choice` scores best on the fold's training trials, is fitted
    with them and scored on the fold's test trials (its ``feature_options`` unused). Each
    fold's entry records ``feature_choice`` {method: {"options", "index", "inner_rmse_cm"}},
    the result ``feature_choices`` (the candidates). Serial: the inner evaluations are not
    sent to a cluster."""
    cfg = config if config is not None else EvaluationConfig(**options)
    say = progress or (lambda s: None)
    candidates = [check_feature_options(c, f"feature_choices[{i}]")
                  for i, c in enumerate(candidates)]
    if cfg.scheduler is not None:
        say("[evaluate] feature choices: the folds run here, not on the Dask scheduler")
    trials = check_trials(list(trials), report=say)
    base = dataclasses.replace(cfg, scheduler=None)
    plans = [_prepare(trials, methods, dataclasses.replace(base, feature_options=c),
                      say if i == 0 else (lambda s: None)) for i, c in enumerate(candidates)]
    log = once_log(say)
    totals = _Totals(plans[0])
    t_start = time.perf_counter()
    for k, (fold, _test, train) in enumerate(plans[0].splits):
        picked = inner_choice([trials[j] for j in train], plans[0].methods, candidates, base)
        chosen = {m: {"options": candidates[i], "index": i, "inner_rmse_cm": s}
                  for m, (i, s) in (picked or {m: (0, None) for m in plans[0].methods}).items()}
        for m, c in chosen.items():
            s = c["inner_rmse_cm"]
            say(f"[evaluate] fold {fold}: {m} features {c['options']} "
                + ("(one training group: the first candidate)" if s is None else
                   "(inner RMSE " + " / ".join(f"{v:.2f}" for v in s) + " cm)"))
        res = None
        for i, plan in enumerate(plans):
            ms = [m for m in plan.methods if chosen[m]["index"] == i]
            if ms:
                r = run_fold(dataclasses.replace(plan, methods=ms), k, log)
                res = r if res is None else dict(res, methods={**res["methods"], **r["methods"]})
        res["methods"] = {m: res["methods"][m] for m in plans[0].methods if m in res["methods"]}
        figures = totals.add_fold(res)
        if figures is not None:
            totals.folds[-1]["feature_choice"] = chosen
            say(f"[evaluate] fold {k + 1}/{len(plans[0].splits)} {fold} "
                f"({time.perf_counter() - t_start:.0f} s): " + figures)
    out = totals.result()
    out["feature_choices"] = candidates
    return out
