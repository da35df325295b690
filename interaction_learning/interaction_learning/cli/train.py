"""Train an interaction-model library offline from demonstration bags.

    ros2 run interaction_learning train BAG_OR_FOLDER... --out MODEL_FILE [--algorithm NAME]
    ros2 run interaction_learning train --behavior punch=bags/p1 --behavior kick=bags/k1 --out m.npz

Bags follow the topic convention of bvh_to_bag (opponent on /human/joint_states, demonstrator on
/demonstrator/joint_states, behaviour label on /demonstration/info). Trials marked held_out in a
manifest.json beside the bags are left out unless --include-held-out is given. The model file is
written only when training succeeded, atomically. The algorithms and their options come from
the model registry (interaction_learning.models); an option applies to the algorithms that have
that parameter, and giving one the chosen algorithm lacks is an error. With ``--features
positions`` the person-invariant features are on by default (the controlled person's own rest
+ size-normalised, interaction_learning.features.DEFAULT_POSITION_OPTIONS; recorded in the model file's
``feature_options``, applied again at run time); ``--no-rest-relative --no-size-normalised``
gives the plain body-frame metres. The contact model (``--contact-adapt``) is on by default
where it applies: position features, every bag with both people in one world frame (its info
``shared_frame``) and contact in the demonstrations; the output says so (which joints meet, on
how many frames) or why it is off; ``--no-contact-adapt`` leaves it out (doc/contact.md).
``--lookalike-evidence`` (positions) also fits the look-alike evidence recogniser
(interaction_learning.lookalike_evidence) on the bags, its confidence level cross-fitted over
the bags' groups (refused with fewer than two), and stores it in the model file; the engine
reports its pick beside eq. 4's, which still drives the response.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import os
import sys
import time
from .args import ArgumentParser, StoreWithDeprecatedAlias, number, output_file
from .feature_flags import add_feature_option_flags, add_tune_features_flag, feature_options_from
from .feature_flags import tune_feature_candidates


def _algorithm_params():
    """{flag: (dest, Param, [algorithm names having it])} over every registered algorithm."""
    from ..models import algorithm_names, get_algorithm
    flags = {}
    for name in algorithm_names():
        for p in get_algorithm(name).PARAMS:
            entry = flags.setdefault(p.cli_flag, (p.name, p, []))
            if entry[0] != p.name:
                raise RuntimeError(f"flag {p.cli_flag} means {entry[0]} and {p.name}")
            entry[2].append(name)
    return flags


def _converter(p):
    def convert(text):
        try:
            return p.parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return convert


def _add_param(group, p, dest, owners, defaults=None):
    """One option from a Param; ``defaults`` {algorithm: default} when they differ."""
    if defaults and len(set(map(repr, defaults.values()))) > 1:
        d = ", ".join(f"{a} {v}" for a, v in defaults.items())
    else:
        d = "auto" if p.default is None else p.default
    extra = f" [{'/'.join(owners)}]" if owners else ""
    choices = f" ({'|'.join(p.choices)})" if p.choices else ""
    group.add_argument(p.cli_flag, dest=dest, type=_converter(p), default=None,
                       metavar=p.kind.upper() if not p.choices else None,
                       help=f"{p.help}{choices}; default {d}{extra}".replace("%", "%%"))


def parse_grid(items, cls):
    """--tune-grid PARAM=V1,V2 words -> {param: [values]} checked by the algorithm's Params."""
    grid = {}
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not values:
            raise ValueError(f"--tune-grid {item!r}: expected PARAM=V1,V2,...")
        p = cls.param(name.strip())
        grid[p.name] = [p.check(p.parse(v)) for v in values.split(",")]
    return grid


