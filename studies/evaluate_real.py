#!/usr/bin/env python3
"""The real-data table: every method on the NuiSI recordings (v1: fistbump, handshake, highfive,
wave; v2: rocket), positions in each person's body frame, at 10 Hz.

    python -m studies.evaluate_real [--shared ../shared] [--split swap|rep5|rep|block5]
        [--methods ...] [--set METHOD.PARAM=VALUE ...] [--no-size-normalised]
        [--no-rest-relative] [--velocity] [--tune [METHOD ...]] [--jobs N] [--json F]
        [--markdown F]

Splits (identical for every method; importers.nuisi.evaluation_trials): ``swap`` (default;
the cross-person split, the headline of doc/new_partners.md) takes every recording with both role
assignments (train with agent / person 1 as the partner and 2 as the one the robot plays, test
the other way round: two leave-one-group-out folds, group = the person/role assignment). The
others hold out repetitions of the same people, partner = agent 1 / p1: ``rep5`` (the secondary table)
groups the repetitions by their index mod 5 (five folds, every interaction's repetitions spread
over all folds: each fold holds out about a fifth of every interaction); ``rep`` leaves one
repetition index out at a time (one repetition of every interaction per fold, ~30 folds; about
6x slower); ``block5`` holds out five *consecutive* blocks of each interaction's repetitions (a
fifth each, in recording order), so what a person did in the neighbouring repetitions is not in
the training set (the follower's habits drift over a session, e.g. raising the free hand in runs
of repetitions). ``--[no-]size-normalised`` / ``--[no-]rest-relative`` / ``--[no-]velocity``:
the person-invariant features (features.FeatureTransform) for every method alike, by default
rest-relative + size-normalised (features.DEFAULT_POSITION_OPTIONS, as ``evaluate``); ``--tune``:
hyper-parameters by inner cross-validation (tuning.InteractionModelCV). Metrics only inside
each repetition's active frames
(:mod:`interaction_learning.evaluation`). Prints progress, the overall and per-interaction
table (markdown), and the per-method time.
"""
from interaction_ros import blas_threads  # noqa: F401  (pins BLAS threads before numpy)

import argparse
import json
import os
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    from studies.paths import SHARED
    ap.add_argument("--shared", default=SHARED,
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--split", choices=("swap", "rep5", "rep", "block5"), default="swap",
                    help="swap (default): the cross-person split (the headline, "
                         "doc/new_partners.md); rep5 / rep / block5: held-out repetitions of the "
                         "same people")
    ap.add_argument("--methods", nargs="+", default=None, help="default: every known method")
    ap.add_argument("--set", action="append", default=[], metavar="METHOD.PARAM=VALUE",
                    help="any hyper-parameter of a method (repeatable), e.g. hmm_ppca_im.n_lags=1")
    from interaction_learning.cli.feature_flags import add_feature_option_flags, feature_options_from
    add_feature_option_flags(ap)
    from interaction_learning.cli.evaluate import add_run_flags
    add_run_flags(ap)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--markdown", metavar="FILE")
    args = ap.parse_args(argv)

    from interaction_learning.cli.evaluate import _parse_sets
    from interaction_learning.evaluation import evaluate, method_names
    from interaction_learning.importers import nuisi
    methods = args.methods or list(method_names())
    try:
        params = _parse_sets(args.set, methods)
    except ValueError as exc:
        ap.error(str(exc))
    t0 = time.perf_counter()
    try:
        trials, imported = nuisi.evaluation_trials(os.path.join(args.shared, "mocap", "nuisi"),
                                                   args.split)
    except FileNotFoundError as exc:
        print(f"evaluate_real: error: {exc}", file=sys.stderr)
        return 2
    print(f"[evaluate_real] {len(trials)} repetitions imported in {time.perf_counter() - t0:.0f} s",
          flush=True)
    options = feature_options_from(args)
    t_first = imported[0]
    factories = None
    if args.tune is not None:
        from interaction_learning.tuning import tuned_factories
        factories = tuned_factories(args.tune or methods, params=params,
                                    n_jobs=1 if args.dask_scheduler else args.jobs,
                                    window=args.window, hysteresis=args.hysteresis)
    res = evaluate(trials, methods, features="positions", group_by="group", params=params,
                   progress=lambda s: print(s, flush=True), feature_options=options,
                   joint_names=(t_first.controlled_joints, t_first.partner_joints),
                   factories=factories, window=args.window, hysteresis=args.hysteresis,
                   lookahead_s=args.lookahead, scheduler=args.dask_scheduler)
    behs = res["behaviors"]

    def cell(v):
        c = "-" if v["rmse_cm"] is None else f"{v['rmse_cm']:.1f} cm"
        if v["recognition"] is not None:
            c += f" / {100 * v['recognition']:.0f} % / {v['decision_s']:.2f} s"
        return c

    lines = ["| method | all | " + " | ".join(behs) + " |", "|---|" + "---|" * (len(behs) + 1)]
    for m in res["methods"]:
        lines.append(f"| {m} | {cell(res['methods'][m])} | "
                     + " | ".join(cell(res["per_behavior"][m][b]) for b in behs) + " |")
    table = "\n".join(lines)
    print(f"\n{res['split']} ({args.split}), {len(res['folds'])} folds, {len(trials)} repetitions, "
          f"feature options {options or 'none'}; "
          "cells: RMSE (all joints) / recognition / decision time\n")
    print(table)
    print("\nseconds per method (fit + run, all folds): "
          + ", ".join(f"{m} {s:.0f}" for m, s in res["seconds"].items()))
    for m, rows in res["confusion"].items():
        print(f"\n{m}: recognition, % of each interaction's active frames (rows: truth)")
        print("| truth \\ selected | " + " | ".join(behs) + " |")
        print("|---|" + "---|" * len(behs))
        for b in behs:
            n = max(sum(rows.get(b, {}).values()), 1)
            print(f"| {b} | " + " | ".join(f"{100 * rows.get(b, {}).get(c, 0) / n:.0f}"
                                           for c in behs) + " |")
    for f in res["folds"]:
        for m, t in f.get("tuning", {}).items():
            print(f"tuned on fold {f['fold']}: {m} {t['chosen']} ({t['rmse_cm']:.2f} cm inner CV)")
    for e in res["errors"]:
        print(f"failed: fold {e['fold']} {e['method']}: {e['error']}")
    if args.json:
        res["joints"] = list(imported[0].controlled_joints)    # order of joint_rmse_cm
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1, default=str)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
