"""The ceiling of a person-independent model on the development protocol's cross-person splits:
how far below the mean posture any model can get that does not know the test person.

    python -m studies.strangers_ceiling [--shared ../shared] [--sets swap pairs kth cmu]
        [--seed 0] [--methods hmm_ppca_im pm_im gmr ridge] [--told pm_im hmm_ppca_im]
        [--json F] [--markdown F]

On exactly the splits, features and frames of :mod:`studies.strangers_protocol` (its sets and
:func:`~studies.strangers_protocol.load_set`; the default position features
``features.DEFAULT_POSITION_OPTIONS``: displacement from the controlled person's own rest,
scaled by their size; each answer mapped back to the test person's metres by the same
``AMap`` the evaluation uses, scored by ``scoring.trial_errors`` on the active frames), every
test trial gets these answers:

* ``mean``: the mean posture (the ``mean`` baseline, the protocol's reference; its figure is
  checked against the protocol's own run of ``mean`` when ``--methods`` is given);
* ``mean+offset``: the mean posture plus the test trial's own constant offset (its mean
  residual per joint coordinate over the active frames);
* ``course``: the *oracle behaviour, training time-course*: the mean, over the fold's training
  trials of the true interaction, of their active parts in the features, each resampled
  linearly to the test trial's active length (time-normalised), mapped back: the best a model
  can do that knows the interaction and moves with a typical person's timing;
* ``course+dtw``: the same template aligned to the test truth by a monotone warping
  (:func:`monotone_align`: each test frame takes one template frame, the template index never
  decreasing, any step forward allowed, free ends; the sum of the scored squared errors
  minimised exactly by dynamic programming): an optimistic bound of what any phase estimate
  with a person-independent template can achieve;
* ``course+dtw2``: the same with each step at most two template frames (the phase never more
  than twice as fast as the template's; free to stop): a phase a real estimator could follow;
* ``exemplar+dtw``: instead of the mean time-course, the one training repetition of the
  interaction that fits the test truth best after the same warping (any speed): the bound of
  an answer that replays one training person's movement (a mean blurs; one person's own
  movement may be sharper);
* ``course+dtw+offset``: ``course+dtw`` plus the test trial's own constant offset (as
  ``mean+offset``, on the residual of ``course+dtw``): what is left when someone tells the
  model where this person holds their arms.

Beside them (``--told``) the project's models told the interaction (fitted as the evaluation
fits them, run with the true behaviour fixed): what is left when recognition is perfect.

Also the share of the mean posture's squared error that is each trial's constant offset
(``L ||mean residual||^2`` over the sum of squared residuals, per joint and pooled; in [0, 1]),
and with ``--methods`` the protocol's own run of those methods on the same set (its
:func:`~studies.strangers_protocol.run_one` with the default configuration) beside the
oracles. Prints progress and, per set, the RMSE tables (overall and per interaction, per
joint group: hands, elbows) with each row over the mean posture and over the best baseline,
the two 0.85 target lines.
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (pins BLAS threads before numpy)

import argparse
import json
import os
import sys
import time

import numpy as np

ORACLES = ("mean", "mean+offset", "course", "course+dtw2", "course+dtw", "exemplar+dtw",
           "course+dtw+offset")
BOUNDED_STEP = 2     # course+dtw2: the phase at most twice as fast as the template's
LABELS = {"mean": "mean posture",
          "mean+offset": "mean posture + oracle offset",
          "course": "oracle behaviour, training time-course",
          "course+dtw2": "oracle behaviour + oracle phase, speed <= 2x (DTW)",
          "course+dtw": "oracle behaviour + oracle phase, any speed (DTW)",
          "exemplar+dtw": "oracle best training repetition + oracle phase (DTW)",
          "course+dtw+offset": "oracle behaviour + phase + offset"}
METHODS = ("hmm_ppca_im", "pm_im", "gmr", "ridge")
MODELS = ("pm_im", "hmm_ppca_im")
BASELINES = ("gmr", "ridge")
TARGET = 0.85


def resample(x, n) -> np.ndarray:
    """(T, D) -> (n, D) read at n evenly spaced normalised times (linear interpolation)."""
    x = np.asarray(x, dtype=np.float64)
    if len(x) == 1:
        return np.repeat(x, n, axis=0)
    pos = np.linspace(0.0, len(x) - 1.0, n)
    i0 = np.minimum(pos.astype(int), len(x) - 2)
    f = (pos - i0)[:, None]
    return x[i0] * (1.0 - f) + x[i0 + 1] * f


def monotone_align(cost, max_step=None) -> np.ndarray:
    """The monotone warping of a template onto a sequence: for ``cost`` (L, M), the index
    i(t) (L,) into the template minimising sum_t cost[t, i(t)] subject to i non-decreasing,
    free start and end, and each step i(t) - i(t-1) at most ``max_step`` (None: any step
    forward). Exact dynamic programming: D[t] = cost[t] + the minimum of D[t-1] over the
    allowed predecessors (a running minimum), then backtracking."""
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2 or not cost.size:
        raise ValueError(f"monotone_align: cost must be a non-empty (L, M) array, got {cost.shape}")
    if max_step is not None and int(max_step) < 0:
        raise ValueError(f"monotone_align: max_step must be >= 0 or None, got {max_step!r}")
    D = np.empty_like(cost)
    D[0] = cost[0]
    for t in range(1, len(cost)):
        prev = D[t - 1]
        if max_step is None:
            best = np.minimum.accumulate(prev)
        else:
            best = prev.copy()
            for k in range(1, min(int(max_step), len(prev) - 1) + 1):
                np.minimum(best[k:], prev[:-k], out=best[k:])
        D[t] = cost[t] + best
    idx = np.empty(len(cost), dtype=int)
    idx[-1] = int(np.argmin(D[-1]))
    for t in range(len(cost) - 1, 0, -1):
        lo = 0 if max_step is None else max(0, idx[t] - int(max_step))
        idx[t - 1] = lo + int(np.argmin(D[t - 1, lo: idx[t] + 1]))
    return idx


def _map_rows(back, n_frames, dim):
    """The per-frame factors of an answer map: scale (T, 1), rest (T, D)."""
    return (np.broadcast_to(back.scale, (n_frames, 1)), np.broadcast_to(back.rest, (n_frames, dim)))


def warp_onto(template, A, sl, back, max_step=None) -> tuple:
    """(the template (L, D) warped onto the test truth, its scored sum of squared errors, m^2):
    :func:`monotone_align` of the template in the features on the recorded metres ``A`` of the
    active frames ``sl``, through the trial's answer map ``back`` frame by frame."""
    T, D = A.shape
    scale, rest = _map_rows(back, T, D)
    # cost[t, i]: the scored squared error of answering test frame t with template frame i
    cand = template[None] / scale[sl][:, None] + rest[sl][:, None]             # (L, L, D)
    cost = np.sum((cand - A[sl][:, None]) ** 2, axis=2)
    idx = monotone_align(cost, max_step)
    return template[idx], float(cost[np.arange(len(idx)), idx].sum())