def build_parser():
    from ..bagio import DEMONSTRATOR_TOPIC, OPPONENT_TOPIC
    from ..contract import MODEL_RATE_HZ
    from ..library import SELECTION_PARAMS
    from ..models import DEFAULT_ALGORITHM, algorithm_names, get_algorithm
    ap = ArgumentParser(prog="train", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="*", help="bag folders or folders of bags (labels from the bags)")
    ap.add_argument("--behavior", action="append", default=[], metavar="NAME=BAG",
                    help="bag (or folder) with an explicit behaviour label; repeatable")
    ap.add_argument("--out", required=True, type=output_file,
                    help="model library file to write (.npz)")
    ap.add_argument("--algorithm", choices=algorithm_names(), default=DEFAULT_ALGORITHM,
                    help=", ".join(f"{n} ({get_algorithm(n).title})" for n in algorithm_names())
                    + f" (default {DEFAULT_ALGORITHM})")
    ap.add_argument("--opponent-topic", default=OPPONENT_TOPIC, help="partner's topic in the bags")
    ap.add_argument("--demonstrator-topic", default=DEMONSTRATOR_TOPIC,
                    help="demonstrator's topic in the bags")
    ap.add_argument("--rate", type=number(float, 0, 1000, low_open=True, what="--rate"), default=MODEL_RATE_HZ,
                    help=f"model rate, Hz (default {MODEL_RATE_HZ:g}, the paper's); recorded in the "
                    "model file, ingestion at run time follows it")
    ap.add_argument("--features", choices=["angles", "positions"], default="angles",
                    help="angles: the 54 canonical joint angles (rad, /human/joint_states); "
                         "positions: each person's 3-D joints in their own body frame (m, "
                         "/human/skeleton; see interaction_learning.features) (default angles)")
    group = ap.add_argument_group("algorithm options (from the model registry)")
    for flag, (dest, p, owners) in _algorithm_params().items():
        defaults = {a: get_algorithm(a).param(dest).default for a in owners}
        _add_param(group, p, "param_" + dest, owners, defaults)
    sel = ap.add_argument_group("behaviour selection")
    for p in SELECTION_PARAMS:
        _add_param(sel, p, "sel_" + p.name, [])
    ap.add_argument("--max-abs-angle", type=number(float, 0, 1e6, what="--max-abs-angle"), default=None, metavar="RAD",
                    help="plausibility limit of a recorded angle (default 4 pi; 0: none): a bag "
                         "with larger values (degrees, 1e15) is refused")
    ap.add_argument("--include-held-out", action="store_true",
                    help="also train on trials a manifest marks held_out")
    add_feature_option_flags(ap)
    tune = ap.add_argument_group("hyper-parameters by inner cross-validation "
                                 "(interaction_learning.tuning)")
    tune.add_argument("--tune", action=argparse.BooleanOptionalAction, default=False,
                      help="choose the algorithm's model size by inner cross-validation over the "
                           "bags' groups (persons / pairs; else blocks of trials) on a bounded "
                           "grid, then refit; the choice and its score go into the model file "
                           "(default --no-tune: the fixed values)")
    add_tune_features_flag(tune, "by leave-one-group-out cross-validation of the algorithm over "
                                 "the bags' groups (two or more), then train with the best; "
                                 "printed and recorded in the model file (provenance.feature_choice)")
    tune.add_argument("--tune-grid", action="append", default=[], metavar="PARAM=V1,V2,...",
                      help="grid of one parameter (repeatable; default the algorithm's grid in "
                           "tuning.DEFAULT_GRIDS)")
    tune.add_argument("--tune-folds", type=number(int, 2, 100, what="--tune-folds"), default=3,
                      help="inner folds at most (default 3)")
    tune.add_argument("--jobs", type=number(int, -1, 1000, what="--jobs"), default=1,
                      help="joblib workers for the inner cross-validation (-1: every core; the "
                           "result is identical to a serial run)")
    tune.add_argument("--dask-scheduler", metavar="ADDRESS", default=None,
                      help="run the --tune grid's fits on this Dask cluster (e.g. "
                           "tcp://HOST:8786) instead of --jobs local workers; the same choice")
    con = ap.add_argument_group("task-space contact (positions, both people in one "
                                "world frame; doc/contact.md)")
    con.add_argument("--partner-relative", action="store_true",
                     help="also give the model the partner's joints in the controlled person's "
                          "body frame (where the partner is relative to the robot's part); "
                          "recorded as feature_options partner_relative, computed live by "
                          "skeleton_ingest from the partner's frame in the robot's")
    con.add_argument("--contact-adapt", action=argparse.BooleanOptionalAction, default=None,
                     help="learn the contact-aware response (interaction_learning.contact."
                          "ContactModel: which controlled joint meets which partner joint, the "
                          "learned placement, the contact phases, within --contact-threshold) and "
                          "store it in the model file; implies --partner-relative. Default: on "
                          "where it applies (position features, every bag with both people in "
                          "one world frame, i.e. its info shared_frame, and contact in the "
                          "demonstrations), said in the output with the reason when off; "
                          "--no-contact-adapt: off")
    con.add_argument("--contact-threshold", "--contact-radius", dest="contact_threshold_m",
                     action=StoreWithDeprecatedAlias, deprecated=("--contact-radius",),
                     type=number(float, 0, 10, low_open=True, what="--contact-threshold"),
                     default=None, metavar="M",
                     help="learning threshold of --contact-adapt, metres (default 0.10): a "
                          "demonstration frame is in contact when the pair is within it "
                          "(--contact-radius: its deprecated former name)")
    ap.add_argument("--lookalike-evidence", action="store_true",
                    help="also fit the look-alike evidence recogniser (interaction_learning."
                         "lookalike_evidence; positions) on the bags, its confidence level "
                         "cross-fitted over the bags' groups (at least two), and store it in the "
                         "model file: the engine reports its pick beside eq. 4's, which still "
                         "drives the response")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    return ap


