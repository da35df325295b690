"""The person-invariant feature flags ``train`` and ``evaluate`` share (and the real-data
studies): ``--[no-]size-normalised``, the rest sides, ``--partner-in-my-frame``,
``--hold-idle``, ``--[no-]recalibrate``, ``--[no-]velocity``, ``--tune-features``, and the
``feature_options`` they give (:data:`~interaction_learning.features.DEFAULT_POSITION_OPTIONS`
where unset, for positions)."""
from __future__ import annotations

import argparse

__all__ = ["add_feature_option_flags", "add_tune_features_flag", "tune_feature_candidates",
           "feature_options_from"]


def add_feature_option_flags(ap):
    """--[no-]size-normalised / --[no-]rest-own / --[no-]rest-partner / --[no-]rest-relative
    (both sides) / --[no-]partner-in-my-frame / --hold-idle M / --[no-]recalibrate /
    --[no-]velocity (position features only): the
    person-invariant feature options of interaction_learning.features.FeatureTransform. Unset,
    they take :data:`features.DEFAULT_POSITION_OPTIONS` with ``--features positions`` (what
    the development protocol keeps, doc/new_partners.md) and are off for angles."""
    from ..features import DEFAULT_POSITION_OPTIONS
    on = lambda k: "on" if DEFAULT_POSITION_OPTIONS.get(k) else "off"  # noqa: E731
    g = ap.add_argument_group("person-invariant position features (interaction_learning.features)")
    g.add_argument("--size-normalised", action=argparse.BooleanOptionalAction, default=None,
                   help="each person's joints divided by their own size (several segments "
                        "over the first frames, checked against each other; a person whose "
                        "segments disagree is not scaled, and train / evaluate say which "
                        "segments were used), answers rescaled to the controlled person's "
                        f"(default {on('size_normalised')} for positions)")
    g.add_argument("--rest-relative", action=argparse.BooleanOptionalAction, default=None,
                   help="both --rest-own and --rest-partner "
                        f"(default {on('rest_relative')} for positions)")
    g.add_argument("--rest-own", action=argparse.BooleanOptionalAction, default=None,
                   help="the controlled person's own rest posture subtracted from their joints "
                        f"and added back to the answers (default {on('rest_own')} for positions)")
    g.add_argument("--rest-partner", action=argparse.BooleanOptionalAction, default=None,
                   help="the partner's rest posture subtracted from the model's input "
                        f"(default {on('rest_partner')} for positions)")
    g.add_argument("--partner-in-my-frame", action=argparse.BooleanOptionalAction, default=None,
                   help="the model's partner input is the partner in the controlled person's "
                        "body frame (where their hands are relative to mine; both people in one "
                        f"world frame) (default {on('partner_in_my_frame')} for positions)")
    g.add_argument("--hold-idle", type=float, default=None, metavar="M",
                   help="a joint whose displacement from the own rest has an RMS under M m over "
                        "a behaviour's training active frames stays at the controlled person's "
                        "own rest when that behaviour is selected (needs --rest-own; 0: off; "
                        f"default {DEFAULT_POSITION_OPTIONS.get('hold_idle_m', 0)} for positions "
                        "with --rest-own)")
    g.add_argument("--recalibrate", action=argparse.BooleanOptionalAction, default=None,
                   help="the model's answers recalibrated per selected behaviour on its "
                        "cross-fitted answers to the training groups' partners (a shrinkage "
                        "per joint and an offset; needs bags of 3 groups or more, else off and "
                        f"said; interaction_learning.recalibration) (default {on('recalibrate')} "
                        "for positions)")
    g.add_argument("--velocity", action=argparse.BooleanOptionalAction, default=None,
                   help=f"the partner's per-frame velocity as extra input channels (default "
                        f"{on('velocity')} for positions)")


def add_tune_features_flag(group, how):
    """--tune-features [NAME...] (positions): the command line's feature options against the
    alternatives of :data:`feature_choice.FEATURE_CHOICES` (none named: all), chosen ``how``."""
    from ..feature_choice import FEATURE_CHOICES
    group.add_argument("--tune-features", nargs="*", metavar="NAME", default=None,
                       choices=list(FEATURE_CHOICES),
                       help="positions: choose the feature options, the command line's or these "
                            "alternatives ("
                            + ", ".join(f"{k} {v}" for k, v in FEATURE_CHOICES.items())
                            + "; none named: all), " + how)


def tune_feature_candidates(args, options) -> list | None:
    """The candidates of ``--tune-features`` (None when not given)."""
    if args.tune_features is None:
        return None
    from ..feature_choice import feature_candidates
    return feature_candidates(options, args.tune_features)


def feature_options_from(args, features=None) -> dict:
    """The feature options of the parsed flags: the ones given, the rest from
    DEFAULT_POSITION_OPTIONS when ``features`` (default ``args.features``, else positions) is
    positions; with angles only the ones switched on explicitly (an error downstream)."""
    from ..features import DEFAULT_POSITION_OPTIONS
    features = features or getattr(args, "features", "positions")
    out = {}
    for k in ("size_normalised", "rest_relative", "rest_own", "rest_partner",
              "partner_in_my_frame", "velocity", "recalibrate"):
        v = getattr(args, k, None)
        if v is None and k in ("rest_own", "rest_partner") and getattr(args, "rest_relative", None) is False:
            v = False            # --no-rest-relative: no rest on either side unless asked
        if v is None:
            v = features == "positions" and bool(DEFAULT_POSITION_OPTIONS.get(k))
        if v:
            out[k] = True
    hold = getattr(args, "hold_idle", None)
    if hold is None and features == "positions" and (out.get("rest_own") or out.get("rest_relative")):
        hold = DEFAULT_POSITION_OPTIONS.get("hold_idle_m")
    if hold:
        out["hold_idle_m"] = float(hold)
    return out
