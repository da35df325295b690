"""PM-IM's states as stages of the behaviour: the initialisation and the topology of its HMM on
the development protocol (studies.strangers_protocol: every set, identical splits, the default
features), against the paper's PM-IM, the mean posture and gmr.

    python -m studies.strangers_phase [--shared ../shared] [--sets swap pairs kth cmu]
        [--variants NAME ...] [--config rest_own+size@hold0.1] [--cache DIR] [--markdown F]

Variants (:data:`VARIANTS`, PM-IM hyper-parameters): the paper's (K-means on [a, b], ergodic),
its K-means seeds (the spread a variant must beat), ``init=time`` (the states start as stages
in time order, each trial cut into equal segments, transitions free) and ``topology=left_right``
(the same stages, transitions only forward within the band), at 10, 20 and 30 states. Each
(set, variant) is cached as JSON under ``--cache``; prints one table (RMSE cm / recognition per
set) and, per variant, the sets where it is worse than the paper's PM-IM by more than the
protocol's tolerance (strangers_protocol.NO_WORSE_CM) and where it is better; then, per set,
the gain over the mean posture per interaction and per joint of the main variants
(:data:`GAINS`).
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (pins BLAS threads before numpy)

import argparse
import json
import os
import sys

from studies.strangers_protocol import NO_WORSE_CM, SETS, cell, load_set, run_one

LR = {"init": "time", "topology": "left_right"}
VARIANTS = {
    "pm_im (paper: K-means, ergodic, 30 states)": {},
    "pm_im K-means seed 1": {"random_state": 1},
    "pm_im K-means seed 2": {"random_state": 2},
    "pm_im K-means seed 3": {"random_state": 3},
    "pm_im K-means, 10 states": {"n_states": 10},
    "pm_im K-means, 20 states": {"n_states": 20},
    "pm_im K-means, 10 states, seed 1": {"n_states": 10, "random_state": 1},
    "pm_im K-means, 10 states, seed 2": {"n_states": 10, "random_state": 2},
    "pm_im K-means, 10 states, seed 3": {"n_states": 10, "random_state": 3},
    "pm_im init=time, 10 states": {"init": "time", "n_states": 10},
    "pm_im init=time, 20 states": {"init": "time", "n_states": 20},
    "pm_im init=time, 30 states": {"init": "time"},
    "pm_im left_right, 10 states": dict(LR, n_states=10),
    "pm_im left_right, 20 states": dict(LR, n_states=20),
    "pm_im left_right, 30 states": dict(LR),
    "pm_im left_right, 20 states, max_jump 1": dict(LR, n_states=20, max_jump=1),
    "gmr": None,
    "mean posture": None,
}
REFERENCE = "pm_im (paper: K-means, ergodic, 30 states)"


def _key(name):
    return "".join(c if c.isalnum() else "_" for c in name)


GAINS = ("pm_im (paper: K-means, ergodic, 30 states)", "pm_im init=time, 10 states",
         "pm_im init=time, 30 states", "pm_im left_right, 10 states", "pm_im left_right, 20 states",
         "gmr")


def run_variant(st, trials, group_by, config, name, say):
    """evaluate of one variant on one set: its summary (rmse_cm, recognition, joint_rmse_cm,
    ...) with ``per_behavior`` {interaction: summary}, ``joints`` and ``wall_s``."""
    params = VARIANTS[name]
    method = "pm_im" if params is not None else ("mean" if name == "mean posture" else name)
    res = run_one(st, trials, group_by, config, [method], say,
                  params={"pm_im": params} if params else None)
    return dict(res["methods"][method], per_behavior=res["per_behavior"][method],
                joints=res["joints"], wall_s=res["wall_s"])


def table(results, sets, names):
    lines = ["| variant | " + " | ".join(sets) + " |", "|---|" + "---|" * len(sets)]
    for n in names:
        lines.append(f"| {n} | " + " | ".join(cell(results.get((st, n))) for st in sets) + " |")
    return "\n".join(lines)


def gains(results, st, names):
    """Per interaction, then per joint, on set ``st``: each variant's RMSE minus the mean
    posture's (cm; negative: a gain over the mean posture)."""
    mean = results.get((st, "mean posture"))
    rows = [(n, results[(st, n)]) for n in names if (st, n) in results and n != "mean posture"]
    if mean is None or not rows:
        return ""
    behs = sorted(mean["per_behavior"])
    lines = [f"| {st}: RMSE - mean posture's, cm | all | " + " | ".join(behs) + " |",
             "|---|" + "---|" * (len(behs) + 1)]
    for n, r in rows:
        d = [r["rmse_cm"] - mean["rmse_cm"]] + [r["per_behavior"][b]["rmse_cm"] -
                                                mean["per_behavior"][b]["rmse_cm"] for b in behs]
        lines.append(f"| {n} | " + " | ".join(f"{v:+.1f}" for v in d) + " |")
    joints = mean["joints"]
    lines += ["", f"| {st}: per joint | " + " | ".join(joints) + " |", "|---|" + "---|" * len(joints),
              "| mean posture (RMSE) | " + " | ".join(f"{v:.1f}" for v in mean["joint_rmse_cm"]) + " |"]
    for n, r in rows:
        lines.append(f"| {n} | " + " | ".join(f"{a - b:+.1f}" for a, b in
                                               zip(r["joint_rmse_cm"], mean["joint_rmse_cm"])) + " |")
    return "\n".join(lines)


