"""From demonstration bags to training trials: read, validate, align, resample, group."""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from .contract import MODEL_RATE_HZ
from . import skeleton as sk
from .plausibility import MAX_ABS_ANGLE
from .bagio import (DEMONSTRATOR_TOPIC, OPPONENT_TOPIC, BagError, find_bags,
                    read_demonstration_bag)

__all__ = ["TrainingSet", "TrialInfo", "load_training_set", "read_manifest", "held_out_bags",
           "FEATURES"]

FEATURES = ("angles", "positions")


@dataclass
class TrialInfo:
    """Per-trial metadata, parallel to ``TrainingSet.demos[behavior]``: where the trial came
    from, its group (for leave-one-group-out; the bag's info ``group``, else the bag's name)
    and its active frames [start, stop) on the model-rate grid (the whole trial if unknown)."""
    behavior: str
    bag: str
    group: str
    active: tuple
    n_frames: int


@dataclass
class TrainingSet:
    demos: dict                          # behaviour -> list of (A, B) at the model rate
    bags: dict                           # behaviour -> list of bag paths (same order)
    rate: float
    offsets: dict = field(default_factory=dict)   # behaviour -> demonstrator offsets (first bag)
    excluded: list = field(default_factory=list)  # candidate bags left out (held out)
    features: str = "angles"
    meta: dict = field(default_factory=dict)      # behaviour -> list of TrialInfo (same order)
    joint_names_a: tuple = ()            # controlled agent's joints (angle names for angles)
    joint_names_b: tuple = ()            # observed partner's joints
    # partner_relative: each trial's controlled person's body-frame origin height
    # above the floor, m (contact.controlled_height), same order as trials()
    controlled_heights: list = field(default_factory=list)
    # whether B holds the partner-relative channels (with partner_relative="auto": only when
    # every bag shares one world frame), and the bags that do not (info shared_frame false)
    partner_relative: bool = False
    not_shared: list = field(default_factory=list)

    def trials(self):
        """Flat list of (A, B, TrialInfo) over all behaviours."""
        return [(a, b, m) for name in self.demos
                for (a, b), m in zip(self.demos[name], self.meta.get(name, []))]

    @property
    def n_frames(self) -> int:
        return int(sum(len(a) for trials in self.demos.values() for a, _ in trials))

    @property
    def n_trials(self) -> int:
        return int(sum(len(t) for t in self.demos.values()))


def read_manifest(folder) -> dict | None:
    path = os.path.join(os.fspath(folder), "manifest.json")
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        try:
            return json.load(f)
        except json.JSONDecodeError as exc:
            raise BagError(f"{path}: not valid JSON: {exc}") from None


def held_out_bags(paths) -> set:
    """Bags marked ``held_out`` in any manifest.json found at or above the given paths."""
    out = set()
    seen = set()
    for p in paths:
        folder = os.path.abspath(os.fspath(p))
        while folder and folder not in seen:
            seen.add(folder)
            man = read_manifest(folder)
            if man:
                for entry in man.get("bags", []):
                    if entry.get("split") == "held_out":
                        out.add(os.path.normpath(os.path.join(folder, entry["path"])))
                break
            parent = os.path.dirname(folder)
            if parent == folder:
                break
            folder = parent
    return out


