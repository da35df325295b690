#!/usr/bin/env python3
"""The real-data table: every method on the NuiSI recordings (v1: fistbump, handshake, highfive,
wave; v2: rocket), positions in each person's body frame, at 10 Hz.

    python scripts/evaluate_real.py [--shared ../shared] [--split rep5|rep|block5] [--methods ...]
                                    [--set METHOD.PARAM=VALUE ...] [--json F] [--markdown F]

Splits (identical for every method): ``rep5`` (default) groups the repetitions by their index
mod 5 (five folds, every interaction's repetitions spread over all folds: each fold holds out
about a fifth of every interaction); ``rep`` leaves one repetition index out at a time (one
repetition of every interaction per fold, ~30 folds; about 6x slower); ``block5`` holds out
five *consecutive* blocks of each interaction's repetitions (a fifth each, in recording
order), so what a person did in the neighbouring repetitions is not in the training set: the
harder test of generalisation (the follower's habits drift over a session, e.g. raising the
free hand in runs of repetitions). Partner = agent 1 / p1
(the importers' default). Metrics only inside each repetition's active frames
(:mod:`interaction_learning.evaluation`). Prints progress, the overall and per-interaction
table (markdown), and the per-method time.
"""
from interaction_learning import blas_threads  # noqa: F401  (pins BLAS threads before numpy)

import argparse
import json
import os
import re
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--shared", default=os.path.join(here, "..", "..", "shared"),
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--split", choices=("rep5", "rep", "block5"), default="rep5")
    ap.add_argument("--methods", nargs="+", default=None, help="default: every known method")
    ap.add_argument("--set", action="append", default=[], metavar="METHOD.PARAM=VALUE",
                    help="any hyper-parameter of a method (repeatable), e.g. hmm_ppca_im.n_lags=1")
    ap.add_argument("--lookahead", type=float, default=None, metavar="S",
                    help="score the response at t + S s (predicted at t) next to hold-last and "
                         "constant-velocity baselines (evaluate --lookahead)")
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--markdown", metavar="FILE")
    args = ap.parse_args(argv)

    from interaction_learning.cli.evaluate import _parse_sets
    from interaction_learning.evaluation import Trial, evaluate, method_names
    from interaction_learning.importers import nuisi
    methods = args.methods or list(method_names())
    try:
        params = _parse_sets(args.set, methods)
    except ValueError as exc:
        ap.error(str(exc))
    t0 = time.perf_counter()
    try:
        imported = nuisi.load_all(os.path.join(args.shared, "mocap", "nuisi"))
    except FileNotFoundError as exc:
        print(f"evaluate_real: error: {exc}", file=sys.stderr)
        return 2

    def rep_index(t):
        rep = re.search(r"r(\d+)$", t.group)
        return int(rep.group(1)) if rep else 0
    n_reps = {}                                   # repetition indices per interaction
    for t in imported:
        n_reps[t.behavior] = max(n_reps.get(t.behavior, 0), rep_index(t) + 1)
    trials = []
    for t in imported:
        A, B = t.features()
        k = rep_index(t)
        group = {"rep": f"r{k:02d}", "rep5": f"k{k % 5}",
                 "block5": f"b{k * 5 // n_reps[t.behavior]}"}[args.split]
        trials.append(Trial(t.behavior, A, B, t.group, group, tuple(t.active)))
    print(f"[evaluate_real] {len(trials)} repetitions imported in {time.perf_counter() - t0:.0f} s",
          flush=True)
    res = evaluate(trials, methods, features="positions", group_by="group", params=params,
                   progress=lambda s: print(s, flush=True), lookahead=args.lookahead)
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
    print(f"\n{res['split']} ({args.split}), {len(res['folds'])} folds, {len(trials)} repetitions; "
          "cells: RMSE (all joints) / recognition / decision time\n")
    print(table)
    print("\nseconds per method (fit + run, all folds): "
          + ", ".join(f"{m} {s:.0f}" for m, s in res["seconds"].items()))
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