def trial_answers(A, sl, mean_f, template, back, exemplars=()) -> dict:
    """{oracle: answer (T, D) in the test person's metres} of one test trial: ``A`` its recorded
    metres (T, D), ``sl`` its active slice, ``mean_f`` the mean posture answer in the features
    (T, D), ``template`` the training time-course in the features (L, D) for the L active
    frames (None: no training trial of this interaction; the oracles then answer the mean
    posture), ``back`` the trial's answer map, ``exemplars`` the training repetitions of the
    interaction resampled alike [(L, D)] (for ``exemplar+dtw``)."""
    out = {"mean": back(mean_f)}

    def plus_offset(P):
        Q = P.copy()
        Q[sl] += (A[sl] - P[sl]).mean(axis=0)
        return Q

    def answer(rows):
        full = mean_f.copy()
        full[sl] = rows
        return back(full)
    out["mean+offset"] = plus_offset(out["mean"])
    if template is None:
        for o in ORACLES[2:]:
            out[o] = out["mean"]
    else:
        out["course"] = answer(template)
        out["course+dtw2"] = answer(warp_onto(template, A, sl, back, BOUNDED_STEP)[0])
        out["course+dtw"] = answer(warp_onto(template, A, sl, back)[0])
        fits = [warp_onto(x, A, sl, back) for x in exemplars] or [(out["course+dtw"][sl], 0.0)]
        out["exemplar+dtw"] = answer(min(fits, key=lambda f: f[1])[0])
    out["course+dtw+offset"] = plus_offset(out["course+dtw"])
    return out


def offset_sums(A, P, sl) -> tuple:
    """(squared error per joint (J,), its constant-offset part per joint (J,)) of answer P on
    the active frames, cm^2: the offset part is L ||mean residual||^2 (the residual's sum of
    squares minus that about its own mean), so it lies between 0 and the whole."""
    r = ((A[sl] - P[sl]) * 100.0).reshape(sl.stop - sl.start, -1, 3)
    return np.sum(r ** 2, axis=(0, 2)), len(r) * np.sum(r.mean(axis=0) ** 2, axis=1)


