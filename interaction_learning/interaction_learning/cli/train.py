"""Train an interaction-model library (PPCA-IM or PM-IM) offline from demonstration bags.

    ros2 run interaction_learning train BAG_OR_FOLDER... --out MODEL_FILE
    ros2 run interaction_learning train --behavior punch=bags/p1 --behavior kick=bags/k1 --out m.npz

Bags follow the topic convention of bvh_to_bag (opponent on /human/joint_states, demonstrator on
/demonstrator/joint_states, behaviour label on /demonstration/info). Trials marked held_out in a
manifest.json beside the bags are left out unless --include-held-out is given. The model file is
written only when training succeeded, atomically.
"""
from __future__ import annotations

import argparse
import os
import sys
import time


def _states(text):
    """'60' -> 60; '20:70:10' -> [20, 30, ..., 70] (cross-validated)."""
    if ":" in text:
        parts = [int(p) for p in text.split(":")]
        if len(parts) not in (2, 3) or parts[0] < 1 or parts[1] < parts[0]:
            raise argparse.ArgumentTypeError(f"bad state range {text!r} (use MIN:MAX[:STEP])")
        step = parts[2] if len(parts) == 3 else 10
        return list(range(parts[0], parts[1] + 1, step))
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError("states must be positive")
    return n


def _latent(text):
    if text in ("auto", "95%"):
        return None
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError("latent dims must be positive or 'auto'")
    return n


def build_parser():
    ap = argparse.ArgumentParser(prog="train", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="*", help="bag folders or folders of bags (labels from the bags)")
    ap.add_argument("--behavior", action="append", default=[], metavar="NAME=BAG",
                    help="bag (or folder) with an explicit behaviour label; repeatable")
    ap.add_argument("--out", required=True, help="model library file to write (.npz)")
    ap.add_argument("--algorithm", choices=["ppca", "pmim"], default="pmim",
                    help="PPCA-IM or PM-IM (default pmim)")
    ap.add_argument("--opponent-topic", default="/human/joint_states")
    ap.add_argument("--demonstrator-topic", default="/demonstrator/joint_states")
    ap.add_argument("--rate", type=float, default=10.0, help="model rate, Hz (paper: 10)")
    ap.add_argument("--tau", type=int, default=20, help="PPCA-IM temporal embedding (paper: 20)")
    ap.add_argument("--latent-dims", type=_latent, default=None,
                    help="PPCA-IM latent dimension, or 'auto' for 95%% variance (default)")
    ap.add_argument("--shared-model", action="store_true",
                    help="PPCA-IM: one model over all behaviours instead of one per behaviour")
    ap.add_argument("--states", type=_states, default=30,
                    help="PM-IM states per behaviour, or MIN:MAX[:STEP] to cross-validate (default 30)")
    ap.add_argument("--covariance", choices=["full", "diag"], default="full")
    ap.add_argument("--reg-covar", type=float, default=1e-2, help="PM-IM covariance floor, rad^2")
    ap.add_argument("--iterations", type=int, default=50, help="PM-IM EM iterations (default 50)")
    ap.add_argument("--window", type=int, default=10, help="behaviour-selection window, frames")
    ap.add_argument("--hysteresis", type=float, default=2.0, help="selection hysteresis, nats")
    ap.add_argument("--include-held-out", action="store_true",
                    help="also train on trials a manifest marks held_out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    if not args.bags and not args.behavior:
        ap.error("give bags (or folders of bags) and/or --behavior NAME=BAG")
    from ..bagio import BagError
    from ..dataset import held_out_bags, load_training_set
    from ..library import InteractionLibrary, select_n_states
    from ..model_io import save_library
    from .. import skeleton as sk

    labelled = []
    for item in args.behavior:
        if "=" not in item:
            ap.error(f"--behavior takes NAME=BAG, got {item!r}")
        name, bag = item.split("=", 1)
        labelled.append((name, bag))
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    t0 = time.perf_counter()
    try:
        exclude = set() if args.include_held_out else held_out_bags(
            list(args.bags) + [b for _, b in labelled])
        progress = None if args.quiet else (
            lambda k, n, bag, beh, T: print(f"[train] read {k}/{n} {bag} ({beh}, {T} frames)", flush=True))
        data = load_training_set(args.bags, labelled, args.rate, args.opponent_topic,
                                 args.demonstrator_topic, exclude, progress)
    except (BagError, OSError) as exc:
        print(f"train: error: {exc}", file=sys.stderr)
        return 2
    if data.excluded:
        say(f"[train] left out {len(data.excluded)} held-out trials (manifest); "
            f"--include-held-out to use them")

    n_states = args.states
    cv_scores = {}
    if args.algorithm == "pmim" and isinstance(n_states, list):
        chosen = {}
        for name, trials in data.demos.items():
            best, scores = select_n_states(trials, n_states, random_state=args.seed,
                                           covariance_type=args.covariance, reg_covar=args.reg_covar,
                                           n_iter=min(args.iterations, 20))
            chosen[name] = best
            cv_scores[name] = scores
            say(f"[train] cross-validation {name}: states {best} "
                f"(held-out log-lik/frame: {', '.join(f'{k}: {v:.1f}' for k, v in scores.items())})")
        n_states = chosen
    if args.algorithm == "ppca":
        short = [(n, len(a)) for n, trials in data.demos.items() for a, _ in trials if len(a) <= args.tau]
        if short:
            print(f"train: error: trial of {short[0][0]!r} has {short[0][1]} frames at {args.rate} Hz, "
                  f"too short for tau={args.tau}", file=sys.stderr)
            return 2
    lib = InteractionLibrary(args.algorithm, tau=args.tau, n_components=args.latent_dims,
                             n_states=n_states, covariance_type=args.covariance,
                             reg_covar=args.reg_covar, n_iter=args.iterations,
                             shared_model=args.shared_model, window=args.window,
                             hysteresis=args.hysteresis, random_state=args.seed,
                             verbose=not args.quiet)
    try:
        lib.fit(data.demos)
    except (ValueError, FloatingPointError) as exc:
        print(f"train: error: training failed, no model written: {exc}", file=sys.stderr)
        return 2
    provenance = {"bags": data.bags, "trials": {k: len(v) for k, v in data.demos.items()},
                  "seed": args.seed, "excluded_held_out": data.excluded,
                  "command": "train " + " ".join(argv if argv is not None else sys.argv[1:]),
                  "cv_scores": cv_scores, "demonstrator_offsets": data.offsets}
    meta = save_library(args.out, lib, sk.ANGLE_NAMES, sk.ANGLE_NAMES, args.rate, provenance)
    dt = time.perf_counter() - t0
    say(f"[train] summary: {args.algorithm} library {os.path.abspath(args.out)}")
    for info in meta["per_behavior"]:
        detail = (f"latent dims {info['n_components']}" if args.algorithm == "ppca" else
                  f"states {info['n_states']}, training log-likelihood {info['log_likelihood']:.1f}")
        say(f"[train]   {info['name']:22s} trials {info['trials']:2d}  {detail}")
    say(f"[train]   {len(lib.behaviors_)} behaviours, {data.n_trials} trials, {data.n_frames} frames "
        f"at {args.rate:g} Hz, {dt:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