def verdict(results, sets, names, tol=NO_WORSE_CM):
    """Per variant: the sets where it is worse than the reference by more than ``tol`` cm, and
    where it is better by more than that."""
    lines = [f"| variant | worse than the paper's by more than {tol} cm | better by more than "
             f"{tol} cm | mean change, cm |", "|---|---|---|---|"]
    for n in names:
        if n == REFERENCE or VARIANTS[n] is None:
            continue
        worse, better, deltas = [], [], []
        for st in sets:
            a, b = results.get((st, n)), results.get((st, REFERENCE))
            if a is None or b is None:
                continue
            d = a["rmse_cm"] - b["rmse_cm"]
            deltas.append(d)
            if d > tol:
                worse.append(f"{st} {d:+.2f}")
            elif d < -tol:
                better.append(f"{st} {d:+.2f}")
        if deltas:
            lines.append(f"| {n} | {', '.join(worse) or '**none**'} | {', '.join(better) or '-'} "
                         f"| {sum(deltas) / len(deltas):+.2f} |")
    return "\n".join(lines)


def rest_stages(trials, config, n_states, say):
    """Where a left_right PM-IM puts the rest before and after the interaction: trained on
    every trial of the set (the features of ``config``), the Viterbi path of each training
    trial; says the frames in the first and the last stage against the frames before and after
    the trial's active part (median, correlation) and how many paths end in the last stage."""
    import numpy as np

    from interaction_learning.features import transform_demos
    from interaction_learning.models.hmm import viterbi
    from interaction_learning.models.pm_im import PMIM
    from studies.strangers_protocol import CONFIGS, joint_names
    features, _, hold = config.partition("@hold")
    options = dict(CONFIGS[features], **({"hold_idle_m": float(hold)} if hold else {}))
    demos, actives = {}, {}
    for t in trials:
        demos.setdefault(t.behavior, []).append((t.A, t.B))
        actives.setdefault(t.behavior, []).append(tuple(t.active))
    names_a, names_b = joint_names(trials)
    demos, _ = transform_demos(demos, options, names_a, names_b, actives=actives)
    model = PMIM(n_states=n_states, init="time", topology="left_right").fit(demos)
    before, first, after, last, ends = [], [], [], [], []
    for b, m in zip(model.behaviors_, model.estimators_):
        for (A, B), (start, stop) in zip(demos[b], actives[b]):
            path, _ = viterbi(m._log_emission_joint(A, B), m._log_start, m._log_trans)
            before.append(start)
            after.append(len(A) - stop)
            first.append(int(np.sum(path == 0)))
            last.append(int(np.sum(path == n_states - 1)))
            ends.append(path[-1] == n_states - 1)
    say(f"[phase] left_right, {n_states} stages: frames in the first stage {np.median(first):.0f} "
        f"(median) against {np.median(before):.0f} before the active part (correlation "
        f"{np.corrcoef(before, first)[0, 1]:.2f}); in the last stage {np.median(last):.0f} against "
        f"{np.median(after):.0f} after it ({np.corrcoef(after, last)[0, 1]:.2f}); "
        f"{100 * np.mean(ends):.0f} % of the paths end in the last stage")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m studies.strangers_phase", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--shared", default=os.path.join(here, "..", "..", "shared"),
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--sets", nargs="+", choices=SETS, default=list(SETS))
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS),
                    metavar="NAME", help="the variants (default: all of VARIANTS)")
    ap.add_argument("--config", default="rest_own+size@hold0.1",
                    help="the feature configuration (strangers_protocol CONFIGS[@holdM]; default "
                         "the defaults)")
    ap.add_argument("--cache", default="/tmp/strangers_phase",
                    help="folder of the cached results (one JSON per set and variant)")
    ap.add_argument("--seed", type=int, default=0, help="the pseudo-pairs' sizes and noise")
    ap.add_argument("--markdown", metavar="FILE", help="also write the tables here")
    ap.add_argument("--rest-stages", nargs="*", type=int, metavar="N", default=None,
                    help="instead of the tables: where left_right models of N stages (default "
                         "10 20) put the rest before and after the interaction, per set")
    args = ap.parse_args(argv)
    say = lambda s: print(s, flush=True)  # noqa: E731
    if not os.path.isdir(os.path.join(args.shared, "mocap")):
        print(f"strangers_phase: error: {args.shared}/mocap is absent", file=sys.stderr)
        return 2
    if args.rest_stages is not None:
        for st in args.sets:
            trials, _ = load_set(st, args.shared, args.seed, lambda line: None)
            say(f"[phase] {st}:")
            for n in args.rest_stages or (10, 20):
                rest_stages(trials, args.config, n, say)
        return 0
    os.makedirs(args.cache, exist_ok=True)
    names = list(args.variants)
    if REFERENCE not in names:
        names.insert(0, REFERENCE)
    results = {}
    for st in args.sets:
        trials = None
        for n in names:
            path = os.path.join(args.cache, f"{st}-{args.config}-s{args.seed}-{_key(n)}-v2.json")
            if os.path.exists(path):
                with open(path) as f:
                    results[(st, n)] = json.load(f)
                continue
            if trials is None:
                trials, group_by = load_set(st, args.shared, args.seed, say)
            results[(st, n)] = s = run_variant(st, trials, group_by, args.config, n,
                                               lambda line: None)
            with open(path, "w") as f:
                json.dump(s, f, default=str)
            say(f"[phase] {st} / {n}: {cell(s)} ({s['wall_s']:.0f} s)")
    text = (f"RMSE cm / recognition, features {args.config}, pseudo-pair seed {args.seed}\n\n"
            + table(results, args.sets, names) + "\n\n" + verdict(results, args.sets, names))
    for st in args.sets:
        g = gains(results, st, [n for n in GAINS if n in names])
        if g:
            text += "\n\n" + g
    from studies.paths import print_report
    print_report(text, args.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