def ceiling(trials, group_by, joint_names, feature_options=None, say=print, told=()) -> dict:
    """The oracles' figures on ``trials`` split as evaluation.evaluate splits them
    (``group_by``), with ``feature_options`` (default: features.DEFAULT_POSITION_OPTIONS) and
    ``joint_names`` = (controlled, partner): {"methods": {oracle: summary}, "per_behavior":
    {oracle: {behaviour: summary}}, "offset_share": {"joints": [share per joint], "sums":
    (squared error, its offset part) per joint, "per_behavior": {...}}, "behaviors",
    "joints"} (summaries as evaluate's: rmse_cm, joint_rmse_cm, trials). ``told``: registered
    algorithms also run told the interaction (``NAME/told``: fitted as the evaluation fits
    them, run with the true behaviour fixed, idle joints held as the evaluation holds them):
    the error left when recognition is perfect."""
    # the evaluation's own preparation: the same checked trials, splits and feature views
    # (a refused rest replaced per fold by the training people's mean rest)
    from interaction_learning.evaluation import (EvaluationConfig, _fold_views, _prepare,
                                                 _training_data)
    from interaction_learning.features import DEFAULT_POSITION_OPTIONS, hold_mask, idle_joints
    from interaction_learning.methods import make_method
    from interaction_learning.scoring import Pooled, trial_errors
    options = dict(DEFAULT_POSITION_OPTIONS if feature_options is None else feature_options)
    cfg = EvaluationConfig(features="positions", group_by=group_by, feature_options=options,
                           joint_names=tuple(joint_names))
    plan = _prepare(trials, ["mean"], cfg, say)
    behs = plan.behaviors
    rows = list(ORACLES) + [f"{m}/told" for m in told]
    overall = {o: Pooled() for o in rows}
    per_b = {o: {b: Pooled() for b in behs} for o in rows}
    J = plan.trials[0].A.shape[1] // 3
    share = {"all": np.zeros((2, J)), **{b: np.zeros((2, J)) for b in behs}}
    t0 = time.perf_counter()
    for k, (fold, test, train) in enumerate(plan.splits):
        fp = _fold_views(plan, train)
        demos = {}
        for j in train:
            demos.setdefault(fp.trials[j].behavior, []).append(fp.views[j][:2])
        mean = make_method("mean").fit({b: demos[b] for b in sorted(demos)})
        models = {}
        if told:
            data = _training_data(fp, train)
            idle = (idle_joints(data[0], data[3], options["hold_idle_m"])
                    if options.get("hold_idle_m") else None)
            for m in told:
                meth = make_method(m, report=lambda s: say(f"[ceiling] {s}")).fit(data[0])
                models[m] = (meth._state, meth.behaviors,
                             None if idle is None else hold_mask(idle, meth.behaviors, range(J)))
        for i in test:
            tr = fp.trials[i]
            An, Bn, back = fp.views[i]
            sl = tr.active_slice()
            L = sl.stop - sl.start
            same = [j for j in train if fp.trials[j].behavior == tr.behavior]
            courses = [resample(fp.views[j][0][fp.trials[j].active_slice()], L) for j in same]
            template = np.mean(courses, axis=0) if same else None
            answers = trial_answers(tr.A, sl, mean.run(Bn, a_map=back)[0], template, back,
                                    courses)
            for m, (lib, names, hold) in models.items():
                if tr.behavior not in names:
                    continue
                ans = lib.predict(Bn, behavior=tr.behavior, a_map=back)["mean"]
                if hold is not None:          # idle joints at the own rest, as evaluated
                    ans = ans * hold[names.index(tr.behavior)]
                answers[f"{m}/told"] = back(ans)
            for o, P in answers.items():
                err = trial_errors(P, tr, "positions")
                overall[o].add(err, None)
                per_b[o][tr.behavior].add(err, None)
            sq, off = offset_sums(tr.A, answers["mean"], sl)
            for key in ("all", tr.behavior):
                share[key] += (sq, off)
        so_far = {o: overall[o].summary("positions", False)["rmse_cm"] for o in rows}
        say(f"[ceiling] fold {k + 1}/{len(plan.splits)} {fold} "
            f"({time.perf_counter() - t0:.0f} s), pooled so far: "
            + ", ".join(f"{o} {v:.2f}" for o, v in so_far.items() if v is not None))

    def ratio(s):
        return [float(a / b) if b > 0 else None for a, b in zip(s[1], s[0])]
    return {"methods": {o: overall[o].summary("positions", False) for o in rows},
            "per_behavior": {o: {b: per_b[o][b].summary("positions", False) for b in behs}
                             for o in rows},
            "offset_share": {"joints": ratio(share["all"]), "sums": share["all"].tolist(),
                             "per_behavior": {b: share[b].tolist() for b in behs}},
            "behaviors": behs, "joints": list(joint_names[0]), "feature_options": options}


