#!/usr/bin/env python3
"""Why the RMSE target on NuiSI is out of reach: a figure and its numbers.

    python -m studies.evaluate_real --split rep5 --no-rest-relative --no-size-normalised --json nuisi.json
    python -m studies.plot_real_errors --json nuisi.json --out doc/nuisi_real_errors.png

Reads evaluate_real's JSON (per-joint RMSE of every method, ``joint_rmse_cm``) and the NuiSI
recordings themselves (``--shared``), prints the figures and draws three panels:

(a) per-joint RMSE of every method, the follower's free (non-interacting) arm shaded;
(b) per method the total RMSE and the RMSE it would have if every joint outside the free arm
    were perfect (the free arm's share alone), against the target (``--target`` x the best
    baseline). Two lower bounds on any method's total RMSE: the best free-arm error any method
    reached, and a *phase oracle*: each free-arm joint predicted by the mean of the other
    repetitions of the same interaction at the same normalised time of the active part (it is
    told the interaction and the exact phase, which no online method knows, and still does
    not know whether this repetition's free hand rises);
(c) the peak height of the follower's and the partner's left hand in every repetition: the
    follower raises the free hand in runs of repetitions (a habit that changes over a
    session), which the partner's movement does not announce.

Total RMSE is the root of the mean over joints of the squared per-joint RMSE, so a joint set's
floor is ``sqrt(sum_{j in set} rmse_j^2 / J)``.
"""
from interaction_ros import blas_threads  # noqa: F401  (pins BLAS threads before numpy)

import argparse
import json
import os
import sys

import numpy as np

FREE_ARM = ("left_shoulder", "left_elbow", "left_hand")


def floor_rmse(joint_rmse, idx) -> float:
    """Total RMSE if the joints outside ``idx`` were perfect: sqrt(sum_idx rmse_j^2 / J)."""
    r = np.asarray(joint_rmse, dtype=np.float64)
    return float(np.sqrt(np.sum(r[list(idx)] ** 2) / r.size))


def phase_oracle(segments_by_behaviour):
    """Per-joint RMSE (cm) of the phase oracle: each repetition's active part (T, J, 3) m is
    predicted by the mean of the *other* repetitions of the same behaviour, each read (linear
    interpolation) at the same normalised times. ``segments_by_behaviour``:
    {behaviour: [(T, J, 3), ...]}."""
    def at(x, ts):                              # (T, J, 3) read at normalised times ts
        flat = x.reshape(len(x), -1)
        src = np.linspace(0.0, 1.0, len(x))
        return np.stack([np.interp(ts, src, flat[:, k]) for k in range(flat.shape[1])], axis=1)
    sq, n = None, 0
    for segs in segments_by_behaviour.values():
        if len(segs) < 2:
            continue
        for i, s in enumerate(segs):
            ts = np.linspace(0.0, 1.0, len(s))
            pred = np.mean([at(o, ts) for j, o in enumerate(segs) if j != i], axis=0)
            d2 = np.sum(((pred.reshape(s.shape) - s) * 100.0) ** 2, axis=2).sum(axis=0)  # (J,)
            sq = d2 if sq is None else sq + d2
            n += len(s)
    if sq is None:
        raise ValueError("the phase oracle needs a behaviour with at least two repetitions")
    return np.sqrt(sq / n)


def load_nuisi(shared):
    from interaction_learning.importers import nuisi
    return nuisi.load_all(os.path.join(shared, "mocap", "nuisi"))


