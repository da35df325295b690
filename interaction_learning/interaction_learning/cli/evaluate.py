"""Cross-validate the interaction models and the baselines on demonstration bags.

    ros2 run interaction_learning evaluate BAG_OR_FOLDER... [--features angles|positions]
        [--group-by group] [--methods NAME...] [--json FILE] [--csv FILE]

Splits: leave-one-trial-out (default) or, with ``--group-by group``, leave-one-group-out by the
bags' ``group`` (e.g. the pair or the repetition). Every method is trained and tested on the
same splits. Metrics only inside each bag's ``active`` part when it has one (generated bags:
from the attack onset on): RMSE in cm (for
positions: all joints' Euclidean errors; for angles: the wrists', plus the angles' RMSE in rad),
per-frame behaviour recognition and the decision time (see
:mod:`interaction_learning.evaluation` for the exact definitions). Methods: the project's
models (ppca_im, pm_im, and hmm_ppca_im when registered) and the baselines nn, ridge, gmr, mean
and promp. Bags marked ``held_out`` in a manifest.json are left out unless --include-held-out.
A behaviour with a single trial is cut into --split segments. A bad or short bag is reported and
skipped. Hyper-parameters: --tau / --states / --latent-dims for the common ones, ``--set
METHOD.PARAM=VALUE`` for any constructor argument. With ``--features positions`` every method
gets the person-invariant features by default (the controlled person's own rest +
size-normalised, interaction_learning.features.DEFAULT_POSITION_OPTIONS, what the development
protocol of doc/new_partners.md keeps); ``--no-rest-relative`` / ``--no-size-normalised`` turn
them off.

``--lookahead S`` scores the response predicted at t for t + S (the models' anticipation)
against the truth at t + S, next to the hold-last (the answer at t used for t + S), the
constant-velocity extrapolation of the answer and the answer at +0 s on the same frames, as
methods NAME/hold_last, NAME/const_velocity and NAME/now; the JSON gains ``lookahead_s``.

``--json`` writes ``{"methods": {NAME: {"rmse_cm", "recognition", "decision_s"[, "rmse_rad",
"wrist_cm"][, "joint_rmse_cm"], "per_behavior", ["gain_over_mean"]}}, "folds": [...]}``
(recognition a fraction in [0, 1] or null for methods that select no behaviour; a fold lists its
test trials and every method's figures on them). With positions, ``joint_rmse_cm`` is ``{JOINT:
RMSE cm}`` per controlled joint (the mean of their squares is ``rmse_cm`` squared);
``per_behavior`` ``{BEHAVIOUR: the same figures}``; when the mean posture (method ``mean``) is
evaluated, every other method's ``gain_over_mean`` is, for "all" and per behaviour,
``{"rmse_cm": the mean posture's RMSE minus the method's (positive: better), "ratio": the
method's RMSE over the mean posture's, "joint_rmse_cm": {JOINT: the same difference}}``
(:func:`interaction_learning.scoring.gains_over`). With ``--tune-features`` the JSON gains
``feature_choices`` (the candidate options) and each fold ``feature_choice`` {NAME: {"options",
"index", "inner_rmse_cm"}}. ``--csv`` one row per method and behaviour (and "all"), as the
printed table.

Contact (``--contact CONTROLLED_JOINT:PARTNER_JOINT``, repeatable, ``--reach-radius M``,
default 0.10 m; needs ``--features positions`` and bags with both people in one world frame):
each method's JSON entry gets ``"contact": {"frames", "reach_rate", "median_miss_cm",
"mean_miss_cm", "onset_lag_s", "never_reached", "episodes"}``: on the active frames where the
real pair of joints is within the radius, how often the predicted controlled joint (mapped back
to the world through the controlled person's body frame) is within the radius of the partner's
real joint (exact definitions: :mod:`interaction_learning.contact`); the JSON's top level
then has ``"contact_radius"``. ``--partner-relative`` also gives the models the partner's joints
in the controlled person's frame; ``--contact-adapt`` adds the contact-aware response
(:class:`interaction_learning.contact.ContactModel`, pairs and phases learned from each fold's
training demonstrations within the reach radius; registered algorithms only; each is then
also reported as NAME/no_contact, the same fitted model before the adaptation). Both need
``--features positions`` and a shared world frame, and combine with the default person-invariant
features (not ``--velocity``). As in ``train``, ``--contact-adapt`` is on by default where it
applies (every bag in one world frame, contact in the bags; said, or why not);
``--no-contact-adapt`` leaves it out. See doc/contact.md.

``--lookalike-evidence`` (positions): each fold also fits the look-alike evidence recogniser
(:mod:`interaction_learning.lookalike_evidence`: the partner's hand height relative to their
own shoulders, the contact height and what follows it, durations; a cross-fitted confidence
level from the training trials' groups) and every recognising method is reported beside its
own eq. 4 figures, which stay as they are, with the evidence alone and with the combination
(the evidence where it is confident, else the method's selection): a second printed table,
and in ``--json`` per method and per behaviour ``recognition_evidence``,
``decision_s_evidence``, ``recognition_combined``, ``decision_s_combined`` (null for methods
that select no behaviour), each fold's ``lookalike_evidence`` {"confidence_level",
"cross_fitted"}.

``--dask-scheduler tcp://HOST:PORT`` runs the folds on a Dask cluster (the same figures;
doc/new_partners.md).
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import csv
import json
import os
import sys
import time

from .args import ArgumentParser, StoreWithDeprecatedAlias, number, output_file

def add_run_flags(ap):
    """The flags of how the methods run and are scored, shared with the real-data studies
    (validated once): the behaviour selection (--window, --hysteresis), tuning (--tune,
    --jobs), --dask-scheduler and --lookahead."""
    ap.add_argument("--window", type=number(int, 1, 100000, what="--window"), default=10, help="behaviour evidence window, frames")
    ap.add_argument("--hysteresis", type=number(float, 0, what="--hysteresis"), default=2.0, help="selection hysteresis, nats")
    ap.add_argument("--tune", nargs="*", metavar="METHOD", default=None,
                    help="choose these methods' hyper-parameters (none given: every method with a "
                         "grid in interaction_learning.tuning.DEFAULT_GRIDS) by inner "
                         "cross-validation on each fold's training trials (their groups, else "
                         "blocks of trials); the choice per fold is printed and in --json's folds")
    ap.add_argument("--jobs", type=number(int, -1, 1000, what="--jobs"), default=1,
                    help="joblib workers for --tune (-1: every core; identical to serial)")
    ap.add_argument("--dask-scheduler", metavar="ADDRESS", default=None,
                    help="run the cross-validation's folds on this Dask cluster (e.g. "
                         "tcp://HOST:8786; a --tune grid then runs inside its fold's task); "
                         "the same figures as a serial run")
    ap.add_argument("--lookahead", dest="lookahead_s", type=number(float, 0, 10, what="--lookahead"),
                    default=None,
                    metavar="S", help="score the response predicted at t for t + S s against the "
                    "truth at t + S, next to each method's hold-last, constant-velocity and +0 s "
                    "answers (NAME/hold_last, NAME/const_velocity, NAME/now)")


def build_parser():
    from ..contract import MODEL_RATE_HZ
    ap = ArgumentParser(prog="evaluate", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="+", help="bag folders or folders of bags")
    ap.add_argument("--features", choices=("angles", "positions"), default="angles",
                    help="feature space of the models (default angles)")
    ap.add_argument("--group-by", choices=("group",), default=None,
                    help="leave-one-group-out by the bags' group (default: leave-one-trial-out)")
    ap.add_argument("--methods", nargs="+", metavar="NAME", default=None,
                    help="methods to evaluate (default: every registered algorithm, then every "
                         "baseline)")
    ap.add_argument("--json", metavar="FILE", type=output_file, help="write the figures as JSON")
    ap.add_argument("--csv", metavar="FILE", type=output_file, help="write the per-behaviour table as CSV")
    ap.add_argument("--rate", type=number(float, 0, 1000, low_open=True, what="--rate"), default=MODEL_RATE_HZ,
                    help=f"model rate, Hz (default {MODEL_RATE_HZ:g})")
    ap.add_argument("--tau", type=number(int, 0, 10000, what="--tau"), default=None,
                    help="temporal embedding in frames for ppca_im, nn, ridge, gmr (default 20)")
    ap.add_argument("--latent-dims", type=number(int, 1, 10000, what="--latent-dims"), default=None, help="PPCA-IM latent dims (paper: 7)")
    ap.add_argument("--states", type=number(int, 1, 10000, what="--states"), default=None, help="states per behaviour for every method with n_states (pm_im, hmm_ppca_im)")
    ap.add_argument("--set", action="append", default=[], metavar="METHOD.PARAM=VALUE",
                    help="any hyper-parameter of a method (repeatable), e.g. promp.n_basis=15")
    ap.add_argument("--split", type=number(int, 1, 1000, what="--split"), default=2, help="segments for single-trial behaviours")
    ap.add_argument("--include-held-out", action="store_true",
                    help="also use bags a manifest marks held_out")
    ap.add_argument("--cm-per-unit", type=number(float, 0, 1e6, low_open=True, what="--cm-per-unit"), default=None,
                    help="angles: the bags' skeleton length unit in cm (default: from the bags)")
    from .feature_flags import add_feature_option_flags, add_tune_features_flag
    add_feature_option_flags(ap)
    add_run_flags(ap)
    ap.add_argument("--contact", action="append", default=[], metavar="CONTROLLED_JOINT:PARTNER_JOINT",
                    help="contact metric for this joint pair (repeatable; positions features, "
                         "both people in one world frame), e.g. RightHand:RightHand")
    ap.add_argument("--reach-radius", "--contact-radius", dest="reach_radius_m",
                    action=StoreWithDeprecatedAlias, deprecated=("--contact-radius",),
                    type=number(float, 0, 10, low_open=True, what="--reach-radius"),
                    default=None, metavar="M",
                    help="the contact metric's radius, metres (default 0.10): a frame is in "
                         "contact when the real pair is within it, reached when the prediction "
                         "is; also --contact-adapt's learning threshold (--contact-radius: its "
                         "deprecated former name)")
    ap.add_argument("--partner-relative", action="store_true",
                    help="also give the models the partner's joints in the controlled person's "
                         "frame (positions, shared world frame)")
    ap.add_argument("--contact-adapt", action=argparse.BooleanOptionalAction, default=None,
                    help="contact-aware response: contact pairs and phases learned from the "
                         "training demonstrations within --reach-radius; the contacting joint "
                         "is pulled to the partner's joint plus the learned offset (implies "
                         "--partner-relative; registered algorithms only, each also reported "
                         "as NAME/no_contact). Default: on where it applies, as train's "
                         "(positions, every bag in one world frame, contact in the bags), said "
                         "with the reason when off; --no-contact-adapt: off")
    ap.add_argument("--lookalike-evidence", action="store_true",
                    help="also report, beside each method's eq. 4 recognition, the look-alike "
                         "evidence recogniser alone and combined with the method's selection "
                         "(positions; the bags' groups give its cross-fitted confidence)")
    add_tune_features_flag(ap, "in each fold for each method by inner leave-one-group-out "
                               "cross-validation over the fold's training groups; the choice "
                               "and the inner RMSEs are printed and in --json's folds "
                               "(feature_choice)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    return ap


def _parse_sets(items, methods):
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        meth, dot, param = key.partition(".")
        if not sep or not dot or not param:
            raise ValueError(f"--set {item!r}: expected METHOD.PARAM=VALUE")
        if meth not in methods:
            raise ValueError(f"--set {item!r}: {meth!r} is not among the methods {list(methods)}")
        try:
            v = json.loads(value)
        except json.JSONDecodeError:
            v = value
        out.setdefault(meth, {})[param] = v
    return out


def _contact_default(trials, args, options, names, say):
    """The contact model by default for the project's models (train's rule,
    :func:`train.contact_default`): its arguments, or None (the reason said)."""
    from .train import contact_blocker, contact_default
    why = contact_blocker(args.features, options)
    model = None
    if why is None:
        from ..features import with_partner_relative
        demos = {}
        for tr in trials:
            if tr.world is not None:
                demos.setdefault(tr.behavior, []).append(
                    (tr.A, with_partner_relative(tr.B, tr.world["A_frame"], tr.world["B_world"])))
        model, why = contact_default(demos, [tr.name for tr in trials if tr.world is None],
                                     len(trials), (names.get("a"), names.get("b")), say,
                                     args.reach_radius_m, who="evaluate")
    if why:
        say(f"[evaluate] contact model off: {why}")
    return model


def load_trials(paths, features, rate, include_held_out=False, cm_per_unit=None, say=print,
                names=None):
    """Evaluation trials from bags (one per bag); a bad bag is reported and skipped.
    ``names``: a dict that receives the position skeletons' joint names ("a", "b") of the
    first bag read."""
    import numpy as np
    from ..bagio import BagError, find_bags, read_demonstration_bag
    from ..dataset import held_out_bags
    from ..contact_metrics import bag_world
    from ..evaluation import Trial
    bags = find_bags(paths)
    held = set() if include_held_out else held_out_bags(paths)
    if held:
        n = len(bags)
        bags = [b for b in bags if os.path.normpath(os.path.abspath(b)) not in held]
        say(f"[evaluate] {n - len(bags)} held-out bag(s) left out (manifest.json)")
    trials = []
    unknown_units = set()
    for k, bag in enumerate(bags):
        try:
            d = read_demonstration_bag(bag)
            if hasattr(d, "aligned_features"):
                t, A, B = d.aligned_features(rate, features)
            elif features == "angles":
                t, A, B = d.aligned(rate)
            else:
                raise BagError(f"{bag}: position features need bags with position skeletons")
            if names is not None and features == "positions" and "a" not in names:
                names["a"] = tuple(d.demonstrator_skeleton.names)
                names["b"] = tuple(d.opponent_skeleton.names)
            active = tuple(d.active_frames(t)) if hasattr(d, "active_frames") else None
            if active == (0, len(t)):
                active = None
            if active is None and "attack_onset" in d.info:    # generated bags: onset in s
                start = int(np.searchsorted(np.asarray(t) - t[0], float(d.info["attack_onset"])))
                active = (min(start, len(t) - 1), len(t))
            offsets = unit = None
            if features == "angles":
                if "demonstrator_offsets" in d.info:
                    offsets = {j: np.asarray(v) for j, v in d.info["demonstrator_offsets"].items()}
                lu = d.info.get("length_unit", "cm")
                unit = cm_per_unit if cm_per_unit is not None else (1.0 if lu == "cm" else float("nan"))
                if unit != unit and lu not in unknown_units:
                    unknown_units.add(lu)
                    say(f"[evaluate] {bag}: skeleton length unit {lu!r}: wrist errors in cm need "
                        f"--cm-per-unit (CMU BVH: 5.64); reported as null")
            trials.append(Trial(d.behavior, A, B, os.fspath(bag), d.info.get("group"), active,
                                offsets, 1.0 if unit is None else unit,
                                world=bag_world(d, rate) if features == "positions" else None))
        except (BagError, OSError, ValueError, KeyError) as exc:
            say(f"[evaluate] skipping {bag}: {exc}")
        if (k + 1) % 20 == 0:
            say(f"[evaluate] read {k + 1}/{len(bags)} bags")
    return trials


def _fmt(v, spec, scale=1.0):
    width = int(spec.split(".")[0])
    return f"{'-':>{width}s}" if v is None else format(v * scale, spec)


def print_table(res, features):
    w = max([12] + [len(m) for m in res["methods"]])
    hdr = f"{'method':{w}s} {'behaviour':12s} {'RMSE cm':>8s}"
    if features == "angles":
        hdr += f" {'RMSE rad':>9s}"
    hdr += f" {'recog %':>8s} {'decide s':>9s} {'trials':>6s}"
    print(hdr)
    for m, s in res["methods"].items():
        rows = [("all", s)] + list(res["per_behavior"][m].items())
        for b, v in rows:
            line = f"{m:{w}s} {b:12s} {_fmt(v['rmse_cm'], '8.2f')}"
            if features == "angles":
                line += f" {_fmt(v.get('rmse_rad'), '9.4f')}"
            line += (f" {_fmt(v['recognition'], '8.1f', 100)} {_fmt(v['decision_s'], '9.2f')}"
                     f" {v['trials']:6d}")
            print(line)


def print_contact(res):
    r = res["contact_radius"]
    print(f"\nContact within {100 * r:.0f} cm ({'frames':s} = active frames where the real pair "
          f"is within it)")
    print(f"{'method':24s} {'frames':>6s} {'reach %':>8s} {'median cm':>10s} {'mean cm':>8s} "
          f"{'lag s':>6s} {'never':>5s}")
    for m, s in res["methods"].items():
        c = s.get("contact")
        if c is None:            # a lookahead variant
            continue
        print(f"{m:24s} {c['frames']:6d} {_fmt(c['reach_rate'], '8.1f', 100)} "
              f"{_fmt(c['median_miss_cm'], '10.1f')} {_fmt(c['mean_miss_cm'], '8.1f')} "
              f"{_fmt(c['onset_lag_s'], '6.2f')} {c['never_reached']:2d}/{c['episodes']:<2d}")


JSON_KEYS = ("rmse_cm", "recognition", "decision_s", "rmse_rad", "wrist_cm", "contact",
             "contact_pairs", "joint_rmse_cm", "recognition_evidence", "decision_s_evidence",
             "recognition_combined", "decision_s_combined")


def print_evidence(res):
    """The look-alike evidence beside each recognising method's eq. 4 figures."""
    w = max([12] + [len(m) for m in res["methods"]])
    print("\nLook-alike evidence beside eq. 4 (recognition % / decision s; combined: the evidence "
          "where confident, else the method)")
    print(f"{'method':{w}s} {'behaviour':12s} {'eq. 4':>14s} {'evidence':>14s} {'combined':>14s}")
    for m, s in res["methods"].items():
        # variants (NAME/no_contact, lookahead rows) select as NAME does: reported once, there
        if s.get("recognition") is None or "recognition_evidence" not in s:
            continue
        for b, v in [("all", s)] + list(res["per_behavior"][m].items()):
            cells = [f"{_fmt(v[r], '5.1f', 100)} / {_fmt(v[d], '5.2f')}" for r, d in (
                ("recognition", "decision_s"), ("recognition_evidence", "decision_s_evidence"),
                ("recognition_combined", "decision_s_combined"))]
            print(f"{m:{w}s} {b:12s} " + " ".join(f"{c:>14s}" for c in cells))


