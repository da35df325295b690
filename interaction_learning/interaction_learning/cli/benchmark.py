"""Per-frame latency of PPCA-IM and PM-IM (paper Fig. 6) and PM-IM training time vs hmmlearn.

    ros2 run interaction_learning benchmark [--quick] [--json FILE]

Models are trained once on synthetic 54-D agents (~120 frames per behaviour, the paper's
operating point) and replicated to 1..12 behaviours: latency depends on the sizes, not on the
parameter values. Timings are wall-clock per frame on one core (BLAS threads pinned to 1, see
interaction_learning.blas_threads; the count measured is printed first), median and p99 over the
timed frames.
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import json
import os
import sys
import time

from .args import ArgumentParser, output_file


def _percentiles(samples):
    import numpy as np
    s = np.asarray(samples) * 1e3
    return float(np.median(s)), float(np.percentile(s, 99))


def _time_online(lib, B, repeats):
    online = lib.online()
    online.step(B[0])
    times = []
    clock = time.perf_counter
    for _ in range(repeats):
        for b in B:
            t0 = clock()
            online.step(b)
            times.append(clock() - t0)
    return _percentiles(times)


def main(argv=None):
    ap = ArgumentParser(prog="benchmark", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer configurations and frames")
    ap.add_argument("--json", metavar="FILE", type=output_file, help="also write the figures as JSON")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument("--graph", metavar="MODEL",
                    help="also measure end-to-end latency through the ROS graph with this model file")
    ap.add_argument("--graph-bag", metavar="BAG", help="skeleton stream for --graph "
                    "(default: a held-out martial-arts bag of bags/)")
    ap.add_argument("--retarget", action="store_true",
                    help="with --graph: include the retarget node (latency to /nao/joint_commands)")
    ap.add_argument("--no-core", action="store_true", help="skip the learning-core tables")
    args = ap.parse_args(argv)
    threads = blas_threads.measured()
    print(f"Measured with {blas_threads.describe()}", flush=True)
    report = {"blas_threads": threads}
    if not args.no_core:
        report.update(_core(args))
    if args.graph:
        from .graph_latency import measure, print_results
        bag = args.graph_bag or os.path.join("bags", "martial_arts", "kick_left_low_03")
        res = measure(args.graph, bag, retarget=args.retarget)
        print_results(res, "to /nao/joint_commands" if args.retarget else "to /interaction/response")
        report["graph"] = res
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
        print(f"\nwrote {args.json}")
    return 0


def latency_tables(quick=False, tiny=False, seed=0) -> dict:
    """The learning-core tables as data: {"latency": rows, "training": rows}; ``tiny`` is the
    smallest grid (the main job's report in the test suite)."""
    return _core(argparse.Namespace(quick=quick, tiny=tiny, seed=seed))


def _core(args):
    import numpy as np
    from ..library import InteractionLibrary
    from ..synthetic import demos

    D = 54
    data = demos(n_behaviors=1, n_trials=2, seed=args.seed, T=60, da=D, db=D)["b0"]
    B_test = data[0][1]
    tiny = getattr(args, "tiny", False)      # smallest grid (the report in the test suite)
    behaviours = [1, 4] if tiny else [1, 4, 12] if args.quick else [1, 2, 4, 8, 12]
    repeats = 1 if args.quick or tiny else 3
    rows = []

    def emit(row):
        rows.append(row)
        print("  ".join(f"{row[k]!s:>{w}}" for k, w in COLS), flush=True)

    COLS = [("algorithm", 9), ("path", 10), ("tau", 4), ("states", 6), ("cov", 5),
            ("behaviors", 9), ("median_ms", 10), ("p99_ms", 9)]
    print("Per-frame prediction latency (one core), paper Fig. 6 reports ~400 ms for one 60-state PM-IM")
    print("  ".join(f"{k:>{w}}" for k, w in COLS))

    for tau in ((5, 20) if tiny else (5, 10, 20)):
        base = InteractionLibrary("ppca_im", tau=tau, n_components=7, random_state=args.seed).fit({"b0": data})
        title = base.model.title
        for H in behaviours:
            lib = InteractionLibrary(base.model.replicate(H))
            med, p99 = _time_online(lib, B_test, repeats)
            emit(dict(algorithm=title, path="posterior", tau=tau, states="-", cov="-",
                      behaviors=H, median_ms=round(med, 4), p99_ms=round(p99, 4), series=f"tau={tau}"))
        if tiny:
            continue
        # Paper-faithful: EM over training data + query, a few frames only (it is slow).
        model = base.model.estimators_[0]
        from ..models.ppca_im import TemporalEmbedding
        Zo = TemporalEmbedding(tau).transform(B_test)[:3]
        times = []
        for z in Zo:
            t0 = time.perf_counter()
            model.predict_em(z, max_iter=50)
            times.append(time.perf_counter() - t0)
        med, p99 = _percentiles(times)
        emit(dict(algorithm=title, path="paper-EM", tau=tau, states="-", cov="-", behaviors=1,
                  median_ms=round(med, 2), p99_ms=round(p99, 2), series=""))

    state_grid = [10, 30] if tiny else [10, 30, 70] if args.quick else [10, 30, 50, 60, 70]
    for ctype in ("full", "diag"):
        for N in state_grid:
            base = InteractionLibrary("pm_im", n_states=N, covariance_type=ctype, n_iter=5,
                                      random_state=args.seed).fit({"b0": data})
            for H in behaviours:
                lib = InteractionLibrary(base.model.replicate(H))
                med, p99 = _time_online(lib, B_test, repeats)
                emit(dict(algorithm=base.model.title, path="filter", tau="-", states=N, cov=ctype,
                          behaviors=H, median_ms=round(med, 4), p99_ms=round(p99, 4),
                          series=f"{N} states" if ctype == "full" else ""))

    for N in ([8] if tiny else [8, 12]):     # HMM-PPCA-IM: N states per behaviour, q = 3
        base = InteractionLibrary("hmm_ppca_im", n_states=N, n_iter=5,
                                  random_state=args.seed).fit({"b0": data})
        for H in behaviours:
            lib = InteractionLibrary(base.model.replicate(H))
            med, p99 = _time_online(lib, B_test, repeats)
            emit(dict(algorithm=base.model.title, path="filter", tau="-", states=N, cov="ppca",
                      behaviors=H, median_ms=round(med, 4), p99_ms=round(p99, 4),
                      series=f"HMM-PPCA {N} states"))

    if tiny:
        return {"latency": rows, "training": []}
    print("\nPM-IM (PathMapHMM) training, one behaviour, 2 trials x 60 frames of 54+54-D (EM 20 iterations)")
    train_rows = []
    from ..models.pm_im import PathMapHMM
    for N, ctype in ((60, "full"), (60, "diag"), (10, "diag"), (5, "full")):
        t0 = time.perf_counter()
        m = PathMapHMM(n_states=N, covariance_type=ctype, n_iter=20, tol=-1.0,
                       random_state=args.seed).fit(data)
        ours = time.perf_counter() - t0
        theirs, note = _hmmlearn_fit(data, N, ctype, args.seed)
        train_rows.append(dict(states=N, cov=ctype, ours_s=round(ours, 3), ours_ll=round(float(m.log_likelihood_[-1]), 1),
                               hmmlearn_s=theirs, hmmlearn=note))
        print(f"  states {N:3d} {ctype:4s}: ours {ours:7.3f} s (final log-lik {m.log_likelihood_[-1]:.1f}); "
              f"hmmlearn {theirs if theirs is not None else '-'} s ({note})", flush=True)

    return {"latency": rows, "training": train_rows}


def _hmmlearn_fit(data, N, ctype, seed):
    try:
        import logging
        import warnings
        import numpy as np
        from hmmlearn.hmm import GaussianHMM
    except ImportError:
        return None, "hmmlearn not installed"
    logging.getLogger("hmmlearn").setLevel(logging.CRITICAL)  # it logs per-iteration degeneracy
    X = np.concatenate([np.concatenate([a, b], axis=1) for a, b in data])
    lengths = [len(a) for a, _ in data]
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            h = GaussianHMM(n_components=N, covariance_type=ctype, n_iter=20, tol=-1.0,
                            random_state=seed).fit(X, lengths)
            score = h.score(X, lengths)
        except (ValueError, np.linalg.LinAlgError) as exc:  # hmmlearn fails outright at some settings
            return None, f"failed: {type(exc).__name__}"
    dt = round(time.perf_counter() - t0, 3)
    if not np.isfinite(score):
        return dt, "log-likelihood NaN"
    return dt, f"log-lik {score:.1f}"


if __name__ == "__main__":
    sys.exit(main())
