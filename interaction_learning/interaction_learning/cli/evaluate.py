"""Leave-one-trial-out evaluation of PPCA-IM, PM-IM and two baselines on demonstration bags.

    ros2 run interaction_learning evaluate BAG_OR_FOLDER... [--json FILE] [--csv FILE]

Every trial of every behaviour is held out once: the held-out behaviour's model is retrained
without it (the other behaviours' models use all their trials), and the trial is replayed
frame by frame through the online predictor. Reported per algorithm: controlled-agent
joint-angle RMSE (rad), wrist position error (cm), behaviour recognition accuracy from the
attack onset, and the time from the onset to a stable correct decision. Baselines: nearest
neighbour and ridge regression on the temporal embedding (pooled over behaviours). A behaviour
with a single trial (e.g. one real recording) is cut into --split time segments that serve as
its trials. All bags are used, held-out ones included.
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import csv
import json
import sys
import time

BASELINES = ("nn", "ridge")


def _algos():
    from ..models import algorithm_names
    return (*algorithm_names(), *BASELINES)


def build_parser():
    ap = argparse.ArgumentParser(prog="evaluate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="+", help="bag folders or folders of bags")
    ap.add_argument("--json", metavar="FILE", help="write all figures as JSON")
    ap.add_argument("--csv", metavar="FILE", help="write the per-trial table as CSV")
    ap.add_argument("--algorithms", nargs="+", choices=_algos(), default=list(_algos()))
    ap.add_argument("--rate", type=float, default=10.0, help="model rate, Hz (default 10)")
    ap.add_argument("--tau", type=int, default=20, help="temporal embedding (PPCA-IM, baselines)")
    ap.add_argument("--latent-dims", type=int, default=7, help="PPCA-IM latent dims (paper: 7)")
    ap.add_argument("--states", type=int, default=30, help="PM-IM states per behaviour")
    ap.add_argument("--iterations", type=int, default=30, help="PM-IM EM iterations")
    ap.add_argument("--ridge-alpha", type=float, default=1.0)
    ap.add_argument("--split", type=int, default=2, help="segments for single-trial behaviours")
    ap.add_argument("--onset-threshold", type=float, default=0.2, help="rad, attack onset detection")
    ap.add_argument("--cm-per-unit", type=float, default=None,
                    help="length unit of the bags' skeletons in cm (default: from the bags; 1 for cm)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quiet", action="store_true")
    return ap


def main(argv=None):
    args = build_parser().parse_args(argv)
    import numpy as np
    from ..bagio import BagError, find_bags, read_demonstration_bag
    from ..evaluation import NearestNeighbourIM, RidgeIM, onset_index, recognition, trial_metrics
    from ..library import InteractionLibrary
    from ..models import algorithm_names, get_algorithm
    from .. import skeleton as sk

    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    t_start = time.perf_counter()
    try:
        trials = {}
        offsets = {}
        unit = {}
        for bag in find_bags(args.bags):
            d = read_demonstration_bag(bag)
            _, A, B = d.aligned(args.rate)
            trials.setdefault(d.behavior, []).append((A, B, bag))
            if "demonstrator_offsets" in d.info and d.behavior not in offsets:
                offsets[d.behavior] = {k: np.asarray(v) for k, v in d.info["demonstrator_offsets"].items()}
            unit.setdefault(d.behavior, d.info.get("length_unit", "cm"))
    except (BagError, OSError) as exc:
        print(f"evaluate: error: {exc}", file=sys.stderr)
        return 2
    for name, ts in list(trials.items()):
        if len(ts) == 1:
            A, B, bag = ts[0]
            cuts = np.array_split(np.arange(len(A)), args.split)
            trials[name] = [(A[c], B[c], f"{bag}#part{k}") for k, c in enumerate(cuts)]
            say(f"[evaluate] {name}: one trial, cut into {args.split} segments of ~{len(cuts[0])} frames")
    short = [(n, len(A)) for n, ts in trials.items() for A, _, _ in ts if len(A) <= args.tau + 1]
    if short:
        print(f"evaluate: error: a trial of {short[0][0]!r} has {short[0][1]} frames at {args.rate:g} Hz, "
              f"too short for --tau {args.tau}", file=sys.stderr)
        return 2
    behaviors = sorted(trials)
    flags = dict(tau=args.tau, n_components=args.latent_dims, n_states=args.states, n_iter=args.iterations)

    def fit(algo, name, ts):
        own = {p.name for p in get_algorithm(algo).PARAMS}
        lib = InteractionLibrary(algo, random_state=args.seed,
                                 **{k: v for k, v in flags.items() if k in own})
        return lib.fit({name: [(A, B) for A, B, _ in ts]}).model

    full = {}
    for algo in algorithm_names():
        if algo in args.algorithms:
            say(f"[evaluate] training {algo} on all trials of {len(behaviors)} behaviours")
            full[algo] = {n: fit(algo, n, trials[n]) for n in behaviors}
    rows = []
    n_trials = sum(len(v) for v in trials.values())
    k = 0
    for name in behaviors:
        for i, (A, B, bag) in enumerate(trials[name]):
            k += 1
            rest = [t for j, t in enumerate(trials[name]) if j != i]
            onset = onset_index(B, args.onset_threshold)
            cm = args.cm_per_unit if args.cm_per_unit is not None else (1.0 if unit[name] == "cm" else float("nan"))
            off = offsets.get(name)
            for algo in args.algorithms:
                if algo not in BASELINES:
                    models = [full[algo][n] if n != name else fit(algo, name, rest) for n in behaviors]
                    lib = InteractionLibrary(get_algorithm(algo).merge(models))
                    r = lib.predict(B)
                    w = 0   # the models answer every frame
                    m = trial_metrics(r["mean"], A, w, off, cm)
                    m.update(recognition(r["selected"], behaviors, name, onset, w, args.rate))
                else:
                    pool = [(a, b) for n in behaviors for j, (a, b, _) in enumerate(trials[n])
                            if not (n == name and j == i)]
                    model = (NearestNeighbourIM(args.tau) if algo == "nn"
                             else RidgeIM(args.tau, args.ridge_alpha)).fit(pool)
                    m = trial_metrics(model.predict(B), A, args.tau, off, cm)
                    m.update({"accuracy": None, "decision_s": None})
                rows.append(dict(behavior=name, trial=str(bag), algorithm=algo, **m))
            say(f"[evaluate] {k}/{n_trials} {name} trial {i}: " + ", ".join(
                f"{r['algorithm']} {r['rmse_rad']:.3f} rad" for r in rows[-len(args.algorithms):]))

    def mean(vals):
        vals = [v for v in vals if v is not None and np.isfinite(v)]
        return float(np.mean(vals)) if vals else None

    summary = {}
    for algo in args.algorithms:
        rs = [r for r in rows if r["algorithm"] == algo]
        summary[algo] = {"rmse_rad": mean([r["rmse_rad"] for r in rs]),
                         "wrist_error_cm": mean([r["wrist_error_cm"] for r in rs]),
                         "recognition_accuracy": mean([r["accuracy"] for r in rs]),
                         "decision_s": mean([r["decision_s"] for r in rs]),
                         "trials": len(rs)}
    print(f"\nLeave-one-trial-out over {n_trials} trials of {len(behaviors)} behaviours "
          f"({time.perf_counter() - t_start:.0f} s)")
    print(f"{'algorithm':10s} {'RMSE rad':>9s} {'wrist cm':>9s} {'recog %':>8s} {'decide s':>9s}")
    def fmt(v, f):
        return (f % v) if v is not None else f"{'-':>{len(f % 0.0)}s}"
    names = {"nn": "NN-embed", "ridge": "ridge-emb",
             **{a: get_algorithm(a).title for a in algorithm_names()}}
    for algo, s in summary.items():
        print(f"{names[algo]:10s} {fmt(s['rmse_rad'], '%9.4f')} {fmt(s['wrist_error_cm'], '%9.2f')} "
              f"{fmt(None if s['recognition_accuracy'] is None else 100 * s['recognition_accuracy'], '%8.1f')} "
              f"{fmt(s['decision_s'], '%9.2f')}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"summary": summary, "trials": rows, "behaviors": behaviors,
                       "settings": vars(args)}, f, indent=1, default=str)
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=list(rows[0]))
            wr.writeheader()
            wr.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
