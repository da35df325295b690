"""The development protocol for feature defaults: every feature option, every development set,
every method against every baseline and the mean posture, on identical splits.

    python -m studies.strangers_protocol [--shared ../shared] [--sets swap pairs kth cmu]
        [--configs metres rest+size rest_own ...] [--methods ...] [--cache DIR] [--markdown F]
        [--seed 0] [--set METHOD.PARAM=VALUE ...]

Development sets (all at the model rate, 10 Hz; both people in one world frame, so every
feature option applies to every set):

* ``swap``: NuiSI registered into one frame (importers.nuisi_register, own fits; the wave
  transferred), both role assignments, leave-one-assignment-out (two folds: the test's
  controlled person was never the controlled person in training). All ten NuiSI points.
* ``pairs``: the same recordings as five pseudo-pairs (repetition k -> pair k % 5, roles
  alternating) made to look like the judged captures (:func:`like_real_capture`): reduced to
  the eight upper-body points (spine_chest, head, shoulders, elbows, hands; no pelvis, no
  neck), each person scaled about their own floor point by a size of their own (0.8-1.2 x,
  different per pair and role), heights relative to a sensor (z minus a sensor height per
  pair), depth-camera size cues (the shoulders jitter by 1.5 cm a frame and narrow towards
  each other by up to 38 % when the person turns, more in the active part), and a lead-in in
  the first second (the person still settling: a drift of up to 8 cm decaying to 0, tracker
  noise of 3 cm decaying over the first 0.5 s). Leave-one-pair-out, five folds.
* ``kth`` (the handover, giver -> taker): one recording, cut into two halves
  (evaluation.split_single_trials), leave-one-half-out. The second half starts mid-handover
  (active from its first frame): its rest is refused (features.measure_rest) and it gets the
  still training people's mean rest.
* ``cmu`` (walk, shake hands, walk back): the one recording with both role assignments
  (subject 18 -> 19 and 19 -> 18), leave-one-assignment-out: trained on one person's
  response, tested on the other's. Each trial starts at the recording's start.

Feature configurations (:data:`CONFIGS`, features.FeatureTransform options). Results are cached
per (set, configuration) as JSON under ``--cache`` (default /tmp/strangers_protocol), so a rerun
only computes what is missing; ``--report`` prints the tables from the cache alone. Prints
progress, the RMSE table per set (cells: RMSE cm, recognition for the project's models), the
rule's verdict per option (a default is kept only where it is no worse on any set), and for the
chosen configuration the gain over the mean posture per interaction and per joint.
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (pins BLAS threads before numpy)

import argparse
import json
import os
import sys
import time

METHODS = ["pm_im", "hmm_ppca_im", "gmr", "ridge", "nn", "mean"]
MODELS = ("pm_im", "hmm_ppca_im", "ppca_im", "promp")
BASELINES = ("gmr", "ridge", "nn", "promp")
CONFIGS = {
    "metres": {},
    "rest+size": {"rest_relative": True, "size_normalised": True},
    "rest": {"rest_relative": True},
    "rest_own": {"rest_own": True},
    "rest_own+size": {"rest_own": True, "size_normalised": True},
    "mine": {"partner_in_my_frame": True},
    "rest_own+mine": {"rest_own": True, "partner_in_my_frame": True},
    "rest_own+size+mine": {"rest_own": True, "size_normalised": True, "partner_in_my_frame": True},
    "rest_partner": {"rest_partner": True},
    "rest+size+mine": {"rest_relative": True, "size_normalised": True, "partner_in_my_frame": True},
}
SETS = ("swap", "pairs", "kth", "cmu")
POINTS = {"spine_chest": "torso", "head": "head", "right_shoulder": "right_shoulder",
          "left_shoulder": "left_shoulder", "right_elbow": "right_elbow",
          "left_elbow": "left_elbow", "right_hand": "right_hand", "left_hand": "left_hand"}
PAIR_ROLES = ("partner=1", "partner=2", "partner=1", "partner=2", "partner=1")


def _rng(seed, *key):
    import numpy as np
    return np.random.default_rng([seed, *key])


CAPTURE_PARTS = ("sizes", "shoulders", "lead_in", "sensor")
# not in the default set: "stance", each controlled person standing where their scaled reach
# meets the partner's (see load_set); "sizes_meet", the sizes scaled about the point where the
# two right hands are closest in the recording, so the scaled people still meet there
CAPTURE_CHOICES = CAPTURE_PARTS + ("stance", "sizes_meet")


def like_real_capture(P, names, scale, sensor_height, active, rng, rate=10.0,
                      parts=CAPTURE_PARTS, centre=None):
    """One person's world positions (T, J, 3) -> the same motion as a depth camera of the judged
    recordings would give it (see the module docstring): the eight points, scaled about the
    floor point under their first frame's centroid, z relative to the sensor, shoulders that
    jitter and narrow, a lead-in drift and noise in the first frames."""
    import numpy as np
    idx = [list(names).index(POINTS[k]) for k in POINTS]
    P = np.asarray(P, dtype=np.float64)[:, idx].copy()
    T = len(P)
    c = P[0].mean(axis=0)
    c[2] = 0.0
    if "sizes_meet" in parts and centre is not None:
        P = centre + scale * (P - centre)
    elif "sizes" in parts:
        P = c + scale * (P - c)
    # shoulders narrowing towards each other when the person turns: a smooth random turn,
    # larger inside the active part
    k = np.arange(T)
    turn = np.clip(0.5 + 0.5 * np.sin(2 * np.pi * (k / (rate * rng.uniform(2.0, 5.0)))
                                       + rng.uniform(0, 2 * np.pi)), 0, 1)
    inside = np.zeros(T)
    inside[slice(*active)] = 1.0
    narrow = 0.38 * turn * (0.3 + 0.7 * inside)
    names8 = list(POINTS)
    ls, rs = names8.index("left_shoulder"), names8.index("right_shoulder")
    mid = 0.5 * (P[:, ls] + P[:, rs])
    jitter = rng.normal(0.0, 0.015, (2, T, 3))
    if "shoulders" in parts:
        for s, j in zip((ls, rs), jitter):
            P[:, s] = mid + (1.0 - narrow)[:, None] * (P[:, s] - mid) + j
    # lead-in: still settling (a drift decaying over the first second) and tracker noise
    lead = np.clip(1.0 - k / rate, 0, 1)[:, None, None]
    drift = rng.uniform(-0.08, 0.08, 3) * np.array([1.0, 1.0, 0.3])
    noise = np.clip(1.0 - k / (0.5 * rate), 0, 1)[:, None, None] * rng.normal(0.0, 0.03, P.shape)
    if "lead_in" in parts:
        P += lead * drift + noise
    if "sensor" in parts:
        P[:, :, 2] -= sensor_height
    return P, names8


def _eval_trial(rec, name, group):
    from interaction_learning.contact import recording_features
    from interaction_learning.evaluation import Trial
    A, B, w = recording_features(rec)
    return Trial(rec.behavior, A, B, name, group, tuple(rec.active), world=w)


CONTACT_BEHAVIOURS = ("fistbump", "handshake", "highfive", "rocket")


def _meeting_point(t):
    """The midpoint (3,) of the two right hands where they are closest in the active part."""
    import numpy as np
    sl = slice(*t.active)
    a = t.partner[sl, list(t.partner_joints).index("right_hand")]
    b = t.controlled[sl, list(t.controlled_joints).index("right_hand")]
    f = int(np.argmin(np.linalg.norm(a - b, axis=1)))
    return 0.5 * (a[f] + b[f])


def _stance(t, P, C, names):
    """The horizontal shift (3,) that puts the controlled person where their right hand meets
    the partner's at the recording's closest approach (inside the active part) as it did before
    the capture effects: people of other sizes stand closer or further to meet."""
    import numpy as np
    sl = slice(*t.active)
    i, j = list(t.partner_joints).index("right_hand"), list(names).index("right_hand")
    gap0 = t.partner[sl, i] - t.controlled[sl, list(t.controlled_joints).index("right_hand")]
    f = int(np.argmin(np.linalg.norm(gap0, axis=1)))
    d = (P[sl][f, j] - C[sl][f, j]) - gap0[f]
    d[2] = 0.0
    return d


def load_set(name, shared, seed=0, say=print, capture=CAPTURE_PARTS, recordings=None):
    """[evaluation.Trial with world], group_by of one development set; ``capture``: the parts
    of :func:`like_real_capture` the pseudo-pairs get; ``recordings``: a list that gets the
    swap and pairs sets' (PairRecording, trial name) (what ``--export`` writes)."""
    import dataclasses
    import re
    root = os.path.join(shared, "mocap")
    if name in ("kth", "cmu"):
        from interaction_learning.evaluation import split_single_trials
        from interaction_learning.importers import bvh_pair, kth
        if name == "kth":
            recs = kth.load(os.path.join(root, "kth_handover", "handover_sample"))
            return split_single_trials([_eval_trial(r, name, r.group) for r in recs], 2), None
        out = []
        for a, b in (("18", "19"), ("19", "18")):     # both role assignments: a new person
            rec, = bvh_pair.load_pair(os.path.join(root, "cmu", f"{a}_01.bvh"),
                                      os.path.join(root, "cmu", f"{b}_01.bvh"), "handshake",
                                      skip_frames=1)
            out.append(_eval_trial(rec, f"cmu{a}->{b}", f"partner={a}"))
        return out, "group"
    from interaction_learning.importers import nuisi_register as nr
    trials, _ = nr.swap_trials(os.path.join(root, "nuisi"), nr.INTERACTIONS + ("wave1",))
    if name == "swap":
        if recordings is not None:
            recordings += [(t, f"{t.source['repetition_group']}@{t.group}") for t in trials]
        return [_eval_trial(t, f"{t.source['repetition_group']}@{t.group}", t.group)
                for t in trials], "group"
    out = []
    pairs = {}
    for t in trials:
        rep = t.source["repetition_group"]
        k = int(re.findall(r"(\d+)$", rep)[-1]) % 5
        if t.group != PAIR_ROLES[k]:
            continue
        r = _rng(seed, k)
        if k not in pairs:        # per pair: the two people's sizes and the sensor height
            pairs[k] = (r.uniform(0.8, 1.2), r.uniform(0.8, 1.2), r.uniform(0.8, 1.3))
        sp, sc, h = pairs[k]
        rr = _rng(seed, k, len(out))
        centre = _meeting_point(t) if "sizes_meet" in capture else None
        P, names = like_real_capture(t.partner, t.partner_joints, sp, h, t.active, rr,
                                     parts=capture, centre=centre)
        C, _ = like_real_capture(t.controlled, t.controlled_joints, sc, h, t.active, rr,
                                 parts=capture, centre=centre)
        if "stance" in capture and t.behavior in CONTACT_BEHAVIOURS:
            C = C + _stance(t, P, C, names)
        rec = dataclasses.replace(t, partner=P, controlled=C, partner_joints=names,
                                  controlled_joints=names, group=f"pair{k}")
        out.append(_eval_trial(rec, f"{rep}@pair{k}", f"pair{k}"))
        if recordings is not None:
            recordings.append((rec, f"{rep}@pair{k}"))
    say("[protocol] pairs: " + ", ".join(f"pair{k} sizes {sp:.2f} / {sc:.2f} (partner / "
                                         f"controlled), sensor {h:.2f} m"
                                         for k, (sp, sc, h) in sorted(pairs.items())))
    return out, "group"