# -- joint groups and the report --------------------------------------------------------------
def joint_groups(names) -> dict:
    """{"hands": [index], "elbows": [index]} by name (elbow: an elbow or forearm joint, whose
    position is the elbow in BVH skeletons)."""
    low = [n.lower() for n in names]
    return {"hands": [i for i, n in enumerate(low) if "hand" in n],
            "elbows": [i for i, n in enumerate(low) if "elbow" in n or "forearm" in n
                       or n.endswith("farm")]}


def group_rmse(joint_rmse, idx):
    """RMS over the joints ``idx`` of per-joint RMSEs (equal frame counts: the pooled RMSE)."""
    if joint_rmse is None or not idx:
        return None
    return float(np.sqrt(np.mean(np.square(np.asarray(joint_rmse)[idx]))))


def share_of(sums, idx=None) -> float | None:
    """The constant-offset share of the squared error over the joints ``idx`` (None: all)."""
    sq, off = (np.asarray(s) for s in sums)
    idx = slice(None) if idx is None else idx
    total = float(sq[idx].sum())
    return float(off[idx].sum()) / total if total > 0 else None


def rows_of(res, proto):
    """[(row label, {behaviour|"all": summary})]: the oracles, the models told the interaction,
    then the protocol's methods."""
    rows = []
    for o in res["methods"]:
        label = LABELS.get(o) or f"{o.partition('/')[0]} told the interaction"
        rows.append((label, {"all": res["methods"][o], **res["per_behavior"][o]}))
    if proto:
        for m in proto["methods"]:
            if m != "mean":
                rows.append((f"{m} (protocol)", {"all": proto["methods"][m],
                                                 **proto["per_behavior"][m]}))
    return rows


def best(proto, names):
    """(name, RMSE) of the best of ``names`` in the protocol's run, or (None, None)."""
    got = [(proto["methods"][m]["rmse_cm"], m) for m in names
           if proto and m in proto["methods"] and proto["methods"][m]["rmse_cm"] is not None]
    return (min(got)[1], min(got)[0]) if got else (None, None)


