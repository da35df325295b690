"""Task-space contact: the contact metric of ``evaluate --contact`` and the contact-aware
response (:class:`ContactModel`). Plain numpy, no rclpy.

World information of a trial (``evaluation.Trial.world``, None when the two people are not in
one world frame, e.g. NuiSI): a dict with

* ``A_frame``: the controlled person's :class:`~interaction_learning.features.BodyFrame` (the
  one A's features are expressed in), so a prediction maps back to the world with
  ``A_frame.inverse``;
* ``A_world`` (T, J, 3), ``B_world`` (T, K, 3): both people's joints in the world, metres;
* ``A_joints`` (J,), ``B_joints`` (K,): their joint names.

Contact metric (:func:`contact_trial` per trial, :class:`ContactAccumulator` pooled). For a pair
(controlled joint j, partner joint k) and radius r, over a trial's active frames S:

* real distance d(t) = ||A_world[t, j] - B_world[t, k]||; the *contact frames* are
  C = {t in S : d(t) <= r};
* the predicted joint in the world a^(t) = A_frame.inverse(prediction)[t, j]; its *miss*
  m(t) = ||a^(t) - B_world[t, k]|| (against the partner's real joint);
* ``frames`` = |C| (pooled over trials and pairs); ``reach_rate`` = the fraction of C with
  m(t) <= r; ``median_miss_cm`` / ``mean_miss_cm`` = the median / mean of m over C, cm;
* an *episode* is one (trial, pair) with at least one contact frame. Its real onset is the
  first contact frame; its predicted onset the first active frame with m(t) <= r (anywhere in
  the active part, so reaching early gives a negative lag). ``onset_lag_s`` = the mean over the
  episodes that reach of (predicted onset - real onset) / rate, seconds (None when none
  reaches); ``never_reached`` = the number of episodes whose predicted joint is within r on
  none of the trial's active frames; ``episodes`` their number.
"""
from __future__ import annotations

import numpy as np

__all__ = ["DEFAULT_RADIUS", "parse_pair", "resolve_pairs", "check_world", "contact_trial",
           "ContactAccumulator", "world_info", "slice_world"]

DEFAULT_RADIUS = 0.10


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


def contact_trial(pred, world, pairs_idx, active: slice, radius: float, rate: float) -> list:
    """Per pair of ``pairs_idx`` one dict of raw figures on one trial: ``miss`` (n,) m over the
    contact frames, ``reached`` (n,) bool, ``episode`` (bool), ``lag_s`` (float or None),
    ``ever`` (predicted joint within r on some active frame)."""
    pw = world["A_frame"].inverse(np.asarray(pred, dtype=np.float64))[active]
    Aw, Bw = world["A_world"][active], world["B_world"][active]
    out = []
    for j, k in pairs_idx:
        d = np.linalg.norm(Aw[:, j] - Bw[:, k], axis=1)
        m = np.linalg.norm(pw[:, j] - Bw[:, k], axis=1)
        c = d <= radius
        hit = m <= radius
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