def fit_lookalike_evidence(data, params, window, hysteresis, rate, say):
    """The look-alike evidence recogniser fitted on the training set's raw partners (their own
    joints), its confidence cross-fitted over the bags' groups; TrainingError when it cannot
    be (fewer than two groups, or none that can be left out with every behaviour kept)."""
    from types import SimpleNamespace
    from ..lookalike_evidence import EvidenceRecognizer
    if data.features != "positions":
        raise TrainingError("--lookalike-evidence needs --features positions (the partner's "
                            "joints in their own body frame)")
    n = 3 * len(data.joint_names_b)
    trials = [SimpleNamespace(B=B[:, :n], behavior=b, active=m.active, group=m.group)
              for b, ts in data.demos.items() for (_, B), m in zip(ts, data.meta[b])]
    groups = sorted({t.group for t in trials})
    if len(groups) < 2:
        raise TrainingError(f"--lookalike-evidence needs bags of at least two groups (the bags' "
                            f"info 'group', else each bag's name) to cross-fit its confidence "
                            f"level by leaving one group out; these bags are all {groups}")
    try:
        rec = EvidenceRecognizer(**dict({"window": window, "hysteresis": hysteresis, "rate": rate},
                                        **(params or {})))
        rec.fit(trials, joint_names=data.joint_names_b)
    except ValueError as exc:
        raise TrainingError(f"--lookalike-evidence: {exc}") from None
    if not rec.cross_fitted_:
        raise TrainingError("--lookalike-evidence: no group can be left out with every "
                            "behaviour still in the rest, so its confidence level cannot be "
                            f"cross-fitted (groups {groups})")
    say(f"[train] look-alike evidence: confidence level {rec.confidence_level_:.2f} (cross-fitted "
        f"over {len(groups)} groups: {100 * rec.held_out_accuracy_:.0f} % of "
        f"{rec.held_out_frames_} held-out frames right overall), {rec.n_frames_} training frames")
    return rec


def contact_blocker(features, feature_options=None):
    """Why the contact model cannot apply to these features (None: it can)."""
    if features != "positions":
        return "angle features (it needs --features positions, both people in one world frame)"
    if (feature_options or {}).get("velocity"):
        return "--velocity (the contact model reads the partner-relative half of B)"
    return None


def contact_pairs_of(cm, demos) -> list:
    """[(behaviour, controlled joint, partner joint, contact frames)] of a fitted
    :class:`~interaction_learning.contact.ContactModel` over its training ``demos``."""
    return [(cm.behaviors_[h], int(j), int(k),
             int(round(cm.priors_[i] * sum(len(A) for A, _ in demos[cm.behaviors_[h]]))))
            for i, (h, (j, k)) in enumerate(zip(cm.behavior_, cm.pairs_all_))]


def contact_found(demos, threshold_m=None) -> list:
    """:func:`contact_pairs_of` the pairs a contact model finds in ``demos`` {behaviour: [(A
    metres, B with the partner-relative channels)]} (its discovery on the demonstrators' real
    joints, in contact within ``threshold_m``, default the model's); [] when they contain no
    contact."""
    from ..contact import ContactModel
    cm = ContactModel(**({} if threshold_m is None else {"contact_threshold_m": threshold_m}))
    return contact_pairs_of(cm.fit(demos, behaviors=sorted(demos)), demos)