def joint_names(trials):
    w = trials[0].world
    return (list(w["A_joints"]), list(w["B_joints"]))


CONTACT_PAIR = ("right_hand", "right_hand")
# the right hands under each set's own joint names (KTH's and CMU's skeletons keep theirs)
CONTACT_PAIRS = {"kth": ("RHand", "RHand"), "cmu": ("RightHand", "RightHand")}


def config_options(config) -> dict:
    """The feature options of a configuration name: a CONFIGS key, then optionally @holdM (idle
    joints held, hold_idle_m M) and @recal (the answers recalibrated, recalibrate)."""
    name, *suffixes = config.split("@")
    options = dict(CONFIGS[name])
    for suffix in suffixes:
        if suffix.startswith("hold"):
            options["hold_idle_m"] = float(suffix[len("hold"):])
        elif suffix == "recal":
            options["recalibrate"] = True
        else:
            raise ValueError(f"configuration {config!r}: unknown suffix @{suffix} (@holdM, @recal)")
    return options


def run_one(set_name, trials, group_by, config, methods, say, contact=False, window=10,
            params=None):
    """evaluation.evaluate of one set and configuration; ``contact``: with the contact model
    (``--contact right_hand:right_hand --contact-adapt``), reach figures in each summary;
    ``params`` {method: {hyper-parameter: value}} (``--set``)."""
    from interaction_learning.evaluation import evaluate
    t0 = time.perf_counter()
    extra = ({"contact": [CONTACT_PAIRS.get(set_name, CONTACT_PAIR)], "contact_model": {}}
             if contact else {})
    options = config_options(config)
    res = evaluate(trials, methods, features="positions", group_by=group_by, window=window,
                   feature_options=options, joint_names=joint_names(trials), params=params,
                   progress=lambda s: say(f"  {set_name}/{config} {s}"), **extra)
    res["joints"] = joint_names(trials)[0]
    res["wall_s"] = time.perf_counter() - t0
    return res