def analyse(res, trials, free=FREE_ARM, target=0.85):
    """The figures of the plot: dict with joints, methods, per-joint RMSE, floors, bounds."""
    joints = list(res.get("joints") or trials[0].controlled_joints)
    missing = [j for j in free if j not in joints]
    if missing:
        raise ValueError(f"free-arm joints {missing} are not among {joints}")
    idx = [joints.index(j) for j in free]
    methods = [m for m, v in res["methods"].items() if v.get("joint_rmse_cm")]
    if not methods:
        raise ValueError("the JSON has no per-joint RMSE (joint_rmse_cm): re-run evaluate_real.py")
    jr = {m: np.asarray(res["methods"][m]["joint_rmse_cm"]) for m in methods}
    total = {m: float(res["methods"][m]["rmse_cm"]) for m in methods}
    from interaction_learning.baselines import BASELINES
    base = [m for m in methods if m in BASELINES]
    best_base = min(base, key=total.get) if base else None
    segs = {}
    for t in trials:
        s, e = t.active
        A, _ = t.features()
        segs.setdefault(t.behavior, []).append(A[s:e].reshape(e - s, -1, 3))
    oracle = phase_oracle(segs)
    best_free = np.min(np.stack([jr[m][idx] for m in methods]), axis=0)
    J = len(joints)
    return {"joints": joints, "free": list(free), "free_idx": idx, "methods": methods,
            "joint_rmse": jr, "total": total, "best_baseline": best_base,
            "target_cm": target * total[best_base] if best_base else None,
            "floor": {m: floor_rmse(jr[m], idx) for m in methods},
            "bound_best_free_cm": float(np.sqrt(np.sum(best_free ** 2) / J)),
            "oracle_joint_rmse": oracle, "oracle_total_cm": float(np.sqrt(np.mean(oracle ** 2))),
            "bound_oracle_cm": floor_rmse(oracle, idx)}


def left_hand_peaks(trials):
    """Per trial (behaviour, repetition label, follower's and partner's left-hand peak height
    in the active part, cm, body frame)."""
    out = []
    for t in trials:
        s, e = t.active
        A, B = t.features()
        ia = list(t.controlled_joints).index("left_hand")
        ib = list(t.partner_joints).index("left_hand")
        out.append((t.behavior, t.group, 100 * A[s:e, 3 * ia + 2].max(),
                    100 * B[s:e, 3 * ib + 2].max()))
    return out


