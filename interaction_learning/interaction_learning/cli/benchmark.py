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
                    help="with --sustained: include the retarget node (latency to /nao/joint_commands)")
    ap.add_argument("--graph-rates", type=float, nargs="+", default=[30.0, 120.0], metavar="HZ",
                    help="with --graph: skeleton input rates (default 30 120)")
    ap.add_argument("--graph-model-rate", type=float, default=30.0, metavar="HZ",
                    help="with --graph: ingest output (model) rate (default 30)")
    ap.add_argument("--sustained", action="store_true",
                    help="with --graph: also search the highest input rate with no frame lost "
                         "(separate processes, model at the input rate)")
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
    if args.graph:
        from .graph_latency import measure, measure_layouts, print_layouts, print_results
        bag = args.graph_bag or os.path.join("bags", "martial_arts", "kick_left_low_03")
        rows = measure_layouts(args.graph, bag, rates=tuple(args.graph_rates),
                               model_rate=args.graph_model_rate)
        print_layouts(rows)
        report["graph_layouts"] = rows
        if args.sustained:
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
        for params, labels in cls.benchmark_grid(level):
            base = InteractionLibrary(name, **seed, **params).fit({"b0": data})
            cells = dict(algorithm=base.model.title, tau="-", states="-", cov="-", series="")
            cells.update(labels)
            for H in behaviours:
                lib = InteractionLibrary(base.model.replicate(H))
                med, p99 = _time_online(lib, B_test, repeats)
                emit(dict(cells, behaviors=H, median_ms=round(med, 4), p99_ms=round(p99, 4)))
            if tiny:
                continue
            for extra, times in base.model.benchmark_extra_rows(B_test):
                med, p99 = _percentiles(times)
                emit(dict(cells, series="", **extra, behaviors=1, median_ms=round(med, 2), p99_ms=round(p99, 2)))

    if tiny:
        return {"latency": rows, "training": []}
    bound = _bandwidth_bound(data, args.seed, repeats)
    em = _em_speed(args.seed)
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

    return {"latency": rows, "training": train_rows, "bandwidth_bound": bound, "em": em}


def markdown(paths) -> str:
    """README tables from one or more ``--json`` reports (numbers: the median over the files)."""
    import numpy as np
    reports = []
    for p in paths:
        with open(p) as f:
            reports.append(json.load(f))

    def med(rows_per_report, key):
        vals = [r[key] for r in rows_per_report if r.get(key) is not None]
        return float(np.median(vals)) if vals else None

    def fmt(v, nd=2):
        return "-" if v is None else f"{v:.{nd}f}"
    out = [f"Medians over {len(reports)} run(s); BLAS threads: "
           + ", ".join(sorted({str(r.get('blas_threads', {}).get('threads')) for r in reports}))]
    lat = [r for r in reports if r.get("latency")]
    if lat:
        out += ["", "| algorithm | path | tau | states | cov | behaviours | median ms | p99 ms |",
                "|---|---|---|---|---|---|---|---|"]
        for i, row in enumerate(lat[0]["latency"]):
            same = [r["latency"][i] for r in lat if len(r["latency"]) > i]
            out.append(f"| {row['algorithm']} | {row['path']} | {row['tau']} | {row['states']} | "
                       f"{row['cov']} | {row['behaviors']} | {fmt(med(same, 'median_ms'), 3)} | "
                       f"{fmt(med(same, 'p99_ms'), 3)} |")
    bw = [r for r in reports if r.get("bandwidth_bound")]
    if bw:
        out += ["", "| PM-IM 12 x 70 full step | emission | MB per frame | read GB/s | copy GB/s | "
                "bandwidth bound ms | step ms | x bound |", "|---|---|---|---|---|---|---|---|"]
        for i, row in enumerate(bw[0]["bandwidth_bound"]):
            same = [r["bandwidth_bound"][i] for r in bw if len(r["bandwidth_bound"]) > i]
            out.append(f"| {row.get('model', 'synthetic')} | {row['emission']} | "
                       f"{row['mb_per_frame']:.2f} | {fmt(med(same, 'read_gb_s'))} | "
                       f"{fmt(med(same, 'copy_gb_s'))} | {fmt(med(same, 'bound_ms'), 3)} | "
                       f"{fmt(med(same, 'step_ms'), 3)} | {fmt(med(same, 'x_bound'))} |")
    em = [r["em"] for r in reports if r.get("em")]
    if em:
        e = em[0]
        out += ["", f"PM-IM EM, {e['behaviors']} behaviours x {e['states']} states, "
                f"{e['iterations']} iterations: {fmt(med(em, 'fast_s'), 1)} s; the direct formulas "
                f"(before the speed-up) {fmt(med(em, 'direct_formulas_s'), 1)} s: "
                f"{fmt(med(em, 'speedup'), 1)}x, same log-likelihood: "
                f"{all(x['same_log_likelihood'] for x in em)}."]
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
                       f"{lost} of {row['due']} (worst run) | {fmt(med(same, 'p50_response_ms'))} / "
                       f"{fmt(med(same, 'p99_response_ms'))} | {fmt(med(same, 'p50_command_ms'))} / "
                       f"{fmt(med(same, 'p99_command_ms'))} | {cpu} |")
    return "\n".join(out)