def cell(s):
    if s is None or s.get("rmse_cm") is None:
        return "-"
    c = f"{s['rmse_cm']:.2f}"
    if s.get("recognition") is not None:
        c += f" / {100 * s['recognition']:.0f} %"
    return c


def tables(results, sets, configs, methods):
    """Markdown: per set a configuration x method table; then the rule's verdict."""
    lines = []
    for st in sets:
        lines += [f"**{st}** (RMSE cm / recognition; best project model / best baseline, / mean)",
                  "", "| features | " + " | ".join(methods) + " | best model / best baseline | "
                  "best model / mean |", "|---|" + "---|" * (len(methods) + 2)]
        for cf in configs:
            r = results.get((st, cf))
            if r is None:
                continue
            ms = r["methods"]
            row = [cell(ms.get(m)) for m in methods]
            rm = {m: ms[m]["rmse_cm"] for m in methods if m in ms and ms[m]["rmse_cm"] is not None}
            model = min((v for m, v in rm.items() if m in MODELS), default=None)
            base = min((v for m, v in rm.items() if m in BASELINES), default=None)
            mean = rm.get("mean")
            ratio = lambda a, b: f"{a / b:.2f}" if a and b else "-"  # noqa: E731
            lines.append(f"| {cf} | " + " | ".join(row) + f" | {ratio(model, base)} | "
                         f"{ratio(model, mean)} |")
        lines.append("")
    return "\n".join(lines)