def contact_default(demos, not_shared, n_bags, joint_names, say, threshold_m=None, who="train"):
    """The contact model by default: ({} or {"contact_threshold_m": t} = on, None = off) and why it
    is off (``threshold_m``: the learning threshold, m).
    On when no bag lacks one world frame (``not_shared``: those that do, of ``n_bags``) and
    the ``demos`` {behaviour: [(A metres, B with the partner-relative channels)]} contain
    contact; said on ``say`` with ``joint_names`` = (controlled, partner)."""
    from ..contact import DEFAULT_RADIUS
    if not_shared:
        return None, (f"{len(not_shared)} of {n_bags} bags do not have both people in one world "
                      f"frame (their info says shared_frame false), e.g. {not_shared[0]}")
    found = contact_found(demos, threshold_m)
    if not found:
        return None, (f"no contact in the demonstrations (no controlled joint within "
                      f"{DEFAULT_RADIUS if threshold_m is None else threshold_m:g} m of a partner joint in "
                      f"at least half of a behaviour's demonstrations)")
    a, b = joint_names
    say(f"[{who}] contact model on: the bags share one world frame and the demonstrations "
        f"contain contact (" + "; ".join(f"{beh}: {a[j]} meets {b[k]} on {n} frames"
                                         for beh, j, k, n in found)
        + "); --no-contact-adapt to leave it out")
    return {} if threshold_m is None else {"contact_threshold_m": threshold_m}, None


class TrainingError(RuntimeError):
    """Training failed (a bad bag, bad parameters, a failed fit); no model was written."""


def choose_feature_options(data, algorithm, params, selection, candidates, say):
    """(the candidate feature options with the lowest leave-one-group-out RMSE of ``algorithm``
    over the training set's groups, {"candidates", "inner_rmse_cm", "index"})
    (:func:`feature_choice.inner_choice`). Scored on the model alone (the partner in their own
    frame: a contact model is fitted afterwards, as with ``--tune``); TrainingError with fewer
    than two groups."""
    from ..evaluation import EvaluationConfig, Trial
    from ..feature_choice import inner_choice
    from ..features import own_channels
    trials = [Trial(beh, A, own_channels(B) if data.partner_relative else B, f"{beh}{i}",
                    m.group, m.active)
              for beh in data.demos
              for i, ((A, B), m) in enumerate(zip(data.demos[beh], data.meta[beh]))]
    cfg = EvaluationConfig(features=data.features, params={algorithm: dict(params or {})},
                           joint_names=(tuple(data.joint_names_a), tuple(data.joint_names_b)),
                           **(selection or {}))
    picked = inner_choice(trials, [algorithm], candidates, cfg, lambda line: say(f"[train] {line}"))
    if picked is None:
        groups = len({t.group for t in trials if t.group is not None})
        raise TrainingError(f"--tune-features: the bags have {groups} group(s); choosing "
                            "the features needs two or more to leave one out")
    best, scores = picked[algorithm]
    say(f"[train] feature options chosen: {candidates[best]} (inner RMSE "
        + " / ".join(f"{v:.2f}" for v in scores) + " cm)")
    return dict(candidates[best]), {"candidates": list(candidates), "inner_rmse_cm": scores,
                                    "index": best}


