"""Contact in recordings with both people in one world frame: the pairs of joints that meet
(``CONTROLLED:PARTNER``), the recordings' world data (each person's joints in the world, the
controlled person's body frame, their height), and the contact metric ``evaluate --contact``
reports: on the frames where the recorded pair is within the reach radius, how often the
answer's joint is within it too (reach) and by how much it misses.

No rclpy. The contact-aware response that uses them: :mod:`interaction_learning.contact`.
"""
from __future__ import annotations

import numpy as np

__all__ = ["parse_pair", "resolve_pairs", "check_world", "contact_trial", "ContactAccumulator",
           "world_info", "slice_world", "recording_features", "bag_world", "controlled_height"]


def parse_pair(text: str) -> tuple:
    """``"CONTROLLED_JOINT:PARTNER_JOINT"`` -> (controlled, partner)."""
    a, sep, b = str(text).partition(":")
    if not sep or not a or not b or ":" in b:
        raise ValueError(f"--contact {text!r}: expected CONTROLLED_JOINT:PARTNER_JOINT, "
                         f"e.g. RightHand:RightHand")
    return a, b


def world_info(A_frame, A_world, B_world, A_joints, B_joints) -> dict:
    """The ``Trial.world`` dict (see the module docstring)."""
    return {"A_frame": A_frame, "A_world": np.asarray(A_world, dtype=np.float64),
            "B_world": np.asarray(B_world, dtype=np.float64),
            "A_joints": tuple(A_joints), "B_joints": tuple(B_joints)}


def recording_features(rec):
    """An imported recording (:class:`interaction_learning.importers.PairRecording`) with a shared
    frame -> (A, B, world): its position features (as ``rec.features()``) and the world dict."""
    from .features import position_features
    if not rec.shared_frame:
        check_world(rec.behavior, None)
    A, fa = position_features(rec.controlled, rec.controlled_joints, rec.partner)
    B, _ = position_features(rec.partner, rec.partner_joints, rec.controlled)
    return A, B, world_info(fa, rec.controlled, rec.partner, rec.controlled_joints,
                            rec.partner_joints)


def bag_world(d, rate):
    """Both people in the world (:func:`world_info`) of a demonstration bag ``d``
    (:class:`~interaction_learning.bagio.DemonstrationBag`) with a shared frame, on the grid of
    ``d.aligned_features(rate, "positions")``; None when its info says ``shared_frame`` false."""
    if not bool(d.info.get("shared_frame", True)):
        return None
    from .features import body_frame
    _, A, B = d.aligned_positions(rate)
    names_a, names_b = d.demonstrator_skeleton.names, d.opponent_skeleton.names
    return world_info(body_frame(A[0], names_a, B[0]), A, B, names_a, names_b)


def controlled_height(world) -> float:
    """The controlled person's body-frame origin height above the floor (world z = 0, z up, as
    every importer delivers), m: the scale reference of the robot's view of the partner
    (:mod:`interaction_learning.robot_view`)."""
    return float(world["A_frame"].origin[2])


def slice_world(world, index):
    """``world`` restricted to the frames ``index`` (the body frame stays the trial's)."""
    if world is None:
        return None
    return dict(world, A_world=world["A_world"][index], B_world=world["B_world"][index])


def check_world(trial_name, world) -> None:
    if world is None:
        raise ValueError(f"contact: {trial_name}: the two people are not in one world frame "
                         f"(shared_frame false, e.g. NuiSI: each person in their own sensor "
                         f"frame); the contact metric needs a shared frame")


def resolve_pairs(pairs, world, trial_name="") -> list:
    """Joint-name pairs -> [(j, k)] indices into ``world``'s controlled / partner joints; an
    unknown name is a ValueError naming it and the known joints."""
    check_world(trial_name, world)
    out = []
    for a, b in pairs:
        for name, names, who in ((a, world["A_joints"], "controlled"),
                                 (b, world["B_joints"], "partner")):
            if name not in names:
                raise ValueError(f"contact: {who} joint {name!r} is not in {trial_name or 'the trial'}"
                                 f"; its {who} joints: {', '.join(names)}")
        out.append((list(world["A_joints"]).index(a), list(world["B_joints"]).index(b)))
    return out


def contact_trial(pred, world, pairs_idx, active: slice, reach_radius_m: float, rate: float) -> list:
    """Per pair of ``pairs_idx`` one dict of raw figures on one trial: ``miss`` (n,) m over the
    contact frames, ``reached`` (n,) bool, ``episode`` (bool), ``lag_s`` (float or None),
    ``ever`` (predicted joint within ``reach_radius_m`` on some active frame)."""
    pw = world["A_frame"].inverse(np.asarray(pred, dtype=np.float64))[active]
    Aw, Bw = world["A_world"][active], world["B_world"][active]
    out = []
    for j, k in pairs_idx:
        d = np.linalg.norm(Aw[:, j] - Bw[:, k], axis=1)
        m = np.linalg.norm(pw[:, j] - Bw[:, k], axis=1)
        c = d <= reach_radius_m
        hit = m <= reach_radius_m
        r = {"miss": m[c], "reached": hit[c], "episode": bool(c.any()), "lag_s": None,
             "ever": bool(hit.any())}
        if c.any() and hit.any():
            r["lag_s"] = (int(np.argmax(hit)) - int(np.argmax(c))) / float(rate)
        out.append(r)
    return out


class ContactAccumulator:
    """Pools :func:`contact_trial` figures (all pairs together, and per pair)."""

    def __init__(self, n_pairs=1):
        self.parts = [[] for _ in range(n_pairs)]

    def add(self, per_pair) -> None:
        for p, r in zip(self.parts, per_pair):
            p.append(r)

    @staticmethod
    def _summary(rs) -> dict:
        miss = np.concatenate([r["miss"] for r in rs]) if rs else np.zeros(0)
        reached = np.concatenate([r["reached"] for r in rs]) if rs else np.zeros(0, bool)
        eps = [r for r in rs if r["episode"]]
        lags = [r["lag_s"] for r in eps if r["lag_s"] is not None]
        n = int(miss.size)
        return {"frames": n,
                "reach_rate": float(reached.mean()) if n else None,
                "median_miss_cm": float(np.median(miss) * 100.0) if n else None,
                "mean_miss_cm": float(np.mean(miss) * 100.0) if n else None,
                "onset_lag_s": float(np.mean(lags)) if lags else None,
                "never_reached": int(sum(1 for r in eps if not r["ever"])),
                "episodes": len(eps)}

    def summary(self) -> dict:
        return self._summary([r for p in self.parts for r in p])

    def per_pair(self) -> list:
        return [self._summary(p) for p in self.parts]
