"""Recognising look-alike interactions across people (the fist bumps) from evidence that differs
between them, reported beside the paper's eq. 4 selection.

    python -m studies.strangers_lookalikes [--shared ../shared] [--sets pairs swap]
        [--window 10] [--hysteresis 2] [--l2 1.0] [--cache /tmp/strangers_protocol] [--product]

Eq. 4 (the library's selection) picks the behaviour whose model best explains the partner's
recent frames; across people it confuses interactions that start alike (NuiSI: the fist bump
with the high five and the rocket fist bump). This study asks whether evidence chosen to
differ between them does better. Per partner frame, causal, in the partner's own body frame
and in units of their own size (features.measure_size over the first frames):

* the right hand's height above the person's own shoulders, and its forward / sideways
  displacement from their own rest (the first frames);
* the furthest forward reach so far, the hand's height above the shoulders at that moment
  (the contact height), and how the height has changed since (what happens after contact: the
  rocket's fists go up together, a fist bump returns);
* durations: the time since the hand started moving (displacement over 10 % of the size) and
  since the furthest reach; the hand's speed; the left hand's height above the shoulders.

The evidence and the recogniser are the library's (interaction_learning.lookalike_evidence:
evidence_features, EvidenceRecognizer, combine_picks). A multinomial logistic regression (L2,
standardised features, scipy L-BFGS) on the training trials' active frames gives per-frame
log-probabilities; their sum over the last ``window`` frames goes through the library's
hysteresis selector (as eq. 4's window evidence does). Its confidence is cross-fitted: within
each outer training set, leave-one-group-out gives every training frame a prediction from a
model that never saw its group, and the confidence level above which those held-out
predictions are right 90 % of the time is reported with the share of test frames above it and
their accuracy. Splits are the protocol's (studies.strangers_protocol:
``swap`` leave-one-assignment-out, ``pairs`` leave-one-pair-out). Beside each figure: eq. 4's
recognition of pm_im and hmm_ppca_im with the default features on the same split, read from the
protocol's cache (run ``python -m studies.strangers_protocol`` first).

``--product``: the same recogniser as the product reports it, ``evaluation.evaluate(...,
lookalike_evidence=...)`` (what ``evaluate --lookalike-evidence`` runs) on the same set with
the ``--config`` features, pm_im and hmm_ppca_im: per method eq. 4, the evidence alone and the
combination with that method's selection (all and per interaction).
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (pins BLAS threads before numpy)

import argparse
import json
import os
import sys

import numpy as np

def _eq4(trials, train, test, method, say):
    """Eq. 4's per-frame selection of ``method`` (the library, default features) on the test
    trials, fitted on the training ones."""
    from interaction_learning.evaluation import make_method
    from interaction_learning.features import DEFAULT_POSITION_OPTIONS, FeatureTransform
    ft = FeatureTransform.from_options(DEFAULT_POSITION_OPTIONS)
    na, nb = list(trials[0].world["A_joints"]), list(trials[0].world["B_joints"])
    demos = {}
    for i in train:
        t = trials[i]
        demos.setdefault(t.behavior, []).append((ft.transform_a(t.A, na)[0], ft.transform_b(t.B, nb)))
    meth = make_method(method, report=say).fit({b: demos[b] for b in sorted(demos)})
    return {i: np.asarray(meth.run(ft.transform_b(trials[i].B, nb))[1]) for i in test}


def run(trials, group_by, window=10, hysteresis=2.0, l2=1.0, say=print, rate=10.0,
        combine="hmm_ppca_im"):
    """Outer leave-one-group-out: recognition / decision / confusion of the evidence
    recogniser (interaction_learning.lookalike_evidence, fitted on each fold's training
    trials and their groups), its cross-fitted confidence level, and (``combine``) the
    selection that takes the evidence where it is confident and eq. 4's ``combine`` model
    elsewhere (combine_picks)."""
    from interaction_learning.evaluation import make_splits, recognition
    from interaction_learning.lookalike_evidence import EvidenceRecognizer, combine_picks
    behs = sorted({t.behavior for t in trials})
    both = {"correct": 0, "frames": 0, "decisions": [], "eq4_correct": 0}
    correct = frames = 0
    decisions, per_b, conf = [], {}, {b: {c: 0 for c in behs} for b in behs}
    covered = cover_ok = total = 0
    for fold, test, train in make_splits(trials, group_by):
        tr = [trials[i] for i in train]
        model = EvidenceRecognizer(l2=l2, window=window, hysteresis=hysteresis, rate=rate).fit(tr)
        if model.classes_ != behs:
            missing = sorted(set(behs) - set(model.classes_))
            raise ValueError(f"fold {fold}: the training trials lack {missing}")
        tau = model.confidence_level_
        eq4 = _eq4(trials, train, test, combine, say) if combine else {}
        for i in test:
            t = trials[i]
            lp = model.predict_log_proba(t.B)
            sel = model.select_log_proba(lp)
            if combine:
                mixed = combine_picks(np.exp(lp), tau, eq4[i], behs)
                rb = recognition(mixed, behs, t.behavior, t.active_slice(), rate)
                both["correct"] += rb["correct"]
                both["frames"] += rb["frames"]
                both["decisions"].append(rb["decision_s"])
                both["eq4_correct"] += recognition(eq4[i], behs, t.behavior, t.active_slice(),
                                                   rate)["correct"]
            rec = recognition(sel, behs, t.behavior, t.active_slice(), rate)
            correct += rec["correct"]
            frames += rec["frames"]
            decisions.append(rec["decision_s"])
            pb = per_b.setdefault(t.behavior, [0, 0, []])
            pb[0] += rec["correct"]
            pb[1] += rec["frames"]
            pb[2].append(rec["decision_s"])
            for name, c in rec["selected"].items():
                conf[t.behavior][name] = conf[t.behavior].get(name, 0) + c
            sl = t.active_slice()
            above = np.exp(lp[sl].max(axis=1)) >= tau
            covered += int(above.sum())
            cover_ok += int((lp[sl].argmax(axis=1) == behs.index(t.behavior))[above].sum())
            total += sl.stop - sl.start
        say(f"[lookalikes] fold {fold}: confidence level {tau:.2f} "
            + ("(cross-fitted, 90 % right)" if model.cross_fitted_ else
               "(one training group: none can be cross-fitted, never confident)"))
    return {"behaviors": behs, "recognition": correct / max(frames, 1),
            "decision_s": float(np.mean(decisions)),
            "per_behavior": {b: {"recognition": v[0] / max(v[1], 1),
                                 "decision_s": float(np.mean(v[2]))} for b, v in per_b.items()},
            "confusion": conf, "confident_share": covered / max(total, 1),
            "confident_accuracy": cover_ok / max(covered, 1),
            "combined": None if not combine else {
                "method": combine, "recognition": both["correct"] / max(both["frames"], 1),
                "decision_s": float(np.mean(both["decisions"])),
                "eq4_recognition": both["eq4_correct"] / max(both["frames"], 1)}}


def product(trials, group_by, config, window, hysteresis, l2, say, methods=("pm_im", "hmm_ppca_im")):
    """Markdown lines: evaluation.evaluate with lookalike_evidence on ``trials`` (the
    protocol's ``config`` features, the algorithms' position defaults as the command-line tools
    give them: methods.POSITION_PARAMS), per method eq. 4 / the evidence / the combination."""
    from interaction_learning.evaluation import evaluate
    from interaction_learning.methods import with_position_params
    from studies.strangers_protocol import config_options, joint_names
    res = evaluate(trials, list(methods), features="positions", group_by=group_by,
                   params=with_position_params({}, methods, "positions"),
                   window=window, hysteresis=hysteresis, feature_options=config_options(config),
                   joint_names=joint_names(trials), lookalike_evidence={"l2": l2},
                   progress=lambda s: say(f"  [product] {s}"))
    behs = res["behaviors"]

    def fig(v, kind):
        r, d = (("recognition", "decision_s") if kind is None else
                (f"recognition_{kind}", f"decision_s_{kind}"))
        return f"{100 * v[r]:.0f} % / {v[d]:.2f} s"
    lines = [f"evaluate(lookalike_evidence) ({config}): recognition of active frames / mean decision s",
             "", "| method: selection | all | " + " | ".join(behs) + " |",
             "|---|" + "---|" * (len(behs) + 1)]
    for m in methods:
        s, pb = res["methods"][m], res["per_behavior"][m]
        for kind, what in ((None, "eq. 4"), ("evidence", "evidence"),
                           ("combined", "evidence where confident, else eq. 4")):
            lines.append(f"| {m}: {what} | {fig(s, kind)} | "
                         + " | ".join(fig(pb[b], kind) for b in behs) + " |")
    levels = [f["lookalike_evidence"]["confidence_level"] for f in res["folds"]]
    lines += ["", "confidence level per fold: " + ", ".join(
        "none" if v is None else f"{v:.2f}" for v in levels), ""]
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m studies.strangers_lookalikes", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--shared", default=os.path.join(here, "..", "..", "shared"))
    ap.add_argument("--sets", nargs="+", choices=("pairs", "swap"), default=["pairs", "swap"])
    ap.add_argument("--window", type=int, default=10, help="evidence window, frames (eq. 4's default)")
    ap.add_argument("--hysteresis", type=float, default=2.0, help="selection hysteresis, nats")
    ap.add_argument("--l2", type=float, default=1.0, help="L2 weight of the regression")
    ap.add_argument("--cache", default="/tmp/strangers_protocol",
                    help="the protocol's cache (eq. 4's figures beside)")
    ap.add_argument("--config", default="rest_own+size", help="the protocol configuration of eq. 4")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--product", action="store_true",
                    help="also the figures of evaluation.evaluate(lookalike_evidence=...), what "
                         "evaluate --lookalike-evidence reports")
    args = ap.parse_args(argv)
    from studies.strangers_protocol import load_set
    say = lambda s: print(s, flush=True)  # noqa: E731
    lines = []
    for st in args.sets:
        trials, group_by = load_set(st, args.shared, args.seed, say)
        r = run(trials, group_by, args.window, args.hysteresis, args.l2, say)
        eq4 = {}
        path = os.path.join(args.cache, f"{st}-{args.config}-s{args.seed}.json")
        if os.path.exists(path):
            with open(path) as f:
                eq4 = json.load(f)
        behs = r["behaviors"]
        lines += [f"**{st}**: recognition of active frames / mean decision s", "",
                  "| recogniser | all | " + " | ".join(behs) + " |", "|---|" + "---|" * (len(behs) + 1)]
        lines.append("| evidence (this study) | " + f"{100 * r['recognition']:.0f} % / "
                     f"{r['decision_s']:.2f} s | " + " | ".join(
                         f"{100 * r['per_behavior'][b]['recognition']:.0f} % / "
                         f"{r['per_behavior'][b]['decision_s']:.2f} s" for b in behs) + " |")
        for m in ("pm_im", "hmm_ppca_im"):
            if m in eq4.get("methods", {}):
                s, pb = eq4["methods"][m], eq4["per_behavior"][m]
                lines.append(f"| eq. 4, {m} ({args.config}) | {100 * s['recognition']:.0f} % / "
                             f"{s['decision_s']:.2f} s | " + " | ".join(
                                 f"{100 * pb[b]['recognition']:.0f} % / {pb[b]['decision_s']:.2f} s"
                                 for b in behs) + " |")
        c = r["combined"]
        if c:
            lines.append(f"| evidence where confident, else eq. 4 {c['method']} (per frame, no "
                         f"window) | {100 * c['recognition']:.0f} % / {c['decision_s']:.2f} s "
                         f"(eq. 4 alone, per frame: {100 * c['eq4_recognition']:.0f} %) |"
                         + " |" * len(behs))
        lines += ["", f"evidence recogniser, cross-fitted confidence: {100 * r['confident_share']:.0f} % "
                  f"of the active frames above the level, {100 * r['confident_accuracy']:.0f} % of "
                  "them right", "", "| truth \\ selected (evidence) | " + " | ".join(behs) + " |",
                  "|---|" + "---|" * len(behs)]
        for b in behs:
            n = max(sum(r["confusion"][b].values()), 1)
            lines.append(f"| {b} | " + " | ".join(f"{100 * r['confusion'][b].get(c, 0) / n:.0f}"
                                                  for c in behs) + " |")
        for m in ("hmm_ppca_im",):
            conf = eq4.get("confusion", {}).get(m)
            if conf:
                lines += ["", f"| truth \\ selected (eq. 4, {m}) | " + " | ".join(behs) + " |",
                          "|---|" + "---|" * len(behs)]
                for b in behs:
                    n = max(sum(conf.get(b, {}).values()), 1)
                    lines.append(f"| {b} | " + " | ".join(
                        f"{100 * conf.get(b, {}).get(c, 0) / n:.0f}" for c in behs) + " |")
        lines.append("")
        if args.product:
            lines += product(trials, group_by, args.config, args.window, args.hysteresis,
                             args.l2, say)
    print("\n" + "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
