"""PM-IM speed studies: the online step against the memory-bandwidth bound of each emission
formulation, the EM speed-up against the direct formulas, and training time against hmmlearn.

    python -m studies.model_speed [--quick] [--seed N] [--json FILE]
    python -m studies.model_speed --markdown FILE...     # the tables of doc/speed.md (medians)

Timings on one core (BLAS threads pinned to 1, as the nodes); the step-vs-bound table runs on
a synthetic model and, when bags/ is there (run from the workspace root), on 12 behaviours
trained on the sample martial-arts bags. Prints its tables and returns them as data.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import json
import os
import sys
import time

from interaction_learning.timing import cell, median_ms, median_over

__all__ = ["studies", "markdown", "bandwidth_bound", "em_speed", "direct_formula_kernels",
           "training_vs_hmmlearn", "main"]


def studies(seed: int, repeats: int, real_demos=None) -> dict:
    """All PM-IM studies: {"bandwidth_bound": rows, "em": row, "training": rows};
    ``real_demos``: the sample bags' demonstrations (or None)."""
    from interaction_learning.synthetic import demos
    data = demos(n_behaviors=1, n_trials=2, seed=seed, T=60, da=54, db=54)["b0"]
    bound = bandwidth_bound(data, seed, repeats, real_demos)
    em = em_speed(seed)
    return {"bandwidth_bound": bound, "em": em, "training": training_vs_hmmlearn(data, seed)}


def training_vs_hmmlearn(data, seed):
    """PathMapHMM fit time (20 EM iterations) against hmmlearn's GaussianHMM on the same data."""
    from interaction_learning.models.pm_im import PathMapHMM
    print("\nPM-IM (PathMapHMM) training, one behaviour, 2 trials x 60 frames of 54+54-D (EM 20 iterations)")
    rows = []
    for N, ctype in ((60, "full"), (60, "diag"), (10, "diag"), (5, "full")):
        t0 = time.perf_counter()
        m = PathMapHMM(n_states=N, covariance_type=ctype, n_iter=20, tol=-1.0, random_state=seed).fit(data)
        ours = time.perf_counter() - t0
        theirs, note = _hmmlearn_fit(data, N, ctype, seed)
        rows.append(dict(states=N, cov=ctype, ours_s=round(ours, 3),
                         ours_ll=round(float(m.log_likelihood_[-1]), 1), hmmlearn_s=theirs, hmmlearn=note))
        print(f"  states {N:3d} {ctype:4s}: ours {ours:7.3f} s (final log-lik {m.log_likelihood_[-1]:.1f}); "
              f"hmmlearn {theirs if theirs is not None else '-'} s ({note})", flush=True)
    return rows


def markdown(reports) -> list:
    """The README's PM-IM lines from ``benchmark --json`` reports (medians over the reports)."""
    out = []
    bw = [r for r in reports if r.get("bandwidth_bound")]
    if bw:
        out += ["", "| PM-IM 12 x 70 full step | emission | MB per frame | read GB/s | copy GB/s | "
                "bandwidth bound ms | step ms | x bound |", "|---|---|---|---|---|---|---|---|"]
        for i, row in enumerate(bw[0]["bandwidth_bound"]):
            same = [r["bandwidth_bound"][i] for r in bw if len(r["bandwidth_bound"]) > i]
            out.append(f"| {row.get('model', 'synthetic')} | {row['emission']} | "
                       f"{row['mb_per_frame']:.2f} | {cell(median_over(same, 'read_gb_s'))} | "
                       f"{cell(median_over(same, 'copy_gb_s'))} | {cell(median_over(same, 'bound_ms'), 3)} | "
                       f"{cell(median_over(same, 'step_ms'), 3)} | {cell(median_over(same, 'x_bound'))} |")
    em = [r["em"] for r in reports if r.get("em")]
    if em:
        e = em[0]
        out += ["", f"PM-IM EM, {e['behaviors']} behaviours x {e['states']} states, "
                f"{e['iterations']} iterations: {cell(median_over(em, 'fast_s'), 1)} s; the direct formulas "
                f"(before the speed-up) {cell(median_over(em, 'direct_formulas_s'), 1)} s: "
                f"{cell(median_over(em, 'speedup'), 1)}x, same log-likelihood: "
                f"{all(x['same_log_likelihood'] for x in em)}."]
    return out


