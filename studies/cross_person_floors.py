#!/usr/bin/env python3
"""Floors of the NuiSI cross-person split (``evaluate_real.py --split swap``): what knowing the
interaction and its exact timing gives, from the other person (the training side) and from the
same person (the test person's own other repetitions).

    python -m studies.cross_person_floors [--shared ../shared] [--rest-relative]
        [--size-normalised] [--told METHOD ...] [--json F]

* ``cross-person phase oracle``: each test repetition's active part is predicted by the mean
  of the *training* repetitions of the same interaction (the other person in that role), each
  read at the same normalised phase of its active part (linear interpolation). It is told the
  interaction and the exact start and end of the active part: no model conditioned on the
  partner's observed motion is expected below it unless the partner's motion says how this
  repetition differs from the mean one.
* ``same-person phase oracle``: the same from the test person's own other repetitions (what a
  held-out-repetition split like ``rep5`` rewards; not available for a new person).
* ``--told METHOD``: a registered algorithm told the interaction (its library run with the
  true behaviour fixed, the features of ``--rest-relative`` / ``--size-normalised``): the
  regression error left when recognition is perfect.
* ``--rest-relative``: both oracles predict the displacement from each person's first-frames
  posture and add the test person's own (as ``evaluate --rest-relative`` maps answers back).

Prints the overall and per-interaction RMSE (cm, active frames, all joints).
"""
from interaction_ros import blas_threads  # noqa: F401  (pins BLAS threads before numpy)

import argparse
import json
import os
import sys

import numpy as np


def _at(x, ts):
    """(T, D) read at normalised times ts (linear interpolation)."""
    src = np.linspace(0.0, 1.0, len(x))
    return np.stack([np.interp(ts, src, x[:, k]) for k in range(x.shape[1])], axis=1)


def floors(trials, folds, rest_relative=False, rest_frames=5):
    """{"cross": {behaviour|"all": rmse_cm}, "same": {...}} over the folds' test trials."""
    def active(tr):
        sl = tr.active_slice()
        rest = tr.A[:rest_frames].mean(axis=0) if rest_relative else 0.0
        return tr.A[sl], tr.A[sl] - rest, rest
    acc = {"cross": {}, "same": {}}

    def add(kind, beh, pred, truth):
        d2 = np.sum(((pred - truth) * 100.0).reshape(len(truth), -1, 3) ** 2, axis=2)
        for key in (beh, "all"):
            s, n = acc[kind].get(key, (0.0, 0))
            acc[kind][key] = (s + float(d2.sum()), n + d2.size)
    for _, test, train in folds:
        for i in test:
            tr = trials[i]
            truth, _, rest = active(tr)
            ts = np.linspace(0.0, 1.0, len(truth))
            others = [active(trials[j])[1] for j in train if trials[j].behavior == tr.behavior]
            if others:
                add("cross", tr.behavior, np.mean([_at(o, ts) for o in others], axis=0) + rest, truth)
            own = [active(trials[j])[1] for j in test if j != i and trials[j].behavior == tr.behavior]
            if own:
                add("same", tr.behavior, np.mean([_at(o, ts) for o in own], axis=0) + rest, truth)
    return {k: {b: float(np.sqrt(s / n)) for b, (s, n) in sorted(v.items())} for k, v in acc.items()}


def told(trials, folds, method, options, joint_names):
    """{behaviour|"all": rmse_cm} of ``method`` run with the true behaviour fixed."""
    from interaction_learning.evaluation import _feature_views, make_method, trial_errors
    views = _feature_views(trials, "positions", options, joint_names)
    acc = {}
    for _, test, train in folds:
        demos = {}
        for j in train:
            demos.setdefault(trials[j].behavior, []).append(views[j][:2])
        lib = make_method(method).fit({b: demos[b] for b in sorted(demos)})._state
        for i in test:
            pred = views[i][2](lib.predict(views[i][1], behavior=trials[i].behavior)["mean"])
            e = trial_errors(pred, trials[i], "positions")
            for key in (trials[i].behavior, "all"):
                s, n = acc.get(key, (0.0, 0))
                acc[key] = (s + e["sq_cm"], n + e["n_cm"])
    return {b: float(np.sqrt(s / n)) for b, (s, n) in sorted(acc.items())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    from studies.paths import SHARED
    ap.add_argument("--shared", default=SHARED)
    ap.add_argument("--rest-relative", action="store_true")
    ap.add_argument("--size-normalised", action="store_true", help="for --told")
    ap.add_argument("--told", nargs="*", default=[], metavar="METHOD")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    from interaction_learning.evaluation import make_splits
    from interaction_learning.importers import nuisi
    try:
        trials, _ = nuisi.evaluation_trials(os.path.join(args.shared, "mocap", "nuisi"), "swap")
    except FileNotFoundError as exc:
        print(f"cross_person_floors: error: {exc}", file=sys.stderr)
        return 2
    folds = make_splits(trials, "group")
    res = floors(trials, folds, args.rest_relative)
    options = {k: True for k in ("rest_relative", "size_normalised") if getattr(args, k)}
    names = (nuisi.JOINTS, nuisi.JOINTS)
    for m in args.told:
        res[f"told:{m}"] = told(trials, folds, m, options, names)
    behs = [b for b in res["cross"] if b != "all"]
    print("| oracle | all | " + " | ".join(behs) + " |")
    print("|---|" + "---|" * (len(behs) + 1))
    for k, label in [("cross", "cross-person phase oracle"), ("same", "same-person phase oracle")] + [
            (f"told:{m}", f"{m} told the interaction") for m in args.told]:
        print(f"| {label} | " + " | ".join(f"{res[k][b]:.1f} cm" for b in ["all"] + behs) + " |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
