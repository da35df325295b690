"""The look-alike evidence recogniser (:mod:`interaction_learning.lookalike_evidence`) inside
:func:`interaction_learning.evaluation.evaluate` (``lookalike_evidence``): its view of each
trial, its fit on a fold's training trials and its recognition beside a method's eq. 4
selection on a test trial. No rclpy.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .scoring import recognition

__all__ = ["evidence_recognizer", "evidence_views", "evidence_fold", "evidence_recognition"]


def evidence_recognizer(cfg):
    """An unfitted :class:`~interaction_learning.lookalike_evidence.EvidenceRecognizer` of
    ``cfg.lookalike_evidence`` (its hyper-parameters; window, hysteresis and rate default to
    the evaluation's, so it selects as eq. 4 does)."""
    from .lookalike_evidence import EvidenceRecognizer
    params = dict({"window": cfg.window, "hysteresis": cfg.hysteresis, "rate": cfg.rate},
                  **cfg.lookalike_evidence)
    return EvidenceRecognizer(**params)


def evidence_views(trials, cfg) -> tuple:
    """([per trial: the trial with B the partner's own joints only (no partner-relative
    channels), its group the cross-fitting's (its name when it has none)], the partner's joint
    names: cfg.joint_names' second, else the first trial's world["B_joints"])."""
    if cfg.features != "positions":
        raise ValueError("lookalike_evidence: needs features 'positions' (the partner's joints "
                         "in their own body frame)")
    evidence_recognizer(cfg)                    # its hyper-parameters checked before any fold
    names = cfg.joint_names[1] if cfg.joint_names and cfg.joint_names[1] else None
    if names is None:
        world = trials[0].world or {}
        names = world.get("B_joints")
    if not names:
        raise ValueError("lookalike_evidence: needs the partner's joint names (joint_names or "
                         "the trials' world['B_joints'])")
    n = 3 * len(names)
    if trials[0].B.shape[1] < n:
        raise ValueError(f"lookalike_evidence: the partner has {trials[0].B.shape[1]} values per "
                         f"frame, fewer than its {len(names)} joints x 3")
    return ([dataclasses.replace(tr, B=tr.B[:, :n],
                                 group=tr.group if tr.group is not None else tr.name)
             for tr in trials], tuple(names))


def evidence_fold(plan, train, test, log, fold) -> dict | None:
    """The recogniser fitted on the fold's training trials (their groups): {"level",
    "cross_fitted", "classes", "trials": {test index: (per-frame probabilities, its window
    and hysteresis selection)}}; None (said) when it cannot be fitted."""
    try:
        rec = evidence_recognizer(plan.cfg).fit([plan.evidence[j] for j in train],
                                                 joint_names=plan.evidence_names)
    except ValueError as exc:
        log(f"[evaluate] fold {fold}: the look-alike evidence failed ({exc}); skipped")
        return None
    out = {}
    for i in test:
        lp = rec.predict_log_proba(plan.evidence[i].B)
        out[i] = (np.exp(lp), rec.select_log_proba(lp))
    return {"level": rec.confidence_level_, "cross_fitted": rec.cross_fitted_,
            "classes": list(rec.classes_), "trials": out}


def evidence_recognition(ev, meth, i, sel, scored, cfg) -> tuple:
    """(recognition of the evidence alone, of the combination: the evidence's own pick where it
    is confident, else the method's ``sel``) on test trial ``i`` as scored."""
    from .lookalike_evidence import combine_picks
    proba, own = ev["trials"][i]
    classes, sl, truth = ev["classes"], scored.active_slice(), scored.behavior
    mixed = combine_picks(proba, ev["level"], np.asarray(sel), classes, meth.behaviors)
    return (recognition(own, classes, truth, sl, cfg.rate),
            recognition(mixed, classes, truth, sl, cfg.rate))
