"""The evaluated trials: one recorded pair at the model rate (:class:`Trial`), their checks, the
cross-validation splits (leave-one-trial-out or by group) and the feature views every method
sees (person-invariant features fitted per trial, the partner-relative channels).

No rclpy. :mod:`interaction_learning.evaluation` runs the folds over them.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .contact_metrics import check_world, slice_world

__all__ = ["Trial", "check_trials", "split_single_trials", "make_splits"]


@dataclass
class Trial:
    """One test/training trial: A (T, Da) controlled agent, B (T, Db) partner, model rate."""

    behavior: str
    A: np.ndarray
    B: np.ndarray
    name: str = ""
    group: str | None = None
    active: tuple | None = None          # [start, stop) frames of the interaction
    offsets: dict | None = None          # demonstrator's skeleton offsets (angle features)
    cm_per_unit: float = 1.0             # length unit of the offsets, in cm
    world: dict | None = None            # both people in one world frame (contact.world_info)

    def active_slice(self) -> slice:
        T = len(self.A)
        if self.active is None:
            return slice(0, T)
        s, e = int(self.active[0]), int(self.active[1])
        return slice(max(0, min(s, T)), max(0, min(e, T)))


def check_trials(trials, min_frames=2, report=None) -> list:
    """Trials usable for evaluation; each bad one is reported (``report(str)``) and left out."""
    good = []
    dims = None
    for tr in trials:
        why = None
        A, B = np.asarray(tr.A, dtype=np.float64), np.asarray(tr.B, dtype=np.float64)
        if A.ndim != 2 or B.ndim != 2 or len(A) != len(B):
            why = f"A {A.shape} and B {B.shape} are not two frame-aligned 2-D arrays"
        elif len(A) < min_frames:
            why = f"{len(A)} frames, fewer than {min_frames}"
        elif not (np.isfinite(A).all() and np.isfinite(B).all()):
            why = "NaN or inf values"
        elif dims is not None and (A.shape[1], B.shape[1]) != dims:
            why = f"{A.shape[1]}/{B.shape[1]} features where the others have {dims[0]}/{dims[1]}"
        else:
            sl = tr.active_slice()
            if tr.active is not None and sl.stop - sl.start < 1:
                why = f"active range {tuple(tr.active)} is empty inside {len(A)} frames"
        if why:
            if report:
                report(f"[evaluate] skipping trial {tr.name or tr.behavior!r}: {why}")
            continue
        dims = (A.shape[1], B.shape[1])
        tr.A, tr.B = A, B
        good.append(tr)
    return good


def split_single_trials(trials, parts=2, report=None) -> list:
    """A behaviour with a single trial cannot be left out and learned: cut that trial into
    ``parts`` consecutive segments that serve as its trials (reported)."""
    by = {}
    for tr in trials:
        by.setdefault(tr.behavior, []).append(tr)
    out = []
    for name, ts in by.items():
        if len(ts) == 1 and parts > 1 and len(ts[0].A) >= 2 * parts:
            tr = ts[0]
            cuts = np.array_split(np.arange(len(tr.A)), parts)
            if report:
                report(f"[evaluate] {name}: one trial, cut into {parts} segments of "
                       f"~{len(cuts[0])} frames")
            for k, c in enumerate(cuts):
                act = None
                if tr.active is not None:
                    s = max(tr.active[0] - c[0], 0)
                    e = min(tr.active[1] - c[0], len(c))
                    act = (s, e) if e > s else (0, len(c))
                out.append(Trial(name, tr.A[c], tr.B[c], f"{tr.name}#part{k}",
                                 f"{tr.group}#part{k}" if tr.group is not None else f"part{k}",
                                 act, tr.offsets, tr.cm_per_unit,
                                 world=slice_world(tr.world, c)))
        else:
            out.extend(ts)
    return out


def _with_partner_relative(trials) -> list:
    """Copies of ``trials`` whose B carries the partner-relative channels."""
    from .features import with_partner_relative
    out = []
    for tr in trials:
        check_world(tr.name or tr.behavior, tr.world)
        out.append(dataclasses.replace(tr, B=with_partner_relative(
            tr.B, tr.world["A_frame"], tr.world["B_world"])))
    return out


def make_splits(trials, group_by=None) -> list:
    """[(fold name, test indices, train indices)], deterministic. ``group_by=None``:
    leave-one-trial-out; ``"group"``: leave-one-group-out by ``Trial.group`` (trials without a
    group are each their own group)."""
    if group_by is None:
        return [(trials[i].name or f"trial{i}", [i], [j for j in range(len(trials)) if j != i])
                for i in range(len(trials))]
    if group_by != "group":
        raise ValueError(f"group_by must be None or 'group', got {group_by!r}")
    keys = [tr.group if tr.group is not None else f"#{i}" for i, tr in enumerate(trials)]
    folds = []
    for g in dict.fromkeys(keys):
        test = [i for i, k in enumerate(keys) if k == g]
        folds.append((str(g), test, [i for i, k in enumerate(keys) if k != g]))
    return folds


def _feature_views(trials, features, feature_options, joint_names, report=None, rests=None) -> list:
    """Per trial (A the models see, B the models see, answer -> metres of the recorded A);
    with size normalisation ``report(line)`` says which segments were measured and who was
    left unscaled (:func:`features.describe_size_report`), with a rest option whose rest was
    refused (:func:`features.describe_rest_report`). ``rests``: a list to fill with each
    trial's (controlled, partner) :class:`features.RestEstimate`; a refused person's views
    here subtract no rest, each fold replaces them with its training people's mean rest
    (:func:`_fold_views`)."""
    from .features import (AMap, FeatureTransform, describe_rest_report, describe_size_report,
                           interaction_start, rest_report, size_report)
    ft = FeatureTransform.from_options(feature_options)
    if not ft.active:
        return [(tr.A, tr.B, AMap.identity()) for tr in trials]
    if features != "positions":
        raise ValueError(f"feature_options {feature_options} need position features, not {features!r}")
    if joint_names is None:
        raise ValueError("feature_options need joint_names = (controlled joints, partner joints)")
    names_a, names_b = joint_names
    out = []
    for tr in trials:
        start = interaction_start(tr.active, len(tr.A))
        An, back = ft.transform_a(tr.A, names_a, start)     # back: the exact inverse for this person
        out.append((An, ft.transform_b(tr.B, names_b), back))
        if rests is not None and (ft.rest_a or ft.rest_b):
            rests.append((ft.rest_estimate(tr.A, start), ft.rest_estimate(ft.partner_input(tr.B))))
    if rests and report:
        sides = (("the controlled people", ft.rest_a), ("the partners", ft.rest_b))
        for k, (who, on) in enumerate(sides):
            if on:
                report("[evaluate] " + describe_rest_report(rest_report([r[k] for r in rests]), who,
                                                            "their training people's mean rest"))
    if ft.size_normalised and report:
        for who, names, X in (("the controlled people", names_a, [tr.A for tr in trials]),
                              ("the partners", names_b, [ft.partner_input(tr.B) for tr in trials])):
            report("[evaluate] " + describe_size_report(
                size_report([ft.size_estimate(x, names) for x in X]), who))
    return out