def json_figures(res, joints=None) -> dict:
    """What ``--json`` writes of an :func:`evaluation.evaluate` result (module docstring);
    ``joints``: the controlled person's joint names (positions)."""
    from ..scoring import gains_over

    def keep(s):
        out = {k: v for k, v in s.items() if k in JSON_KEYS}
        if "joint_rmse_cm" in out and joints is not None:
            out["joint_rmse_cm"] = dict(zip(joints, out["joint_rmse_cm"]))
        return out
    gains = gains_over(res["methods"], res["per_behavior"], "mean", joints)
    methods = {}
    for m, s in res["methods"].items():
        methods[m] = dict(keep(s), per_behavior={b: keep(v) for b, v in res["per_behavior"][m].items()})
        if m in gains:
            methods[m]["gain_over_mean"] = gains[m]
    out = {"methods": methods, "folds": res["folds"]}
    if "feature_choices" in res:                    # --tune-features: the candidates
        out["feature_choices"] = res["feature_choices"]
    return out


def main(argv=None):
    args = build_parser().parse_args(argv)
    from ..evaluation import evaluate, method_names, method_params, split_single_trials
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    known = method_names()
    if args.methods is None:
        methods = list(known)
    else:
        bad = [m for m in args.methods if m not in known]
        if bad:
            print(f"evaluate: error: unknown method(s) {bad}; known: {', '.join(known)}",
                  file=sys.stderr)
            return 2
        methods = list(dict.fromkeys(args.methods))
    try:
        params = _parse_sets(args.set, methods)
    except ValueError as exc:
        print(f"evaluate: error: {exc}", file=sys.stderr)
        return 2
    try:
        from ..contact_metrics import parse_pair
        pairs = [parse_pair(c) for c in args.contact]
        if pairs and args.features != "positions":
            raise ValueError("--contact needs --features positions (joints in a world frame)")
        if (args.partner_relative or args.contact_adapt) and args.features != "positions":
            raise ValueError("--partner-relative and --contact-adapt need --features positions")
        if args.tune_features is not None and args.features != "positions":
            raise ValueError("--tune-features needs --features positions")
        if args.lookalike_evidence and args.features != "positions":
            raise ValueError("--lookalike-evidence needs --features positions (the partner's "
                             "joints in their own body frame)")
    except ValueError as exc:
        print(f"evaluate: error: {exc}", file=sys.stderr)
        return 2
    shortcuts = {"tau": args.tau, "n_components": args.latent_dims, "n_states": args.states}
    for m in methods:
        p = params.setdefault(m, {})
        accepted = method_params(m)
        for key, value in shortcuts.items():
            # A shortcut flag goes to every method that has that hyper-parameter (--latent-dims
            # only to PPCA-IM: n_components means mixture components to gmr).
            if value is not None and key in accepted and (key != "n_components" or m == "ppca_im"):
                p.setdefault(key, value)
    from ..methods import with_position_params
    params = with_position_params(params, methods, args.features)
    t0 = time.perf_counter()
    try:
        names = {}
        trials = load_trials(args.bags, args.features, args.rate, args.include_held_out,
                             args.cm_per_unit, say, names)
    except Exception as exc:  # a folder that is not there, no bags at all
        print(f"evaluate: error: {exc}", file=sys.stderr)
        return 2
    trials = split_single_trials(trials, args.split, say)
    if len(trials) < 2:
        print(f"evaluate: error: {len(trials)} usable trial(s); cross-validation needs 2",
              file=sys.stderr)
        return 2
    from .feature_flags import feature_options_from
    options = feature_options_from(args)
    if (args.partner_relative or args.contact_adapt) and options.get("velocity"):
        # the contact model finds the partner-relative channels as the second half of B
        print("evaluate: error: --partner-relative/--contact-adapt cannot be combined with "
              "--velocity", file=sys.stderr)
        return 2
    contact_model = (({} if args.reach_radius_m is None
                      else {"contact_threshold_m": args.reach_radius_m})    # the same radius
                     if args.contact_adapt else None)
    if args.contact_adapt is None:
        contact_model = _contact_default(trials, args, options, names, say)
    if options and args.features != "positions":
        print(f"evaluate: error: {sorted(options)} need --features positions", file=sys.stderr)
        return 2
    from .feature_flags import tune_feature_candidates
    choices = tune_feature_candidates(args, options)
    factories = None
    if args.tune is not None:
        from ..recalibration import calibration_params
        from ..tuning import tuned_factories
        if args.dask_scheduler and args.jobs != 1:
            say(f"[evaluate] --jobs {args.jobs} unused: with --dask-scheduler each fold's "
                f"tuning runs in that fold's task")
        factories = tuned_factories(args.tune or methods, params=params,
                                    n_jobs=1 if args.dask_scheduler else args.jobs,
                                    features=args.features, window=args.window,
                                    hysteresis=args.hysteresis, seed=args.seed,
                                    contact_model=contact_model,
                                    calibration=(calibration_params(args.features)
                                                 if options.get("recalibrate") else None))
    if pairs or args.partner_relative or args.contact_adapt or options.get("partner_in_my_frame"):
        from ..contact_metrics import check_world, resolve_pairs
        try:
            for tr in trials:
                check_world(tr.name, tr.world)
                resolve_pairs(pairs, tr.world, tr.name)
        except ValueError as exc:
            print(f"evaluate: error: {exc}", file=sys.stderr)
            return 2
    try:
        run = evaluate
        if choices is not None:         # --tune-features: the options chosen inside each fold
            from functools import partial

            from ..feature_choice import evaluate_choosing_features
            run = partial(evaluate_choosing_features, candidates=choices)
        res = run(trials, methods, features=args.features, group_by=args.group_by,
                       rate=args.rate, params=params, window=args.window,
                       hysteresis=args.hysteresis, seed=args.seed, progress=say,
                       feature_options=options,
                       joint_names=((names.get("a"), names.get("b"))
                                    if options or args.lookalike_evidence or choices else None),
                       factories=factories,
                       lookahead_s=args.lookahead_s,
                       contact=pairs, reach_radius_m=args.reach_radius_m,
                       partner_relative=args.partner_relative,
                       contact_model=contact_model, scheduler=args.dask_scheduler,
                       lookalike_evidence={} if args.lookalike_evidence else None)
    except Exception as exc:  # reported in one line, never a traceback
        print(f"evaluate: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    n_b = len(res["behaviors"])
    feats = args.features + (f" ({', '.join(sorted(options))})" if options else "")
    print(f"\n{res['split'].capitalize()} over {len(trials)} trials of {n_b} behaviours, "
          f"{len(res['folds'])} folds, {feats} ({time.perf_counter() - t0:.0f} s)")
    print_table(res, args.features)
    for f in res["folds"]:
        for m, t in f.get("tuning", {}).items():
            print(f"tuned on fold {f['fold']}: {m} {t['chosen']} ({t['rmse_cm']:.2f} cm inner CV)")
    if pairs:
        print_contact(res)
    if args.lookalike_evidence:
        print_evidence(res)
    for e in res["errors"]:
        print(f"failed: fold {e['fold']} {e['method']}: {e['error']}")
    if args.json:
        out = json_figures(res, names.get("a"))
        if "lookahead_s" in res:
            out["lookahead_s"], out["lookahead_frames"] = res["lookahead_s"], res["lookahead_frames"]
        if pairs:
            out["contact_radius"] = res["contact_radius"]
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1, default=str)
    if args.csv:
        fields = ["method", "behavior", "rmse_cm", "rmse_rad", "recognition", "decision_s",
                  "trials"]
        with open(args.csv, "w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            wr.writeheader()
            for m, s in res["methods"].items():
                for b, v in [("all", s)] + list(res["per_behavior"][m].items()):
                    wr.writerow(dict(v, method=m, behavior=b))
    return 0


if __name__ == "__main__":
    sys.exit(main())