def train_from_bags(bags=(), out=None, algorithm=None, params=None, selection=None, labelled=(),
                    rate=None, include_held_out=False, opponent_topic=None, demonstrator_topic=None,
                    say=None, features="angles", command="", max_abs_angle=None,
                    feature_options=None, tune=False, tune_grid=None, tune_folds=3, jobs=1,
                    partner_relative=False, contact=None, scheduler=None, auto_contact=False,
                    lookalike_evidence=None, feature_choices=None):
    """Read the bags, fit ``algorithm`` with ``params`` (and the selection parameters), write
    the model file ``out`` atomically; returns (library, metadata, training set). ``say(line)``
    gets progress lines. Raises :class:`TrainingError` with the message the CLI prints.
    ``feature_options``: person-invariant position features (features.FeatureTransform);
    ``tune``: choose the model size by :class:`tuning.InteractionModelCV` (``tune_grid``,
    ``tune_folds``, ``jobs``, or the Dask cluster ``scheduler``) over the bags' groups;
    recorded in the provenance.
    ``partner_relative``: B also holds the partner in the controlled person's frame (positions,
    shared world frame); ``contact``: a dict of :class:`contact.ContactModel` arguments (implies
    ``partner_relative``): the library's contact model, fitted and saved with it;
    ``auto_contact`` (with ``contact`` None; the command line's default): the contact model
    where it applies (:func:`contact_default`), said either way. ``lookalike_evidence``: a dict
    of the look-alike evidence recogniser's hyper-parameters ({}: its defaults, the library's
    window and hysteresis): fitted (:func:`fit_lookalike_evidence`) and saved with the library.
    ``feature_choices``: candidate feature options; the one of the lowest leave-one-group-out
    RMSE of ``algorithm`` over the bags' groups replaces ``feature_options``
    (:func:`choose_feature_options`)."""
    from ..bagio import DEMONSTRATOR_TOPIC, OPPONENT_TOPIC, BagError
    from ..cluster import ClusterError
    from ..contract import MODEL_RATE_HZ
    from ..dataset import held_out_bags, load_training_set
    from ..library import InteractionLibrary
    from ..model_io import save_library
    from ..models import DEFAULT_ALGORITHM, get_algorithm
    say = say or (lambda line: None)
    rate = MODEL_RATE_HZ if rate is None else rate
    if feature_options and features != "positions":
        raise TrainingError(f"feature options {sorted(feature_options)} need --features positions")
    auto, why_off = bool(auto_contact) and contact is None, None
    if auto:
        why_off = contact_blocker(features, feature_options)
        auto = why_off is None
    partner_relative = bool(partner_relative or contact is not None)
    # the model's partner input in the controlled person's frame: read from B's second half
    in_my_frame = bool((feature_options or {}).get("partner_in_my_frame"))
    if (partner_relative or in_my_frame) and features != "positions":
        raise TrainingError("--partner-relative and --contact-adapt need --features positions "
                            "(joints in a world frame)")
    if partner_relative and (feature_options or {}).get("velocity"):
        raise TrainingError("--partner-relative/--contact-adapt cannot be combined with "
                            "--velocity (the contact model reads B's second half)")
    try:
        exclude = set() if include_held_out else held_out_bags(list(bags) + [b for _, b in labelled])
        data = load_training_set(bags, labelled, rate, opponent_topic or OPPONENT_TOPIC,
                                 demonstrator_topic or DEMONSTRATOR_TOPIC, exclude,
                                 lambda k, n, bag, beh, T: say(f"[train] read {k}/{n} {bag} ({beh}, {T} frames)"),
                                 features=features,
                                 partner_relative=("auto" if auto and not (partner_relative or in_my_frame)
                                                   else partner_relative or in_my_frame),
                                 **({} if max_abs_angle is None else {"max_abs_angle": max_abs_angle}))
    except (BagError, OSError) as exc:
        raise TrainingError(str(exc)) from None
    if auto:
        contact, why_off = contact_default(data.demos, data.not_shared, data.n_trials,
                                           (data.joint_names_a, data.joint_names_b), say)
        if contact is None and not partner_relative and data.partner_relative:
            from ..features import own_channels            # the check's channels go again
            data.demos = {b: [(A, own_channels(B)) for A, B in ts] for b, ts in data.demos.items()}
            data.controlled_heights, data.partner_relative = [], False
        partner_relative = bool(partner_relative or contact is not None)
    if why_off:
        say(f"[train] contact model off: {why_off}")
    if data.excluded:
        say(f"[train] left out {len(data.excluded)} held-out trials (manifest); "
            f"--include-held-out to use them")
    from ..features import own_channels, transform_demos
    algorithm = algorithm or DEFAULT_ALGORITHM
    feature_choice = None
    if feature_choices:
        feature_options, feature_choice = choose_feature_options(
            data, algorithm, params, selection, feature_choices, say)
    try:
        # partner_relative: the partner-relative half of B passes the transform in metres
        demos, recorded, a_maps = transform_demos(
            data.demos, dict(feature_options or {}, **({"partner_relative": True} if partner_relative else {})),
            data.joint_names_a, data.joint_names_b, return_maps=True,
            actives={b: [m.active for m in data.meta[b]] for b in data.demos})
        groups = {b: [m.group for m in data.meta[b]] for b in demos}
        if partner_relative or in_my_frame:
            import numpy as np
            recorded = dict(recorded, controlled_height=float(np.mean(data.controlled_heights)),
                            **({"partner_relative": True} if partner_relative else {}))
        if "size_report" in recorded:
            from ..features import describe_size_report
            for who, rep in recorded["size_report"].items():
                say("[train] " + describe_size_report(rep, f"the {who} people"))
        if "rest_report" in recorded:
            from ..features import describe_rest_report
            for who, rep in recorded["rest_report"].items():
                say("[train] " + describe_rest_report(rep, f"the {who} people"))
        if recorded:
            shown = {k: ("..." if k in ("rest_a", "rest_b", "size_report", "rest_report") else v)
                     for k, v in recorded.items()}
            say(f"[train] feature options {shown}")
        tuning = None
        if tune:
            from ..tuning import InteractionModelCV
            sel = selection or {}
            cv = InteractionModelCV(algorithm, grid=tune_grid or None, params=params,
                                    max_folds=tune_folds, n_jobs=jobs, scheduler=scheduler,
                                    window=sel.get("window", 10), hysteresis=sel.get("hysteresis", 2.0),
                                    features=data.features, progress=say)
            # the grid is scored on the model alone (its half of B); the contact model is
            # fitted once below, with the chosen size
            cv_demos = demos if contact is None else {
                b: [(A, own_channels(B)) for A, B in ts] for b, ts in demos.items()}
            cv.fit(cv_demos, groups, {b: [m.active for m in data.meta[b]] for b in demos})
            params = dict(params or {}, **cv.best_params_)
            tuning = cv.tuning_record()
        contact_model = calibration = None
        if contact is not None:
            from ..contact import ContactModel
            contact_model = ContactModel(**contact)
        if (feature_options or {}).get("recalibrate"):
            from ..recalibration import ResponseCalibration, calibration_params
            calibration = ResponseCalibration(**calibration_params(features))
        lib = InteractionLibrary(get_algorithm(algorithm)(**(params or {})),
                                 contact=contact_model, calibration=calibration, **(selection or {}))
        lib.model.validate_params()
        if lookalike_evidence is not None:          # refused before the long fit
            evidence = fit_lookalike_evidence(data, lookalike_evidence, lib.window,
                                              lib.hysteresis, rate, say)
        lib.fit(demos, progress=lambda line: say(f"[train] {line}"), a_maps=a_maps, groups=groups,
                actives={b: [m.active for m in data.meta[b]] for b in demos})
        if lookalike_evidence is not None:
            lib.evidence = evidence
        if calibration is not None:
            rep = lib.calibration_report_
            if rep["on"]:               # off: the file answers as without the option
                recorded = dict(recorded, recalibrate=True, recalibration=rep)
            say("[train] answers recalibrated on cross-fitted answers to unseen groups "
                f"({rep['groups']} groups, {rep['folds']} folds)" if rep["on"] else
                f"[train] answers not recalibrated: {rep['reason']}")
    except (ValueError, FloatingPointError) as exc:
        raise TrainingError(f"training failed, no model written: {exc}") from None
    except ClusterError as exc:
        raise TrainingError(f"no model written: {exc}") from None
    provenance = {"bags": data.bags, "trials": {k: len(v) for k, v in data.demos.items()},
                  "excluded_held_out": data.excluded, "command": command,
                  "demonstrator_offsets": data.offsets}
    if tuning is not None:
        provenance["tuning"] = tuning
    if feature_choice is not None:
        provenance["feature_choice"] = feature_choice
    if lib.contact is not None:
        found = lib.contact.describe(list(data.joint_names_a), list(data.joint_names_b))
        how = {"groups": "chosen on folds of groups", "repetitions": "default: no groups to "
               "choose it on"}.get(getattr(lib, "contact_folds_", None), "default")
        how = "given" if lib.contact.reg is not None else how
        frames = [n for *_, n in contact_pairs_of(lib.contact, demos)]
        say(f"[train] contact model (radius {lib.contact.contact_threshold_m:g} m, phase regularisation "
            f"{100 * lib.contact.reg_ ** 0.5:.0f} cm std, {how}): "
            + ("; ".join(f"{d['behavior']}: {d['controlled']} meets {d['partner']} ({n} contact "
                         f"frames)" for d, n in zip(found, frames))
               or "no contact pair found in the demonstrations (the model adapts nothing)"))
    try:
        meta = save_library(out, lib, list(data.joint_names_a), list(data.joint_names_b), rate,
                            provenance, features=data.features, feature_options=recorded)
    except (ValueError, OSError) as exc:
        raise TrainingError(f"no model written: {exc}") from None
    return lib, meta, data