def report(st, res, proto) -> str:
    """Markdown tables of one set."""
    f = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
    behs = res["behaviors"]
    mean = {b: s["rmse_cm"] for b, s in [("all", res["methods"]["mean"]),
                                         *res["per_behavior"]["mean"].items()]}
    bname, base = best(proto, BASELINES)
    mname, model = best(proto, MODELS)
    lines = [f"**{st}**: RMSE cm (over the mean posture" + (f"; over the best baseline, {bname}"
                                                            if base else "") + ")", "",
             "| answer | all | " + " | ".join(behs) + " |", "|---|---|" + "---|" * len(behs)]
    for label, s in rows_of(res, proto):
        cells = []
        for b in ["all"] + behs:
            v = s[b]["rmse_cm"]
            c = f"{v:.2f} ({v / mean[b]:.2f}" if v is not None else "-"
            if v is not None and b == "all" and base:
                c += f"; {v / base:.2f}"
            cells.append(c + (")" if v is not None else ""))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append(f"| target 0.85 x mean posture | {TARGET * mean['all']:.2f} | "
                 + " | ".join(f"{TARGET * mean[b]:.2f}" for b in behs) + " |")
    if base:
        lines.append(f"| target 0.85 x best baseline ({bname}) | {TARGET * base:.2f} | "
                     + " | ".join("" for _ in behs) + " |")
    g = joint_groups(res["joints"])
    lines += ["", f"**{st}, per joint group** (RMSE cm, over the mean posture's)", "",
              "| answer | hands | elbows | hands + elbows | other joints |",
              "|---|---|---|---|---|"]
    other = [i for i in range(len(res["joints"])) if i not in g["hands"] + g["elbows"]]
    mj = res["methods"]["mean"].get("joint_rmse_cm")
    for label, s in rows_of(res, proto):
        jr = s["all"].get("joint_rmse_cm")
        cells = []
        for idx in (g["hands"], g["elbows"], g["hands"] + g["elbows"], other):
            v, r = group_rmse(jr, idx), group_rmse(mj, idx)
            cells.append("-" if v is None else f"{v:.2f} ({v / r:.2f})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    sums = res["offset_share"]["sums"]
    lines += ["", f"**{st}, the mean posture's squared error that is each trial's constant "
                  "offset**", "", "| | all joints | hands | elbows | hands + elbows | "
              + " | ".join(behs) + " (all joints) |", "|---|---|---|---|---|" + "---|" * len(behs),
              "| offset share | " + " | ".join(f(share_of(sums, idx)) for idx in
                                              (None, g["hands"], g["elbows"],
                                               g["hands"] + g["elbows"]))
              + " | " + " | ".join(f(share_of(res["offset_share"]["per_behavior"][b]))
                                   for b in behs) + " |"]
    if model:
        c = {o: res["methods"][o]["rmse_cm"] for o in ("course", "course+dtw2", "course+dtw")}
        lines += ["", f"Best model {mname} {model:.2f} cm = {model / mean['all']:.2f} x the mean "
                      f"posture, {model / base:.2f} x the best baseline ({bname} {base:.2f}, "
                      f"{base / mean['all']:.2f} x the mean posture); the oracles over the mean "
                      "posture / over the best baseline: "
                      + ", ".join(f"{LABELS[o]} {v:.2f} cm ({v / mean['all']:.2f} / {v / base:.2f})"
                                  for o, v in c.items()) + "."]
    return "\n".join(lines)


def main(argv=None):
    from studies import strangers_protocol as sp
    ap = argparse.ArgumentParser(prog="python -m studies.strangers_ceiling", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--shared", default=os.path.join(here, "..", "..", "shared"),
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--sets", nargs="+", choices=sp.SETS, default=list(sp.SETS))
    ap.add_argument("--seed", type=int, default=0, help="the pseudo-pairs' sizes and noise")
    ap.add_argument("--methods", nargs="*", default=list(METHODS),
                    help="the protocol's methods run beside the oracles with the default features "
                         "(its run_one; the mean posture is added and checked against the "
                         "oracles' own; none: the oracles only)")
    ap.add_argument("--told", nargs="*", default=list(MODELS), metavar="METHOD",
                    help="registered algorithms also run told the interaction (default: "
                         + " ".join(MODELS) + "; none: not run)")
    ap.add_argument("--json", metavar="FILE", help="write every figure here")
    ap.add_argument("--markdown", metavar="FILE", help="also write the tables here")
    args = ap.parse_args(argv)
    say = lambda s: print(s, flush=True)  # noqa: E731
    if not os.path.isdir(os.path.join(args.shared, "mocap")):
        print(f"strangers_ceiling: error: {args.shared}/mocap is absent", file=sys.stderr)
        return 2
    config = default_config(sp)
    out, texts = {}, []
    for st in args.sets:
        t0 = time.perf_counter()
        trials, group_by = sp.load_set(st, args.shared, args.seed, say)
        say(f"[ceiling] {st}: {len(trials)} trials, default features {config}")
        res = ceiling(trials, group_by, sp.joint_names(trials),
                      say=lambda s: say(f"  {st} {s}"), told=args.told)
        proto = None
        if args.methods:
            proto = sp.run_one(st, trials, group_by, config, list(args.methods) + ["mean"], say)
            a, b = proto["methods"]["mean"]["rmse_cm"], res["methods"]["mean"]["rmse_cm"]
            if abs(a - b) > 1e-9:
                raise RuntimeError(f"{st}: the mean posture is {b} cm here but {a} cm in the "
                                   "protocol: the splits or the scored frames differ")
            say(f"[ceiling] {st}: the mean posture {b:.2f} cm, as the protocol's")
        out[st] = {"ceiling": res, "protocol": proto, "seconds": time.perf_counter() - t0}
        texts.append(report(st, res, proto))
        say("\n" + texts[-1] + "\n")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v))
    if args.markdown:
        with open(args.markdown, "w") as fh:
            fh.write("\n\n".join(texts) + "\n")
    return 0


def default_config(sp) -> str:
    """The protocol's configuration name of features.DEFAULT_POSITION_OPTIONS."""
    from interaction_learning.features import DEFAULT_POSITION_OPTIONS
    opts = dict(DEFAULT_POSITION_OPTIONS)
    hold = opts.pop("hold_idle_m", None)
    recal = opts.pop("recalibrate", False)
    for name, o in sp.CONFIGS.items():
        if o == opts:
            return name + (f"@hold{hold:g}" if hold else "") + ("@recal" if recal else "")
    raise RuntimeError("no protocol configuration has the default features "
                       f"{DEFAULT_POSITION_OPTIONS}")


if __name__ == "__main__":
    sys.exit(main())
