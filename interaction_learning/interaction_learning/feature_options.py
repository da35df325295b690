"""The ``feature_options`` of model files and of the ``train`` / ``evaluate`` flags: what each
key is, their check, and the position defaults of the command-line tools
(:mod:`interaction_learning.features` re-exports them: its :class:`~.features.FeatureTransform`
reads them). No rclpy.
"""
from __future__ import annotations

import numpy as np

__all__ = ["FEATURE_OPTIONS", "check_feature_options", "feature_channels",
           "DEFAULT_POSITION_OPTIONS"]

# The measured effect of each choice is in doc/new_partners.md; ``feature_options``
# (model files, evaluate / train flags) selects them. Absent options = the body-frame metres
# of interaction_learning.features, unchanged.

# The keys of ``feature_options`` this module owns (model files, evaluate / train flags):
# booleans selecting the transform, and what training recorded for the run-time mapping.
FEATURE_OPTIONS = {"size_normalised": bool, "velocity": bool, "rest_relative": bool,
                   "size_a": float, "rest_a": list,
                   # the rest posture per side: the controlled person's own rest subtracted
                   # from A and added back to the answer / the partner's subtracted from B
                   # (rest_relative = both)
                   "rest_own": bool, "rest_partner": bool,
                   # the model's partner input is the partner in the controlled person's body
                   # frame (where their hands are relative to mine), not in their own frame:
                   # B's partner-relative half, transformed (needs both people in one frame)
                   "partner_in_my_frame": bool,
                   # what training's size measurement found (:func:`~.body_measures.measure_size`): the
                   # segments that agreed, those left out, how many people were left unscaled
                   "size_report": dict,
                   # what training's rest estimate found (:func:`~.body_measures.measure_rest`): per side the
                   # people whose rest was refused (not still, or no frames before the
                   # interaction) and why; ``rest_b``: the trained partners' mean rest (J*3),
                   # a refused partner's rest at run time (with rest_partner)
                   "rest_report": dict, "rest_b": list,
                   # a joint the selected behaviour does not use stays where the controlled
                   # person holds it (their own rest): the joints whose displacement from the
                   # rest has an RMS under hold_idle_m m over a behaviour's training active
                   # frames; idle_joints {behaviour: [joint names]} what training found
                   "hold_idle_m": float, "idle_joints": dict,
                   # the model's answers recalibrated per selected behaviour on cross-fitted
                   # answers to the training groups' partners
                   # (interaction_learning.recalibration; 3 groups or more); recalibration:
                   # what training found (on, groups, folds, or the reason it is off)
                   "recalibrate": bool, "recalibration": dict,
                   # B also holds the partner in the controlled person's frame
                   # (:func:`~.features.with_partner_relative`), read by the contact model.
                   "partner_relative": bool,
                   # with partner_relative: the trained controlled people's mean body-frame
                   # origin (pelvis) height above the floor, m; the live robot view's scale
                   # reference (interaction_learning.robot_view)
                   "controlled_height": float}
_TRANSFORM_KEYS = ("size_normalised", "velocity", "rest_relative", "rest_own", "rest_partner",
                   "partner_in_my_frame")


def check_feature_options(options, where="feature_options") -> dict:
    """The validated options dict (unknown keys, wrong types: ValueError naming ``where``)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"{where} must be an object, got {type(options).__name__}")
    out = {}
    for k, v in options.items():
        if k not in FEATURE_OPTIONS:
            raise ValueError(f"{where}: unknown option {k!r} (known: {sorted(FEATURE_OPTIONS)})")
        want = FEATURE_OPTIONS[k]
        ok = (isinstance(v, bool) if want is bool else
              isinstance(v, dict) if want is dict else
              isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v > 0
              if want is float else
              isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                          and np.isfinite(x) for x in v))
        if not ok:
            what = {bool: "true or false", float: "a positive number",
                    list: "a list of finite numbers", dict: "an object"}[want]
            raise ValueError(f"{where}: {k} must be {what}, got {v!r:.40}")
        out[k] = v
    if out.get("hold_idle_m") and not (out.get("rest_own") or out.get("rest_relative")):
        raise ValueError(f"{where}: hold_idle_m needs rest_own (a held joint stays at the "
                         f"controlled person's own rest)")
    if out.get("partner_relative") and out.get("velocity"):
        # The contact model finds the partner-relative block as the second half of B; velocity
        # channels would make B three blocks. Velocity is off by default (measured worse).
        raise ValueError(f"{where}: partner_relative (the contact model's channels) cannot be "
                         f"combined with velocity")
    return out


def feature_channels(options) -> int:
    """How many values per partner joint coordinate the library's B holds (2 with velocity
    channels, 2 with the partner-relative block)."""
    o = check_feature_options(options)
    return (2 if o.get("velocity") else 1) * (2 if o.get("partner_relative") else 1)


# What ``train`` / ``evaluate`` / ``evaluate_real.py`` use for ``--features positions`` unless
# told otherwise (``--no-rest-own``, ``--no-size-normalised``, ``--hold-idle 0``,
# ``--no-recalibrate``; ``--no-rest-relative`` turns both rest sides off): the options the
# development protocol keeps (doc/new_partners.md: each is no worse on any development set,
# KTH and CMU included). The partner's rest and the partner in my frame are off: worse on
# some set. The library functions (``evaluation.evaluate``, ``train_from_bags``,
# :class:`FeatureTransform`) keep "off" as their own default.
DEFAULT_POSITION_OPTIONS = {"rest_own": True, "size_normalised": True, "hold_idle_m": 0.1,
                            "recalibrate": True}