def draw(an, peaks, out, dpi=72):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    methods, joints = an["methods"], an["joints"]
    fig = plt.figure(figsize=(13, 9.5))
    gs = fig.add_gridspec(2, 2, height_ratios=[1, 1], width_ratios=[1.25, 1])
    ax = fig.add_subplot(gs[0, :])
    w = 0.8 / (len(methods) + 1)
    x = np.arange(len(joints))
    for k, m in enumerate(methods):
        ax.bar(x + k * w, an["joint_rmse"][m], w, label=m)
    ax.bar(x + len(methods) * w, an["oracle_joint_rmse"], w, label="phase oracle",
           color="w", edgecolor="k", hatch="///")
    for i in an["free_idx"]:
        ax.axvspan(i - 0.1, i + 0.9, color="0.9", zorder=-1)
    ax.set_xticks(x + 0.4 - w / 2)
    ax.set_xticklabels(joints, rotation=20)
    ax.set_ylabel("RMSE per joint [cm]")
    ax.set_title("(a) follower's joints; shaded: the free (non-interacting) arm")
    ax.legend(ncol=5, fontsize=8)

    ax = fig.add_subplot(gs[1, 0])
    order = sorted(methods, key=an["total"].get)
    y = np.arange(len(order))
    ax.barh(y, [an["total"][m] for m in order], color="C0", label="total RMSE")
    ax.barh(y, [an["floor"][m] for m in order], color="C3",
            label="its free arm alone (others perfect)")
    if an["target_cm"]:
        ax.axvline(an["target_cm"], color="g", lw=2,
                   label=f"target {an['target_cm']:.1f} cm (0.85 x {an['best_baseline']})")
    ax.axvline(an["bound_best_free_cm"], color="C3", ls="--",
               label=f"bound: best free arm of any method {an['bound_best_free_cm']:.1f} cm")
    ax.axvline(an["bound_oracle_cm"], color="k", ls=":",
               label=f"bound: phase oracle's free arm {an['bound_oracle_cm']:.1f} cm")
    ax.set_yticks(y)
    ax.set_yticklabels(order)
    ax.set_xlabel("RMSE over all joints [cm]")
    ax.set_title("(b) total RMSE and its free arm's share alone")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)

    ax = fig.add_subplot(gs[1, 1])
    behs = sorted({p[0] for p in peaks})
    for k, b in enumerate(behs):
        rows = [p for p in peaks if p[0] == b]
        r = np.arange(len(rows))
        ax.plot(r, [p[2] for p in rows], "o-", color=f"C{k}", ms=4, label=f"{b} follower")
        ax.plot(r, [p[3] for p in rows], "x:", color=f"C{k}", ms=4, alpha=0.6)
    ax.set_xlabel("repetition (recording order)")
    ax.set_ylabel("left hand peak height [cm] (o follower, x partner)")
    ax.set_title("(c) the follower's left hand rises in runs of repetitions\n"
                 "(free in fistbump, handshake, highfive; both hands in rocket)", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    from studies.paths import SHARED
    ap.add_argument("--json", required=True, help="evaluate_real.py --json output")
    ap.add_argument("--shared", default=SHARED,
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--out", default="real_errors.png", help="PNG to write")
    ap.add_argument("--free-arm", default=",".join(FREE_ARM),
                    help="the follower's non-interacting joints (comma-separated)")
    ap.add_argument("--target", type=float, default=0.85,
                    help="target as a fraction of the best baseline's RMSE")
    ap.add_argument("--dpi", type=int, default=72)
    args = ap.parse_args(argv)
    try:
        with open(args.json) as f:
            res = json.load(f)
        trials = load_nuisi(args.shared)
        an = analyse(res, trials, tuple(args.free_arm.split(",")), args.target)
    except (OSError, ValueError, KeyError) as exc:
        print(f"plot_real_errors: error: {exc}", file=sys.stderr)
        return 2
    J = len(an["joints"])
    print("per-joint RMSE [cm]: " + " ".join(f"{j}" for j in an["joints"]))
    for m in an["methods"]:
        print(f"  {m:12s} " + " ".join(f"{v:5.1f}" for v in an["joint_rmse"][m])
              + f"   total {an['total'][m]:5.2f}  free arm alone {an['floor'][m]:5.2f}"
              + f"  free-arm share of squared error {100 * an['floor'][m] ** 2 / an['total'][m] ** 2:.0f} %")
    print(f"  {'phase oracle':12s} " + " ".join(f"{v:5.1f}" for v in an["oracle_joint_rmse"])
          + f"   total {an['oracle_total_cm']:5.2f}")
    if an["target_cm"]:
        print(f"target: 0.85 x {an['best_baseline']} {an['total'][an['best_baseline']]:.2f} = "
              f"{an['target_cm']:.2f} cm")
    print(f"lower bounds on the total RMSE ({J} joints): best free arm of any method "
          f"{an['bound_best_free_cm']:.2f} cm; phase oracle's free arm {an['bound_oracle_cm']:.2f} cm")
    if an["target_cm"]:
        rest = [j for j in range(J) if j not in an["free_idx"]]
        allowance = np.sqrt(max(an["target_cm"] ** 2 - an["bound_best_free_cm"] ** 2, 0.0))
        print(f"with the best free arm, the target leaves the other {len(rest)} joints "
              f"{allowance:.2f} cm (their share sqrt(sum rmse_j^2 / {J})); they take: "
              + ", ".join(f"{m} {floor_rmse(an['joint_rmse'][m], rest):.2f}" for m in an["methods"])
              + f", phase oracle {floor_rmse(an['oracle_joint_rmse'], rest):.2f} cm")
    draw(an, left_hand_peaks(trials), args.out, args.dpi)
    print(f"wrote {args.out} ({os.path.getsize(args.out) // 1024} KB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