def _read_bandwidth(nbytes, n=300):
    """Bytes per second of a read-only stream over ``nbytes`` (a float32 GEMV, as the step's
    product: it only reads its matrix), and of a numpy copy (read + write counted)."""
    import numpy as np
    cols = 840
    M = np.ones((max(nbytes // 4 // cols, 1), cols), dtype=np.float32)
    v = np.ones(M.shape[0], dtype=np.float32)
    out = np.empty(cols, dtype=np.float32)
    read = M.nbytes / (median_ms(lambda: np.dot(v, M, out=out), n) * 1e-3)
    src = np.ones(max(nbytes // 8, 1))
    dst = np.empty_like(src)
    copy = 2 * src.nbytes / (median_ms(lambda: np.copyto(dst, src), n) * 1e-3)
    return read, copy


def _sample_bag_models(demos, N, seed):
    """PM-IM behaviours of N states trained on ``demos`` (the sample bags: the paper's operating
    point, ~120 frames per behaviour at 10 Hz, one floor for all) and their partner frames."""
    import numpy as np
    from interaction_learning.models.pm_im import PathMapHMM
    v = float(np.concatenate([np.concatenate([a, b], axis=1) for t in demos.values()
                              for a, b in t]).var(axis=0).mean())
    models = [PathMapHMM(n_states=N, n_iter=15, random_state=seed, data_variance=v).fit(t)
              for _, t in sorted(demos.items())]
    return models, np.concatenate([b for t in demos.values() for _, b in t])


def bandwidth_bound(data, seed, repeats, real_demos=None, H=12, N=70):
    """The PM-IM 12 x 70 full-covariance step against the memory-bandwidth bound of each
    formulation: bytes the step streams (emission GEMV coefficients, transition matrices, the
    selected behaviour's response moments) / the read bandwidth of a GEMV over as many bytes
    (the step's product only reads its matrix; below ~2 MB the matrix stays in the core's L2).
    Three emissions: the exact float64 quadratic form, float32 quadratic form, and the default
    (float32, low-rank form where it is smaller); on the benchmark's synthetic model (one
    behaviour replicated) and on 12 behaviours trained on the sample bags."""
    import numpy as np
    from interaction_learning.models.pm_im import ForwardFilter, PathMapHMM
    m = PathMapHMM(n_states=N, n_iter=5, random_state=seed).fit(data)
    sets = [("synthetic", [m] * H, data[0][1])]
    if real_demos and len(real_demos) >= H:
        models, B = _sample_bag_models(real_demos, N, seed)
        sets.append(("sample bags", models[:H], B))
    variants = (("float64 quadratic", np.float64, None), ("float32 quadratic", np.float32, None),
                ("float32 default", np.float32, 1e-8))
    out = []
    print(f"\nPM-IM {H} x {N} full-covariance step vs the memory-bandwidth bound (one core)")
    print(f"{'model':>12} {'emission':>18} {'MB/frame':>9} {'read GB/s':>10} {'copy GB/s':>10} "
          f"{'bound ms':>9} {'step ms':>8} {'x bound':>8}")
    for model_name, models, B in sets:
        for name, dtype, rank_tol in variants:
            f = ForwardFilter(models, emission_dtype=dtype, emission_rank_tol=rank_tol)
            streamed = f.bytes_per_step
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
    from interaction_learning.models import pm_im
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


def em_speed(seed, H=12, N=70, n_iter=20):
    """Baum-Welch for H behaviours x N states (2 trials x 60 frames of 54+54-D each): the fast
    kernels on all H, the direct formulas on one behaviour (times H), same iterations."""
    from interaction_learning.models import pm_im
    from interaction_learning.synthetic import demos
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


def _sample_demos():
    """The sample martial-arts bags' demonstrations at the model rate (the paper's operating
    point: 12 behaviours, ~120 frames each), or None when bags/ is absent."""
    folder = os.path.join("bags", "martial_arts")
    if not os.path.isdir(folder):
        return None
    from interaction_learning.dataset import load_training_set
    return load_training_set(paths=[folder]).demos


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m studies.model_speed", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="one repeat instead of three")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    ap.add_argument("--markdown", nargs="+", metavar="JSON",
                    help="print doc/speed.md's PM-IM tables from files written by --json (medians), "
                         "then exit")
    args = ap.parse_args(argv)
    if args.markdown:
        reports = []
        for path in args.markdown:
            with open(path) as f:
                reports.append(json.load(f))
        print("\n".join(markdown(reports)))
        return 0
    print(f"Measured with {blas_threads.describe()}", flush=True)
    report = {"blas_threads": blas_threads.measured(),
              **studies(args.seed, 1 if args.quick else 3, _sample_demos())}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