def _median_ms(fn, n):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    import numpy as np
    return float(np.median(ts) * 1e3)


def _read_bandwidth(nbytes, n=300):
    """Bytes per second of a read-only stream over ``nbytes`` (a float32 GEMV, as the step's
    product: it only reads its matrix), and of a numpy copy (read + write counted)."""
    import numpy as np
    cols = 840
    M = np.ones((max(nbytes // 4 // cols, 1), cols), dtype=np.float32)
    v = np.ones(M.shape[0], dtype=np.float32)
    out = np.empty(cols, dtype=np.float32)
    read = M.nbytes / (_median_ms(lambda: np.dot(v, M, out=out), n) * 1e-3)
    src = np.ones(max(nbytes // 8, 1))
    dst = np.empty_like(src)
    copy = 2 * src.nbytes / (_median_ms(lambda: np.copyto(dst, src), n) * 1e-3)
    return read, copy


def _sample_bag_models(N, seed):
    """12 PM-IM behaviours of N states trained on the sample martial-arts bags (the paper's
    operating point: ~120 frames per behaviour at 10 Hz) and their partner frames; None when
    bags/martial_arts is absent (run from the repository)."""
    import numpy as np
    from ..dataset import load_training_set
    from ..models.pm_im import PathMapHMM
    folder = os.path.join("bags", "martial_arts")
    if not os.path.isdir(folder):
        return None
    demos = load_training_set(paths=[folder]).demos
    v = float(np.concatenate([np.concatenate([a, b], axis=1) for t in demos.values()
                              for a, b in t]).var(axis=0).mean())
    models = [PathMapHMM(n_states=N, n_iter=15, random_state=seed, data_variance=v).fit(t)
              for _, t in sorted(demos.items())]
    return models, np.concatenate([b for t in demos.values() for _, b in t])


def _bandwidth_bound(data, seed, repeats, H=12, N=70):
    """The PM-IM 12 x 70 full-covariance step against the memory-bandwidth bound of each
    formulation: bytes the step streams (emission GEMV coefficients, transition matrices, the
    selected behaviour's response moments) / the read bandwidth of a GEMV over as many bytes
    (the step's product only reads its matrix; below ~2 MB the matrix stays in the core's L2).
    Three emissions: the exact float64 quadratic form, float32 quadratic form, and the default
    (float32, low-rank form where it is smaller); on the benchmark's synthetic model (one
    behaviour replicated) and on 12 behaviours trained on the sample bags."""
    import numpy as np
    from ..models.pm_im import ForwardFilter, PathMapHMM
    m = PathMapHMM(n_states=N, n_iter=5, random_state=seed).fit(data)
    sets = [("synthetic", [m] * H, data[0][1])]
    bags = _sample_bag_models(N, seed)
    if bags is not None:
        sets.append(("sample bags", bags[0][:H], bags[1]))
    variants = (("float64 quadratic", np.float64, None), ("float32 quadratic", np.float32, None),
                ("float32 default", np.float32, 1e-8))
    out = []
    print(f"\nPM-IM {H} x {N} full-covariance step vs the memory-bandwidth bound (one core)")
    print(f"{'model':>12} {'emission':>18} {'MB/frame':>9} {'read GB/s':>10} {'copy GB/s':>10} "
          f"{'bound ms':>9} {'step ms':>8} {'x bound':>8}")
    for model_name, models, B in sets:
        for name, dtype, rank_tol in variants:
            f = ForwardFilter(models, emission_dtype=dtype, emission_rank_tol=rank_tol)
            streamed = (f.emission.bytes_per_frame + f._trans.nbytes + f._mean_a[0].nbytes
                        + f._second_a[0].nbytes)
            read, copy = _read_bandwidth(streamed)
            bound_ms = streamed / read * 1e3
            f.step(B[0])
            ts = []
            frames = B if len(B) <= 200 else B[:: max(len(B) // 200, 1)]
            for _ in range(max(repeats, 3)):
                for b in frames:
                    t0 = time.perf_counter()
                    f.step(b)
                    f.response(0)
                    ts.append(time.perf_counter() - t0)
            step_ms = float(np.median(ts) * 1e3)
            row = dict(model=model_name, emission=name, behaviors=H, states=N,
                       form=type(f.emission).__name__,
                       mb_per_frame=round(streamed / 1e6, 3), read_gb_s=round(read / 1e9, 2),
                       copy_gb_s=round(copy / 1e9, 2), bound_ms=round(bound_ms, 4),
                       step_ms=round(step_ms, 4), x_bound=round(step_ms / bound_ms, 2))
            out.append(row)
            print(f"{model_name:>12} {name:>18} {row['mb_per_frame']:9.2f} {row['read_gb_s']:10.2f} "
                  f"{row['copy_gb_s']:10.2f} {row['bound_ms']:9.4f} {row['step_ms']:8.4f} "
                  f"{row['x_bound']:8.2f}", flush=True)
    return out


def direct_formula_kernels():
    """The EM kernels before the speed-up, as (covariances, log_prob) replacements for
    ``pm_im._floored_weighted_covariances`` and ``GaussianEmission.log_prob``: a 3-operand einsum
    scatter, and einsum log-densities with solve()-based precision factors. Same results to round-off; used for the speed-up figure and its equality test."""
    import numpy as np
    from ..models import pm_im
    fast_log_prob = pm_im.GaussianEmission.log_prob

    def covariances(X, W, means, floor):
        Nk = W.sum(axis=0)
        S = np.einsum("tn,td,te->nde", W, X, X) / Nk[:, None, None]
        S -= np.einsum("nd,ne->nde", means, means)
        S = 0.5 * (S + np.swapaxes(S, 1, 2))
        return S + np.diag(floor)[None]

    def log_prob(self, X):
        if self.covariance_type != "full":
            return fast_log_prob(self, X)
        chol = np.linalg.cholesky(self.covars)
        U = np.swapaxes(np.linalg.solve(chol, np.broadcast_to(np.eye(X.shape[1]), chol.shape)), 1, 2)
        Y = np.einsum("td,nde->nte", X, U) - np.einsum("nd,nde->ne", self.means, U)[:, None, :]
        return self.log_norm[None, :] - 0.5 * np.einsum("nte,nte->tn", Y, Y)
    return covariances, log_prob


def _em_speed(seed, H=12, N=70, n_iter=20):
    """Baum-Welch for H behaviours x N states (2 trials x 60 frames of 54+54-D each): the fast
    kernels on all H, the direct formulas on one behaviour (times H), same iterations."""
    from ..models import pm_im
    from ..synthetic import demos
    dd = demos(n_behaviors=H, n_trials=2, seed=seed, T=60, da=54, db=54)
    t0 = time.perf_counter()
    lls = [pm_im.PathMapHMM(n_states=N, n_iter=n_iter, tol=-1, random_state=seed).fit(d).log_likelihood_[-1]
           for d in dd.values()]
    fast = time.perf_counter() - t0
    first = next(iter(dd.values()))
    covariances, log_prob = direct_formula_kernels()
    saved = pm_im._floored_weighted_covariances, pm_im.GaussianEmission.log_prob
    pm_im._floored_weighted_covariances, pm_im.GaussianEmission.log_prob = covariances, log_prob
    try:
        t0 = time.perf_counter()
        ref = pm_im.PathMapHMM(n_states=N, n_iter=n_iter, tol=-1, random_state=seed).fit(first)
        direct = (time.perf_counter() - t0) * H
    finally:
        pm_im._floored_weighted_covariances, pm_im.GaussianEmission.log_prob = saved
    row = dict(behaviors=H, states=N, iterations=n_iter, fast_s=round(fast, 2),
               direct_formulas_s=round(direct, 2), speedup=round(direct / fast, 1),
               same_log_likelihood=bool(abs(ref.log_likelihood_[-1] - lls[0]) < 1e-6 * abs(lls[0])))
    print(f"\nPM-IM EM, {H} behaviours x {N} states, {n_iter} iterations: {fast:.2f} s; the direct "
          f"formulas (einsum scatter, einsum log-densities) {direct:.2f} s (1 behaviour x {H}): "
          f"{row['speedup']}x, same log-likelihood: {row['same_log_likelihood']}", flush=True)
    return row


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