def load_training_set(paths=(), labelled=(), rate=MODEL_RATE_HZ, opponent_topic=OPPONENT_TOPIC,
                      demonstrator_topic=DEMONSTRATOR_TOPIC, exclude=(), progress=None,
                      features="angles", max_abs_angle=MAX_ABS_ANGLE,
                      partner_relative=False) -> TrainingSet:
    """``paths``: bags or folders of bags whose behaviour label is in the bag;
    ``labelled``: (behaviour, bag or folder) pairs that override the label; ``exclude``: bag
    paths to skip (e.g. held-out trials); ``features``: ``angles`` (54 canonical angles, rad)
    or ``positions`` (each person's joints in their own body frame, J*3, m; every bag must
    have the same joint names per role); ``max_abs_angle`` the plausibility limit of a
    recorded angle [rad]; ``partner_relative`` (positions, both people in one world frame):
    B also holds the partner in the controlled person's body frame
    (:func:`features.with_partner_relative`, what :class:`contact.ContactModel` reads);
    ``"auto"``: the same when every bag shares one world frame, else none has them (and
    ``not_shared`` lists the bags that do not). Raises BagError naming the bag and the
    problem."""
    if features not in FEATURES:
        raise ValueError(f"features must be one of {FEATURES}, got {features!r}")
    if partner_relative and features != "positions":
        raise BagError("partner-relative channels need --features positions (joints in a world "
                       "frame), not angles")
    items = [(None, b) for b in find_bags(paths)] if paths else []
    for name, p in labelled:
        items += [(name, b) for b in find_bags([p])]
    exclude = {os.path.normpath(os.path.abspath(e)) for e in exclude}
    norm = lambda b: os.path.normpath(os.path.abspath(b))  # noqa: E731
    excluded = [b for _, b in items if norm(b) in exclude]
    items = [(n, b) for n, b in items if norm(b) not in exclude]
    if not items:
        raise BagError("no training bags (all excluded, or none given)")
    demos, bags, offsets, meta, heights, not_shared = {}, {}, {}, {}, {}, []
    names_a = names_b = None
    for k, (name, bag) in enumerate(items):
        d = read_demonstration_bag(bag, opponent_topic, demonstrator_topic, behavior=name,
                                   max_abs_angle=max_abs_angle)
        t, A, B = d.aligned_features(rate, features)
        if len(A) < 2:
            raise BagError(f"{bag}: fewer than 2 frames at {rate} Hz")
        if features == "positions":
            na, nb = d.demonstrator_skeleton.names, d.opponent_skeleton.names
        else:
            na = nb = tuple(sk.ANGLE_NAMES)
        if names_a is None:
            names_a, names_b, first = na, nb, bag
        elif (na, nb) != (names_a, names_b):
            raise BagError(f"{bag}: joint names differ from {first}'s ({len(na)}/{len(nb)} vs "
                           f"{len(names_a)}/{len(names_b)} joints); one model needs one joint set")
        if partner_relative:
            from .contact_metrics import bag_world, controlled_height
            from .features import with_partner_relative
            world = bag_world(d, rate)
            if world is None and partner_relative != "auto":
                raise BagError(f"{bag}: the two people are not in one world frame (shared_frame "
                               f"false, e.g. NuiSI: each person in their own sensor frame); the "
                               f"partner-relative channels / contact model need a shared frame")
            if world is None:
                not_shared.append(os.path.abspath(bag))
            else:
                B = with_partner_relative(B, world["A_frame"], world["B_world"])
                heights.setdefault(d.behavior, []).append(controlled_height(world))
        demos.setdefault(d.behavior, []).append((A, B))
        bags.setdefault(d.behavior, []).append(os.path.abspath(bag))
        group = d.info.get("group") or os.path.basename(os.path.normpath(bag))
        meta.setdefault(d.behavior, []).append(TrialInfo(
            behavior=d.behavior, bag=os.path.abspath(bag), group=str(group),
            active=d.active_frames(t), n_frames=len(A)))
        if d.behavior not in offsets and "demonstrator_offsets" in d.info:
            offsets[d.behavior] = d.info["demonstrator_offsets"]
        if progress:
            progress(k + 1, len(items), bag, d.behavior, len(A))
    if not_shared:             # "auto" and a bag without one world frame: no bag has them
        demos = {b: [(A, B[:, :3 * len(names_b)]) for A, B in ts] for b, ts in demos.items()}
        heights = {}
    return TrainingSet(demos=demos, bags=bags, rate=float(rate), offsets=offsets,
                       excluded=[os.path.abspath(b) for b in excluded], features=features,
                       meta=meta, joint_names_a=tuple(names_a), joint_names_b=tuple(names_b),
                       controlled_heights=[h for name in demos for h in heights.get(name, [])],
                       partner_relative=bool(partner_relative) and not not_shared,
                       not_shared=not_shared)
