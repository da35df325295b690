"""Per-frame latency of every algorithm (paper Fig. 6) and end to end through the ROS graph.

    ros2 run interaction_learning benchmark [--quick] [--json FILE]

Models are trained once on synthetic 54-D agents (~120 frames per behaviour, the paper's
operating point) and replicated to 1..12 behaviours: latency depends on the sizes, not on the
parameter values. Timings are wall-clock per frame on one core (BLAS threads pinned to 1, see
interaction_ros.blas_threads; the count measured is printed first), median and p99 over the
timed frames. PM-IM's step against the memory-bandwidth bound, its EM speed-up and its training
time against hmmlearn are a study: ``python -m studies.model_speed``.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import json
import os
import sys
import time

from ..timing import cell, median_over, percentiles_ms
from .args import ArgumentParser, output_file


# The configurations timed per frame, per algorithm: level ("tiny": the test suite's report,
# "quick", "full") -> [(constructor parameters, table labels)], labels among ``path``, ``tau``,
# ``states``, ``cov``, ``series`` (the plot's line). An algorithm without an entry is timed
# with its defaults, once.
def _ppca_im_grid(level):
    # The paper's 7 latent dimensions at three embedding lengths.
    taus = (5, 20) if level == "tiny" else (5, 10, 20)
    return [({"tau": tau, "n_components": 7}, {"path": "posterior", "tau": tau, "series": f"tau={tau}"})
            for tau in taus]


def _pm_im_grid(level):
    states = [10, 30] if level == "tiny" else [10, 30, 70] if level == "quick" else [10, 30, 50, 60, 70]
    return [({"n_states": n, "covariance_type": cov, "n_iter": 5},
             {"path": "filter", "states": n, "cov": cov, "series": f"{n} states" if cov == "full" else ""})
            for cov in ("full", "diag") for n in states]


def _hmm_ppca_im_grid(level):
    states = [8] if level == "tiny" else [8, 12]
    return [({"n_states": n, "n_iter": 5}, {"path": "filter", "states": n, "cov": "ppca",
                                           "series": f"HMM-PPCA {n} states"}) for n in states]


GRIDS = {"ppca_im": _ppca_im_grid, "pm_im": _pm_im_grid, "hmm_ppca_im": _hmm_ppca_im_grid}


def grid(name: str, level: str) -> list:
    """The per-frame configurations of algorithm ``name`` at ``level`` (see ``GRIDS``)."""
    return GRIDS[name](level) if name in GRIDS else [({}, {"path": "online"})]


def _ppca_im_paper_em(model, B):
    """PPCA-IM's paper-faithful prediction (EM over the training data plus the query), which does
    not go through the stepper: a few frames only (it is slow)."""
    from ..models.ppca_im import TemporalEmbedding
    est = model.estimators_[0]
    times = []
    for z in TemporalEmbedding(model.tau).transform(B)[:3]:
        t0 = time.perf_counter()
        est.predict_em(z, max_iter=50)
        times.append(time.perf_counter() - t0)
    return [({"path": "paper-EM", "tau": model.tau}, times)]


# Further per-frame timings of a fitted one-behaviour model that do not go through its stepper:
# name -> f(model, partner frames) -> [(table labels, per-frame seconds)].
EXTRA_ROWS = {"ppca_im": _ppca_im_paper_em}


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
    return percentiles_ms(times)


def main(argv=None):
    ap = ArgumentParser(prog="benchmark", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer configurations and frames")
    ap.add_argument("--json", metavar="FILE", type=output_file, help="also write the figures as JSON")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument("--no-core", action="store_true", help="skip the learning-core tables")
    ap.add_argument("--markdown", nargs="+", metavar="JSON",
                    help="print the README's tables from files written by --json (medians over "
                         "several files: repeated runs on a shared machine), then exit")
    args = ap.parse_args(argv)
    if args.markdown:
        print(markdown(args.markdown))
        return 0
    threads = blas_threads.measured()
    print(f"Measured with {blas_threads.describe()}", flush=True)
    report = {"blas_threads": threads}
    if not args.no_core:
        report.update(_core(args))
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
    from ..library import InteractionLibrary
    from ..models import algorithm_names, get_algorithm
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

    level = "tiny" if tiny else "quick" if args.quick else "full"
    for name in algorithm_names():
        cls = get_algorithm(name)
        seed = {"random_state": args.seed} if "random_state" in cls.defaults() else {}
        for params, labels in grid(name, level):
            base = InteractionLibrary(name, **seed, **params).fit({"b0": data})
            cells = dict(algorithm=base.model.title, tau="-", states="-", cov="-", series="")
            cells.update(labels)
            for H in behaviours:
                lib = InteractionLibrary(base.model.replicate(H))
                med, p99 = _time_online(lib, B_test, repeats)
                emit(dict(cells, behaviors=H, median_ms=round(med, 4), p99_ms=round(p99, 4)))
            if tiny:
                continue
            for extra, times in EXTRA_ROWS.get(name, lambda m, B: [])(base.model, B_test):
                med, p99 = percentiles_ms(times)
                emit(dict(cells, series="", **extra, behaviors=1, median_ms=round(med, 2), p99_ms=round(p99, 2)))
    return {"latency": rows, "training": []}


def markdown(paths) -> str:
    """README tables from one or more ``--json`` reports (numbers: the median over the files)."""
    import numpy as np
    reports = []
    for p in paths:
        with open(p) as f:
            reports.append(json.load(f))

    out = [f"Medians over {len(reports)} run(s); BLAS threads: "
           + ", ".join(sorted({str(r.get('blas_threads', {}).get('threads')) for r in reports}))]
    lat = [r for r in reports if r.get("latency")]
    if lat:
        out += ["", "| algorithm | path | tau | states | cov | behaviours | median ms | p99 ms |",
                "|---|---|---|---|---|---|---|---|"]
        for i, row in enumerate(lat[0]["latency"]):
            same = [r["latency"][i] for r in lat if len(r["latency"]) > i]
            out.append(f"| {row['algorithm']} | {row['path']} | {row['tau']} | {row['states']} | "
                       f"{row['cov']} | {row['behaviors']} | {cell(median_over(same, 'median_ms'), 3)} | "
                       f"{cell(median_over(same, 'p99_ms'), 3)} |")
    gl = [r for r in reports if r.get("graph_layouts")]
    if gl:
        out += ["", "| layout | in Hz | out Hz | frames lost | skeleton -> response p50 / p99 ms | "
                "skeleton -> NAO command p50 / p99 ms | CPU ms per message |",
                "|---|---|---|---|---|---|---|"]
        for i, row in enumerate(gl[0]["graph_layouts"]):
            same = [r["graph_layouts"][i] for r in gl if len(r["graph_layouts"]) > i]
            lost = max(max(x["lost_response"], x["lost_command"]) for x in same)
            cpu = ", ".join(f"{k} {np.median([x['cpu_ms_per_msg'][k] for x in same]):.2f}"
                            for k in row["cpu_ms_per_msg"])
            out.append(f"| {row['layout']} | {row['input_hz']:.0f} | {row['model_hz']:.0f} | "
                       f"{lost} of {row['due']} (worst run) | {cell(median_over(same, 'p50_response_ms'))} / "
                       f"{cell(median_over(same, 'p99_response_ms'))} | {cell(median_over(same, 'p50_command_ms'))} / "
                       f"{cell(median_over(same, 'p99_command_ms'))} | {cpu} |")
    return "\n".join(out)


if __name__ == "__main__":
    sys.exit(main())
