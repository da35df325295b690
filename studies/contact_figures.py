#!/usr/bin/env python3
"""Contact figures: reach rate, miss and whole-body RMSE of the models with and
without the contact-aware response, on the recordings with both people in one world frame:
the KTH handover (giver -> taker, RHand:RHand), the CMU handshake (18_01 -> 19_01,
RightHand:RightHand; both single recordings, cut into two halves as ``evaluate`` does) and the
synthetic high five and handover (interaction_learning.demonstrations, ``--trials`` each,
leave-one-trial-out, RightHand:RightHand), and ``meet`` (interaction_learning.synthetic.
contact_pairs: the partner stands 0.75-1.27 m away and the right hands meet half-way, 8 trials;
both people move the same in their own frames in every trial).

    python -m studies.contact_figures [--shared ../shared] [--datasets kth cmu high_five handover]
        [--methods pm_im hmm_ppca_im gmr promp] [--trials 6] [--json F]

Every data set at the default radius (0.10 m) and at a radius that the data reach (the marker
or joint of the two hands never comes within 10 cm in any of them: the closest real approach is
printed). Variants: ``plain`` (today's features), ``relative`` (partner-relative input) and
``contact`` (partner-relative input + ContactModel with the same radius; registered algorithms
only). Prints a markdown table.
"""
from interaction_ros import blas_threads  # noqa: F401  (pins BLAS threads before numpy)

import argparse
import json
import os
import sys
import time

RADII = {"kth": 0.45, "cmu": 0.45, "high_five": 0.30, "handover": 0.35, "meet": 0.05}
PAIRS = {"kth": ("RHand", "RHand"), "cmu": ("RightHand", "RightHand"),
         "high_five": ("RightHand", "RightHand"), "handover": ("RightHand", "RightHand"),
         "meet": ("right_hand", "right_hand")}
MEET_DISTANCES = (0.75, 0.9, 1.05, 1.2, 0.82, 0.97, 1.12, 1.27)


def load(name, shared, trials=6, seed=0):
    """Evaluation trials (with world) of one data set."""
    import numpy as np
    from interaction_learning.contact import recording_features, world_info
    from interaction_learning.evaluation import Trial, split_single_trials
    from interaction_learning.features import position_features
    if name in ("kth", "cmu"):
        from interaction_learning.importers import bvh_pair, kth
        if name == "kth":
            recs = kth.load(os.path.join(shared, "mocap", "kth_handover", "handover_sample"))
        else:
            cmu = os.path.join(shared, "mocap", "cmu")
            recs = bvh_pair.load_pair(os.path.join(cmu, "18_01.bvh"), os.path.join(cmu, "19_01.bvh"),
                                      "handshake", skip_frames=1)
        out = []
        for r in recs:
            A, B, w = recording_features(r)
            out.append(Trial(r.behavior, A, B, name, r.group, tuple(r.active), world=w))
        return split_single_trials(out, 2)
    if name == "meet":
        from interaction_learning.features import body_frame
        from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs
        out = []
        for k, (A, B) in enumerate(contact_pairs(MEET_DISTANCES, seed=seed)):
            fa, fb = body_frame(A[0], CONTACT_JOINTS, B[0]), body_frame(B[0], CONTACT_JOINTS, A[0])
            out.append(Trial("meet", fa.apply(A), fb.apply(B), f"meet{k}", f"meet{k}",
                             world=world_info(fa, A, B, CONTACT_JOINTS, CONTACT_JOINTS)))
        return out
    from interaction_learning import skeleton as sk
    from interaction_learning.demonstrations import generate_trial, world_positions
    rng = np.random.default_rng([seed, 20])
    out = []
    for k in range(trials):
        g = generate_trial(name, rng, rate=10.0)
        opp, dem = world_positions(g)
        A, fa = position_features(dem, sk.JOINTS, opp)
        B, _ = position_features(opp, sk.JOINTS, dem)
        start = min(int(round(g.onset * 10.0)), len(A) - 1)
        out.append(Trial(name, A, B, f"{name}{k}", f"{name}{k}", (start, len(A)),
                         world=world_info(fa, dem, opp, sk.JOINTS, sk.JOINTS)))
    return out


def closest(trials, pair):
    import numpy as np
    from interaction_learning.contact import resolve_pairs
    d = []
    for tr in trials:
        (j, k), = resolve_pairs([pair], tr.world)
        sl = tr.active_slice()
        d.append(np.linalg.norm(tr.world["A_world"][sl, j] - tr.world["B_world"][sl, k], axis=1).min())
    return float(min(d))


def main(argv=None):
    from interaction_learning.evaluation import evaluate
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    from studies.paths import SHARED
    ap.add_argument("--shared", default=SHARED)
    ap.add_argument("--datasets", nargs="+", default=list(RADII), choices=list(RADII))
    ap.add_argument("--methods", nargs="+", default=["pm_im", "hmm_ppca_im", "ppca_im", "gmr"])
    ap.add_argument("--variants", nargs="+", default=["plain", "relative", "contact"],
                    choices=["plain", "relative", "contact"])
    ap.add_argument("--trials", type=int, default=6, help="synthetic trials per data set")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    rows, out = [], {}
    for ds in args.datasets:
        t0 = time.perf_counter()
        trials = load(ds, args.shared, args.trials)
        pair = PAIRS[ds]
        near = closest(trials, pair)
        print(f"[contact] {ds}: {len(trials)} trials, {pair[0]}:{pair[1]} closest real approach "
              f"{100 * near:.1f} cm", flush=True)
        for radius in sorted({0.10, RADII[ds]}):
            for var in args.variants:
                res = evaluate(trials, args.methods, features="positions", contact=[pair],
                               reach_radius_m=radius, partner_relative=var == "relative",
                               contact_model={"contact_threshold_m": radius} if var == "contact" else None)
                for m, s in res["methods"].items():
                    c = s["contact"]
                    out.setdefault(ds, {}).setdefault(f"{radius:g}", {}).setdefault(var, {})[m] = {
                        "rmse_cm": s["rmse_cm"], "contact": c}
                    rows.append((ds, radius, var, m, s["rmse_cm"], c))
                print(f"[contact] {ds} r={radius:g} {var} ({time.perf_counter() - t0:.0f} s)",
                      flush=True)
    f = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
    print("\n| data | radius | variant | method | RMSE cm | contact frames | reach % | median miss cm "
          "| mean miss cm | onset lag s | never reached |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for ds, r, var, m, rmse, c in rows:
        print(f"| {ds} | {100 * r:.0f} cm | {var} | {m} | {f(rmse, '.1f')} | {c['frames']} | "
              f"{f(None if c['reach_rate'] is None else 100 * c['reach_rate'], '.0f')} | "
              f"{f(c['median_miss_cm'], '.1f')} | {f(c['mean_miss_cm'], '.1f')} | "
              f"{f(c['onset_lag_s'], '.2f')} | {c['never_reached']}/{c['episodes']} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
