"""A lever tried for beating the mean posture on new people: recalibrating a model's answer per
selected behaviour by cross-fitting.

    python -m studies.strangers_recalibration [--shared ../shared] [--sets pairs swap]
        [--seed 0] [--methods pm_im hmm_ppca_im gmr]

Across people a model's displacement answer can overshoot (it moves a joint the new person
holds still) or sit where the training people held a joint. A per (selected behaviour, answer
channel) affine map ``y ~ w * p + c``, ``w`` clipped to [0, 1] (shrinking towards the
behaviour's mean displacement, never amplifying), fitted by least squares on answers to people
the model did not see, is the standard stacking remedy. Variants (``MODES``):

* ``affine``: w and c per channel;
* ``scale``: w per channel, c = 0 (shrink towards the own rest);
* ``joint``: one w per joint (its three channels), c per channel;
* ``behaviour``: one w per behaviour, c per channel.

The calibration must come from people outside the test fold. ``inner``: inside each outer
fold, leave-one-group-out over its training groups (what ``train`` could do: needs two or more
training groups, so it applies to ``pairs`` only; ``swap`` has one person per training side,
KTH and CMU one trial). ``outer``: each outer fold calibrated on the other folds' answers (an
estimate of the same for ``swap``, where the calibration people are the one other person).
``oracle``: calibrated on the test answers themselves (an upper bound, not a result).

On the protocol's splits (studies.strangers_protocol), the default features
(features.DEFAULT_POSITION_OPTIONS, idle joints held), scored as the evaluation scores them
(RMSE cm over the active frames, in the test person's metres).
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (pins BLAS threads before numpy)

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

MODES = ("affine", "scale", "joint", "behaviour")


def answers_of(plan, m, data, trials_idx):
    """[(selected behaviour name per frame, answer (T, D) normalised, truth An, trial index,
    the answer's map to the trial's metres)] of method ``m`` fitted on ``data`` (evaluation's training data) for ``trials_idx``; idle
    joints held as evaluate holds them."""
    from interaction_learning import evaluation as ev
    from interaction_learning.features import hold_mask
    meth = ev._fit_method(plan, m, data, lambda *a, **k: None, {})
    out = []
    for i in trials_idx:
        An, Bn, back = plan.views[i]
        mean, sel = meth.run(Bn, a_map=back)
        mean = np.asarray(mean, dtype=np.float64)
        behaviours = getattr(meth, "behaviors", None)
        if sel is not None and behaviours:
            if plan.hold is not None:
                mean = mean * hold_mask(plan.hold, behaviours, range(An.shape[1] // 3))[np.asarray(sel)]
            beh = np.asarray(behaviours)[np.asarray(sel)]
        else:
            beh = np.full(len(An), "*")
        out.append((beh, mean, An, i, back))
    return out


def fit_calibration(rows, plan, mode):
    """{behaviour: (w (D,), c (D,))} by least squares over the rows' active frames."""
    stats = {}
    for beh, P, Y, i, _ in rows:
        sl = plan.trials[i].active_slice()
        b_act, p, y = beh[sl], P[sl], Y[sl]
        for b in np.unique(b_act):
            f = b_act == b
            s = stats.setdefault(b, np.zeros((5, P.shape[1])))
            s += [np.full(P.shape[1], f.sum()), p[f].sum(0), y[f].sum(0), (p[f] * y[f]).sum(0),
                  (p[f] ** 2).sum(0)]
    out = {}
    for b, (n, sp, sy, spy, spp) in stats.items():
        pm, ym = sp / n, sy / n
        var, cov = spp / n - pm ** 2, spy / n - pm * ym
        if mode == "scale":
            w = np.where(spp > 1e-12, spy / np.maximum(spp, 1e-12), 0.0)
        elif mode == "joint":
            J = len(var) // 3
            vj, cj = var.reshape(J, 3).sum(1), cov.reshape(J, 3).sum(1)
            w = np.repeat(np.where(vj > 1e-12, cj / np.maximum(vj, 1e-12), 0.0), 3)
        elif mode == "behaviour":
            w = np.full_like(var, cov.sum() / max(var.sum(), 1e-12))
        else:
            w = np.where(var > 1e-12, cov / np.maximum(var, 1e-12), 0.0)
        w = np.clip(w, 0.0, 1.0)
        out[b] = (w, np.zeros_like(w) if mode == "scale" else ym - w * pm)
    return out


def apply_calibration(cal, beh, P):
    """The answers P (T, D) with each frame's selected behaviour's (w, c) applied."""
    Q = P.copy()
    for b, (w, c) in cal.items():
        f = beh == b
        Q[f] = w * P[f] + c
    return Q


def rmse_cm(plan, rows, cal_of=None):
    """The pooled RMSE (cm per joint and frame, active frames, the answers mapped to the test
    people's metres as their fold maps them) of ``rows`` [(fold, answer row)]; ``cal_of(fold)``:
    the calibration applied to that fold's answers."""
    sq = n = 0.0
    for k, (beh, P, _, i, back) in rows:
        if cal_of is not None:
            P = apply_calibration(cal_of(k), beh, P)
        tr = plan.trials[i]
        sl = tr.active_slice()
        d = ((back(P)[sl] - tr.A[sl]) * 100.0).reshape(-1, 3)
        sq += float((d ** 2).sum())
        n += len(d)
    return float(np.sqrt(sq / n))


def run_set(set_name, shared, seed, methods, say):
    """{"mean": RMSE, "methods": {method: {"plain" | "inner/MODE" | "outer/MODE" |
    "oracle/MODE": RMSE cm}}} of one protocol set."""
    from interaction_learning import evaluation as ev
    from interaction_learning.features import DEFAULT_POSITION_OPTIONS, idle_joints
    from studies import strangers_protocol as sp
    trials, group_by = sp.load_set(set_name, shared, seed, say)
    cfg = ev.EvaluationConfig(features="positions", group_by=group_by,
                              feature_options={k: v for k, v in DEFAULT_POSITION_OPTIONS.items()
                                               if k != "recalibrate"},    # the plain answers
                              joint_names=sp.joint_names(trials))
    plan = ev._prepare(trials, list(methods) + ["mean"], cfg, lambda s: None)
    outer = {m: [] for m in list(methods) + ["mean"]}        # [(fold, row)]
    inner = {m: {} for m in methods}                          # {fold: calibration rows}
    for k, (fold, test, train) in enumerate(plan.splits):
        t0 = time.perf_counter()
        pl = ev._fold_views(plan, train)
        data = ev._training_data(pl, train)
        pl = dataclasses.replace(pl, hold=idle_joints(data[0], data[3],
                                                      DEFAULT_POSITION_OPTIONS["hold_idle_m"]))
        groups = list(dict.fromkeys(plan.trials[j].group for j in train))
        for m in list(methods) + ["mean"]:
            outer[m] += [(k, r) for r in answers_of(pl, m, data, test)]
            if m == "mean" or len(groups) < 2:
                continue
            rows = []
            for g in groups:       # leave one training group out: answers to unseen people
                keep = [j for j in train if plan.trials[j].group != g]
                held = [j for j in train if plan.trials[j].group == g]
                rows += answers_of(pl, m, ev._training_data(pl, keep), held)
            inner[m][k] = rows
        say(f"[recalibration] {set_name} fold {k + 1}/{len(plan.splits)} {fold} "
            f"({time.perf_counter() - t0:.0f} s)")
    res = {"mean": rmse_cm(plan, outer["mean"]), "methods": {}}
    folds = range(len(plan.splits))
    for m in methods:
        r = {"plain": rmse_cm(plan, outer[m])}
        for mode in MODES:
            allrows = [row for _, row in outer[m]]
            oracle = fit_calibration(allrows, plan, mode)
            others = {k: fit_calibration([row for j, row in outer[m] if j != k], plan, mode)
                      for k in folds}
            r[f"oracle/{mode}"] = rmse_cm(plan, outer[m], lambda k: oracle)
            r[f"outer/{mode}"] = rmse_cm(plan, outer[m], lambda k: others[k])
            if inner[m]:
                cal = {k: fit_calibration(inner[m][k], plan, mode) for k in folds}
                r[f"inner/{mode}"] = rmse_cm(plan, outer[m], lambda k: cal[k])
        res["methods"][m] = r
    return res


def table(name, res):
    """Markdown: one row per method, one column per calibration."""
    keys = ["plain"] + [f"{w}/{mode}" for w in ("inner", "outer", "oracle") for mode in MODES]
    keys = [k for k in keys if any(k in r for r in res["methods"].values())]
    lines = [f"**{name}** (RMSE cm; the mean posture {res['mean']:.2f})", "",
             "| method | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    for m, r in res["methods"].items():
        lines.append(f"| {m} | " + " | ".join(f"{r[k]:.2f}" if k in r else "-" for k in keys) + " |")
    return "\n".join(lines)


def main(argv=None):
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(prog="strangers_recalibration", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", default=os.path.join(here, "..", "..", "shared"),
                    help="the shared folder with mocap/ (default ../shared)")
    ap.add_argument("--sets", nargs="+", choices=("pairs", "swap"), default=["pairs", "swap"])
    ap.add_argument("--seed", type=int, default=0, help="the pseudo-pairs' sizes and noise")
    ap.add_argument("--methods", nargs="+", default=["pm_im", "hmm_ppca_im", "gmr"])
    args = ap.parse_args(argv)
    if not os.path.isdir(os.path.join(args.shared, "mocap")):
        print(f"strangers_recalibration: error: {args.shared}/mocap is absent", file=sys.stderr)
        return 2
    say = lambda s: print(s, flush=True)  # noqa: E731
    out = [table(f"{st}" + (f", seed {args.seed}" if st == "pairs" else ""),
                 run_set(st, args.shared, args.seed, args.methods, say)) for st in args.sets]
    print("\n" + "\n\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