def main(argv=None):
    from ..atomic import cleanup_on_signals
    cleanup_on_signals()           # SIGINT/SIGTERM mid-write leave no temporary model file
    ap = build_parser()
    args = ap.parse_args(argv)
    if not args.bags and not args.behavior:
        ap.error("give bags (or folders of bags) and/or --behavior NAME=BAG")
    from ..library import SELECTION_PARAMS
    from ..models import get_algorithm

    cls = get_algorithm(args.algorithm)
    own = {p.name for p in cls.PARAMS}
    params = {}
    for flag, (dest, _, owners) in _algorithm_params().items():
        value = getattr(args, "param_" + dest)
        if value is None:
            continue
        if dest not in own:
            ap.error(f"{flag} is not an option of {args.algorithm} (it is one of {', '.join(owners)})")
        params[dest] = value
    from ..methods import with_position_params
    params = with_position_params({args.algorithm: params}, [args.algorithm],
                                  args.features)[args.algorithm]
    selection = {p.name: getattr(args, "sel_" + p.name) for p in SELECTION_PARAMS
                 if getattr(args, "sel_" + p.name) is not None}
    labelled = []
    for item in args.behavior:
        if "=" not in item:
            ap.error(f"--behavior takes NAME=BAG, got {item!r}")
        name, bag = item.split("=", 1)
        labelled.append((name, bag))
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    if args.contact_threshold_m is not None and not args.contact_adapt:
        ap.error("--contact-threshold is the learning threshold of --contact-adapt; give "
                 "--contact-adapt too")
    options = feature_options_from(args)
    if args.tune_features is not None and args.features != "positions":
        ap.error("--tune-features needs --features positions")
    choices = tune_feature_candidates(args, options)
    if args.partner_relative or args.contact_adapt:
        if args.features != "positions":
            ap.error("--partner-relative and --contact-adapt need --features positions")
        if args.velocity:
            ap.error("--partner-relative/--contact-adapt cannot be combined with --velocity")
    if args.dask_scheduler and not args.tune:
        ap.error("--dask-scheduler runs the --tune grid on a cluster; give --tune too")
    try:
        grid = parse_grid(args.tune_grid, cls)
    except ValueError as exc:
        ap.error(str(exc))
    t0 = time.perf_counter()
    try:
        lib, meta, data = train_from_bags(
            args.bags, args.out, args.algorithm, params, selection, labelled, args.rate,
            args.include_held_out, args.opponent_topic, args.demonstrator_topic, say,
            features=args.features, max_abs_angle=args.max_abs_angle,
            feature_options=options, tune=args.tune, tune_grid=grid,
            tune_folds=args.tune_folds, jobs=args.jobs, scheduler=args.dask_scheduler,
            partner_relative=args.partner_relative, feature_choices=choices,
            contact=(({} if args.contact_threshold_m is None
                      else {"contact_threshold_m": args.contact_threshold_m})
                     if args.contact_adapt else None),
            auto_contact=args.contact_adapt is None,
            lookalike_evidence={} if args.lookalike_evidence else None,
            command="train " + " ".join(argv if argv is not None else sys.argv[1:]))
    except TrainingError as exc:
        print(f"train: error: {exc}", file=sys.stderr)
        return 2
    dt = time.perf_counter() - t0
    t = meta["provenance"].get("tuning")
    if t:
        say(f"[train] tuned: {t['chosen']} ({t['rmse_cm']:.2f} cm over {t['folds']} inner folds)")
    say(f"[train] summary: {cls.title} library {os.path.abspath(args.out)}")
    for h, name in enumerate(lib.behaviors_):
        say(f"[train]   {name:22s} trials {lib.model.n_trials_.get(name, 0):2d}  "
            f"{lib.model.describe_behavior(h)}")
    say(f"[train]   {len(lib.behaviors_)} behaviours, {data.n_trials} trials, {data.n_frames} frames "
        f"at {args.rate:g} Hz, features {data.features}, {dt:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