def contact_table(results, sets, configs, methods):
    """Markdown: per set and configuration, each method's reach (% of the contact frames where
    the answer's right hand is within 10 cm of the partner's) / median miss cm / RMSE."""
    lines = []
    for st in sets:
        keys = None
        for cf in configs:
            r = results.get((st, cf))
            if r is None:
                continue
            if keys is None:
                keys = [k for k in r["methods"] if k.split("/")[0] in methods]
                lines += [f"**{st}, contact** (reach / median miss cm / RMSE cm)", "",
                          "| features | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
            row = []
            for k in keys:
                s = r["methods"].get(k, {})
                c = s.get("contact") or {}
                row.append("-" if not c.get("frames") else
                           f"{100 * c['reach_rate']:.0f} % / {c['median_miss_cm']:.1f} / "
                           f"{s['rmse_cm']:.1f}")
            lines.append(f"| {cf} | " + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines)


# Each option's marginal effect: (label, configuration with it, the same without it).
OPTION_TESTS = (
    ("the defaults (rest_own + size + idle joints held at 10 cm), vs body-frame metres",
     "rest_own+size@hold0.1", "metres"),
    ("hold idle joints (10 cm), on rest_own + size", "rest_own+size@hold0.1", "rest_own+size"),
    ("rest_own + size, vs body-frame metres", "rest_own+size", "metres"),
    ("the defaults (rest_own + size), vs the old ones (rest + size)", "rest_own+size", "rest+size"),
    ("rest_own (vs body-frame metres)", "rest_own", "metres"),
    ("rest_partner, on rest_own", "rest", "rest_own"),
    ("rest_partner, on rest_own + size", "rest+size", "rest_own+size"),
    ("size_normalised, on rest_own", "rest_own+size", "rest_own"),
    ("size_normalised, on rest (both)", "rest+size", "rest"),
    ("partner_in_my_frame, on metres", "mine", "metres"),
    ("partner_in_my_frame, on rest_own + size", "rest_own+size+mine", "rest_own+size"),
    ("hold idle joints (6 cm), on rest_own + size", "rest_own+size@hold0.06", "rest_own+size"),
)
# RMSE differences within this many cm count as "no worse": the spread between two seeds of
# the pseudo-pairs is larger (doc/new_partners.md)
NO_WORSE_CM = 0.15


def verdict(results, sets, methods, tol=NO_WORSE_CM):
    """The rule 'a default is kept only where it is no worse on any set': for each option
    (:data:`OPTION_TESTS`), per set the methods it makes worse by more than ``tol`` cm, and
    the mean change over every set and method."""
    lines = [f"| option | worse by more than {tol} cm on (set: method +cm) | better on | "
             "mean change, cm | kept? |", "|---|---|---|---|---|"]
    for label, on, off in OPTION_TESTS:
        worse, better, deltas = [], [], []
        for st in sets:
            a, b = results.get((st, on)), results.get((st, off))
            if a is None or b is None:
                continue
            bad, good = [], 0
            for m in methods:
                x = a["methods"].get(m, {}).get("rmse_cm")
                y = b["methods"].get(m, {}).get("rmse_cm")
                if x is None or y is None:
                    continue
                deltas.append(x - y)
                if x > y + tol:
                    bad.append(f"{m} +{x - y:.2f}")
                good += x < y - tol
            if bad:
                worse.append(f"{st}: " + ", ".join(bad))
            if good:
                better.append(f"{st} ({good})")
        if not deltas:
            continue
        lines.append(f"| {label} | " + ("; ".join(worse) or "**none**") + " | "
                     + (", ".join(better) or "-") + f" | {sum(deltas) / len(deltas):+.2f} | "
                     + ("yes" if not worse else "no") + " |")
    return "\n".join(lines)


def gains(res, methods):
    """Per interaction and per joint: each method's RMSE minus the mean posture's (cm; negative
    = a gain over the mean posture)."""
    behs = res["behaviors"]
    mean_b = res["per_behavior"]["mean"]
    lines = ["| method | all | " + " | ".join(behs) + " |", "|---|" + "---|" * (len(behs) + 1)]
    for m in methods:
        if m == "mean" or m not in res["methods"]:
            continue
        row = [res["methods"][m]["rmse_cm"] - res["methods"]["mean"]["rmse_cm"]]
        row += [res["per_behavior"][m][b]["rmse_cm"] - mean_b[b]["rmse_cm"] for b in behs]
        lines.append(f"| {m} | " + " | ".join(f"{v:+.1f}" for v in row) + " |")
    joints = res["joints"]
    lines += ["", "| method | " + " | ".join(joints) + " |", "|---|" + "---|" * len(joints)]
    mj = res["methods"]["mean"]["joint_rmse_cm"]
    lines.append("| mean (RMSE) | " + " | ".join(f"{v:.1f}" for v in mj) + " |")
    for m in methods:
        if m == "mean" or m not in res["methods"] or "joint_rmse_cm" not in res["methods"][m]:
            continue
        lines.append(f"| {m} | " + " | ".join(f"{a - b:+.1f}" for a, b in
                                               zip(res["methods"][m]["joint_rmse_cm"], mj)) + " |")
    return "\n".join(lines)


def export_sets(args, say) -> int:
    """``--export DIR``: each swap / pairs set as interchange files (one per trial, its group and
    active part kept), e.g. to run the judged path on them: ``import_skeletons DIR/pairs/*.npz
    --format npz --out bags; evaluate bags --features positions --group-by group``."""
    from interaction_learning.importers import interchange
    for st in args.sets:
        if st not in ("swap", "pairs"):
            say(f"[protocol] --export: {st} skipped (its recordings are the shared data's own files)")
            continue
        recs = []
        load_set(st, args.shared, args.seed, say,
                 CAPTURE_PARTS if args.capture is None else args.capture, recordings=recs)
        folder = os.path.join(args.export, st)
        os.makedirs(folder, exist_ok=True)
        for rec, name in recs:
            interchange.save(os.path.join(folder, name.replace("@", "_") + ".npz"), rec)
        say(f"[protocol] {st}: {len(recs)} recordings written to {folder}")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m studies.strangers_protocol", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--shared", default=os.path.join(here, "..", "..", "shared"),
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--sets", nargs="+", choices=SETS, default=list(SETS))
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS),
                    help="feature configurations (CONFIGS), each optionally with @holdM: the "
                         "project's models answer 0 displacement for the joints a behaviour "
                         "moves less than M m RMS (features hold_idle_m), e.g. rest_own+size@hold0.1, "
                         "and @recal: the project's models' answers recalibrated on cross-fitted "
                         "answers (features recalibrate), e.g. rest_own+size@hold0.1@recal")
    ap.add_argument("--methods", nargs="+", default=METHODS)
    ap.add_argument("--cache", default="/tmp/strangers_protocol",
                    help="folder of the cached results (one JSON per set and configuration)")
    ap.add_argument("--report", action="store_true", help="only print the tables from the cache")
    ap.add_argument("--gains", default=None, metavar="CONFIG",
                    help="the configuration whose gains over the mean posture are shown "
                         "(default: the first of --configs)")
    ap.add_argument("--markdown", metavar="FILE", help="also write the tables here")
    ap.add_argument("--seed", type=int, default=0, help="the pseudo-pairs' sizes and noise")
    ap.add_argument("--capture", nargs="*", choices=CAPTURE_CHOICES, default=None,
                    help="the pseudo-pairs' capture effects (default: " + ", ".join(CAPTURE_PARTS)
                         + "; none given: the registered recordings reduced to the eight points; "
                         "stance: with sizes, each controlled person moved horizontally so that the "
                         "right hands meet at the recording's closest approach as before scaling; "
                         "sizes_meet: the sizes scaled about that meeting point instead of each "
                         "person's floor point)")
    ap.add_argument("--window", type=int, default=10,
                    help="the behaviour selection's evidence window, frames (default 10, the "
                         "library's)")
    ap.add_argument("--contact", action="store_true",
                    help="with the contact model (right hand to the partner's right hand, the "
                         "judged --contact-adapt): the reach table instead of the RMSE one")
    ap.add_argument("--set", dest="settings", action="append", default=[],
                    metavar="METHOD.PARAM=VALUE",
                    help="a method's hyper-parameter (repeatable), e.g. pm_im.topology=left_right; "
                         "the cache files name the settings")
    ap.add_argument("--export", metavar="DIR",
                    help="write the swap / pairs sets' recordings as interchange .npz files under "
                         "DIR/SET (what import_skeletons --format npz reads: the judged path) and stop")
    args = ap.parse_args(argv)
    from studies.paths import print_report
    if args.export:
        return export_sets(args, lambda s: print(s, flush=True))
    from interaction_learning.cli.evaluate import _parse_sets      # evaluate's own --set
    try:
        params = _parse_sets(args.settings, args.methods)
    except ValueError as exc:
        print(f"strangers_protocol: error: {exc}", file=sys.stderr)
        return 2
    say = lambda s: print(s, flush=True)  # noqa: E731
    if not os.path.isdir(os.path.join(args.shared, "mocap")):
        print(f"strangers_protocol: error: {args.shared}/mocap is absent", file=sys.stderr)
        return 2
    os.makedirs(args.cache, exist_ok=True)
    results = {}
    for st in args.sets:
        trials = None
        for cf in args.configs:
            cap = "" if args.capture is None else "-cap_" + ("_".join(args.capture) or "none")
            win = "" if args.window == 10 else f"-w{args.window}"
            win += "".join(f"-{s}" for s in sorted(args.settings))
            path = os.path.join(args.cache, f"{st}-{cf}-s{args.seed}{cap}{win}"
                                            f"{'-contact' if args.contact else ''}.json")
            if os.path.exists(path):
                with open(path) as f:
                    res = json.load(f)
                if all(m in res["methods"] for m in args.methods):
                    results[(st, cf)] = res
                    continue
            if args.report:
                continue
            if trials is None:
                t0 = time.perf_counter()
                trials, group_by = load_set(st, args.shared, args.seed, say,
                                            CAPTURE_PARTS if args.capture is None else args.capture)
                say(f"[protocol] {st}: {len(trials)} trials in {time.perf_counter() - t0:.0f} s")
            say(f"[protocol] {st} / {cf} {config_options(cf)}")
            res = run_one(st, trials, group_by, cf, args.methods, say, args.contact, args.window,
                          params)
            with open(path, "w") as f:
                json.dump(res, f, default=str)
            results[(st, cf)] = res
            say(f"[protocol] {st} / {cf}: " + ", ".join(
                f"{m} {cell(res['methods'].get(m))}" for m in args.methods) +
                f" ({res['wall_s']:.0f} s)")
    if args.contact:
        print_report(contact_table(results, args.sets, args.configs, args.methods), args.markdown)
        return 0
    out = [tables(results, args.sets, args.configs, args.methods), "",
           verdict(results, args.sets, args.methods)]
    g = args.gains or args.configs[0]
    for st in args.sets:
        if (st, g) in results and "mean" in results[(st, g)]["methods"]:
            out += ["", f"**{st}, {g}: RMSE minus the mean posture's, cm (per interaction, then "
                        f"per joint)**", "", gains(results[(st, g)], args.methods)]
    print_report("\n".join(out), args.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
