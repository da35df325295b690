"""NuiSI in one shared frame: person 2's levelled sensor frame registered into person 1's
(issue 20's development proxy with real hand contact; plain numpy, no rclpy).

NuiSI records each person with their own depth sensor, so the importer (:mod:`.nuisi`) delivers
each person in their own levelled frame (z up, x towards their sensor) and the relative
placement of the two is unknown. This module **estimates** one rigid transform per recording
(one v1 interaction file pair, the v2 Rocket pair) from person 2's levelled frame into person
1's, a yaw about the vertical plus a translation (the frames are already levelled), by
**assuming that the two torsos face each other and the contacting joints meet at the contact
moments** of the repetitions:

1. first guess: at each repetition's *apex* (the active frame where both contacting hands are
   furthest in front of their own torso, along each body's forward direction) the torsos face
   each other and the hands coincide;
2. per repetition, the contact moment = the active frame where the contacting joints are closest
   under the current transform (and its neighbours within ``span`` frames, default 0);
3. the yaw that turns person 2's forward direction opposite person 1's (circular mean over the
   repetitions' contact moments; forward = shoulder line x up, as :func:`features.body_frame`)
   and the translation that puts the contacting joints together (mean over the contact
   moments); repetitions whose residual exceeds ``outlier_factor`` x the median (and 3 cm) are
   dropped and the fit repeated; steps 2-3 iterate to a fixed point. Every step is equivariant
   (no sensor axis is used), so moving person 2 by any yaw + translation gives the same
   registered positions (the test measures 1e-15 m).

Departure from a yaw-only Kabsch of the contact points (``yaw_from="contact"``, available):
the contact points spread only a few cm horizontally over the repetitions, so their yaw is
poorly determined. From a sensor-axis first guess (yaw 180 deg) the Kabsch optimum on v1
overlaid the two people (fist bump -4 deg, high five -9 deg, torsos 10 cm apart: both move their
hand alike in their own frame); from the facing first guess above it gives fist bump -141 +- 24
deg (bootstrap sd), handshake +151 +- 14, high five +175 +- 6, rocket -170 +- 10, and the torsos
at rest (before each repetition) then face each other within 141 / 153 / 177 / 170 deg. The
facing yaw (default) gives -170 / -177 / -168 / +167 deg and 170 / 175 / 167 / 166 deg at rest:
the facing assumption holds to about 10-15 deg, which is the real uncertainty of the yaw
(``yaw_sd_deg``, the bootstrap over repetitions, is under 1 deg for v1 and 4 deg for v2 and does
not include it). The contact-only yaw under the fitted contact moments is recorded as a
cross-check (``extra["yaw_contact_deg"]`` +- ``yaw_contact_sd_deg``).

So the result is a shared frame in which the hands meet at contact *by construction*; it is a
development proxy with real people and real contact motion, not a measurement of where the
people stood. Validation from what the fit did not use: the torso-torso distance at contact
(0.5-1.5 m plausible; measured 0.92-1.01 m), the facing at rest, the contact-only yaw, the
per-repetition residuals (the hand gap left at each contact moment; median 1.6-2.5 cm).
:meth:`Registration.summary` prints them, ``as_dict`` records them.

Contacting joints (:data:`CONTACT_JOINTS`): handshake, fist bump and rocket right hand with
right hand; the high five too (checked on the data: both people raise the right hand across to
their left, the left hands stay at the hip; pairing a right hand with the other's left hand
puts the torsos 0.58-0.60 m apart and person 2 40 cm higher or lower). The wave has no contact
and is not registered (:func:`register_trials` raises for it).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import RecordingError

__all__ = ["CONTACT_JOINTS", "Registration", "yaw_kabsch", "yaw_matrix", "fit", "register_trials",
           "forward_direction", "recording_key", "interaction_kind", "INTERACTIONS",
           "WAIST_HEIGHT_PER_TRUNK", "load_registered",
           "swap_trials", "write_swap_npz"]

# The waist's height above the floor over the neck-waist length (NuiSI has no feet): about
# 1.7 for adult proportions (hip joint 0.53 of the stature, neck-waist ~0.31), 0.85-0.95 m for
# the NuiSI people. The registered frame's z = 0 is the floor so estimated from person 1.
WAIST_HEIGHT_PER_TRUNK = 1.7

# the registered recordings under the NuiSI root: v1 file pairs and v2's rocket
INTERACTIONS = ("fistbump1", "handshake2", "highfive1", "rocket")

# behaviour -> (person 1's joint, person 2's joint) that meet at contact
CONTACT_JOINTS = {"handshake": ("right_hand", "right_hand"), "fistbump": ("right_hand", "right_hand"),
                  "rocket": ("right_hand", "right_hand"), "highfive": ("right_hand", "right_hand")}


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_kabsch(P, Q, w=None):
    """(yaw, t) minimising sum_i w_i |P_i - (Rz(yaw) Q_i + t)|^2 for (N, 3) point pairs: the
    Kabsch solution restricted to rotations about z (closed form)."""
    P, Q = np.asarray(P, np.float64), np.asarray(Q, np.float64)
    w = np.ones(len(P)) if w is None else np.asarray(w, np.float64)
    w = w / w.sum()
    mp, mq = w @ P, w @ Q
    p, q = P - mp, Q - mq
    s = w @ (q[:, 0] * p[:, 1] - q[:, 1] * p[:, 0])
    c = w @ (q[:, 0] * p[:, 0] + q[:, 1] * p[:, 1])
    yaw = float(np.arctan2(s, c))
    return yaw, mp - yaw_matrix(yaw) @ mq


def forward_direction(positions, joints) -> np.ndarray:
    """(T, 3) unit horizontal forward direction of a body (left shoulder - right shoulder,
    horizontal, x up), as :func:`features.body_frame` defines the body's front."""
    j = {n: i for i, n in enumerate(joints)}
    left = positions[:, j["left_shoulder"]] - positions[:, j["right_shoulder"]]
    left[:, 2] = 0.0
    f = np.cross(left, [0.0, 0.0, 1.0])
    return f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-9)


@dataclass
class Registration:
    """The estimated transform person 2 -> person 1 (levelled frames) of one recording and its
    figures. ``apply(points)`` maps (..., 3) person-2 points into person 1's frame."""
    recording: str
    joints: tuple                   # (person 1's contacting joint, person 2's)
    yaw: float                      # rad
    translation: np.ndarray         # (3,) m
    residual_cm: np.ndarray         # (R,) per repetition: RMS hand distance at its contact moment
    used: np.ndarray                # (R,) bool: repetitions kept by the outlier rejection
    contact_frame: np.ndarray       # (R,) contact moment (frame in the repetition's trial)
    facing_deg: np.ndarray          # (R,) angle between the two torsos' forward directions at
    #                                 the contact moment (extra["facing_rest_deg_median"]: at rest)
    torso_distance_m: np.ndarray    # (R,) horizontal torso-torso distance at the contact moment
    yaw_sd_deg: float               # bootstrap sd over repetitions
    iterations: int
    extra: dict = field(default_factory=dict)

    @property
    def rotation(self) -> np.ndarray:
        return yaw_matrix(self.yaw)

    def apply(self, points) -> np.ndarray:
        return np.asarray(points, np.float64) @ self.rotation.T + self.translation

    def as_dict(self) -> dict:
        """JSON-able figures (recorded in the bag info / printed)."""
        u = self.used
        return {"recording": self.recording, "joints": list(self.joints),
                "method": f"translation from the assumed hand contact at each repetition's contact "
                          f"moment, yaw from {self.extra.get('yaw_from', 'facing')} (a development "
                          f"proxy, not a measured placement)",
                "yaw_deg": round(float(np.degrees(self.yaw)), 2),
                "translation_m": [round(float(v), 4) for v in self.translation],
                "repetitions": int(len(u)), "used": int(u.sum()),
                "residual_cm_median": round(float(np.median(self.residual_cm[u])), 2),
                "residual_cm_max_used": round(float(self.residual_cm[u].max()), 2),
                "residual_cm": [round(float(v), 2) for v in self.residual_cm],
                "facing_deg_median": round(float(np.median(self.facing_deg)), 1),
                "torso_distance_m_median": round(float(np.median(self.torso_distance_m)), 3),
                "yaw_sd_deg": round(float(self.yaw_sd_deg), 2), **self.extra}

    def summary(self) -> str:
        d = self.as_dict()
        return (f"{self.recording}: yaw {d['yaw_deg']:+.1f} deg from {d['yaw_from']} (bootstrap sd "
                f"{d['yaw_sd_deg']:.1f}; contact points alone {d['yaw_contact_deg']:+.0f} +- "
                f"{d['yaw_contact_sd_deg']:.0f}), "
                f"t [{', '.join(f'{v:+.2f}' for v in self.translation)}] m, residual median "
                f"{d['residual_cm_median']:.1f} cm (max used {d['residual_cm_max_used']:.1f}), "
                f"{d['used']}/{d['repetitions']} repetitions used, torsos facing "
                f"{d['facing_deg_median']:.0f} deg apart at contact ({d['facing_rest_deg_median']:.0f} at "
                f"rest), {d['torso_distance_m_median']:.2f} m apart"
                + (f", floors {d['floor_gap_cm']:+.0f} cm apart" if "floor_gap_cm" in d else ""))


def _apex(h1, h2, torso1, torso2, f1, f2, active):
    """The active frame where both hands are furthest in front of their torsos (along each
    body's own forward direction, so the choice does not depend on where the sensors were)."""
    s, e = active
    reach = (np.sum((h1[s:e] - torso1[s:e]) * f1[s:e], axis=1)
             + np.sum((h2[s:e] - torso2[s:e]) * f2[s:e], axis=1))
    return s + int(np.argmax(reach))


def _moments(h1, h2, active, yaw, t, span):
    """Contact moment (frame of closest approach under (yaw, t)) and its neighbours."""
    s, e = active
    d = np.linalg.norm(h1[s:e] - (h2[s:e] @ yaw_matrix(yaw).T + t), axis=1)
    k = s + int(np.argmin(d))
    return k, np.arange(max(s, k - span), min(e, k + span + 1))


def _circmean(a, w=None):
    w = np.ones(len(a)) if w is None else w
    return float(np.angle(np.sum(w * np.exp(1j * np.asarray(a)))))


def _facing_yaw(f1, f2) -> float:
    """The yaw that turns forward direction ``f2`` opposite ``f1``."""
    return float(np.arctan2(-f1[1], -f1[0]) - np.arctan2(f2[1], f2[0]))


def _wrap(a):
    return np.angle(np.exp(1j * np.asarray(a, np.float64)))


def fit(reps, joints, recording: str = "", yaw_from: str = "facing", span: int = 0,
        outlier_factor: float = 2.5, max_iter: int = 20, bootstrap: int = 200, seed: int = 0,
        joint_names=None, init_yaw_offset: float = 0.0) -> Registration:
    """Estimate person 2 -> person 1 from repetitions ``reps``: a list of (p1 (T, J, 3), p2
    (T, J, 3), active (start, stop)) in the two levelled frames on one time grid; ``joints`` =
    (person 1's contacting joint, person 2's) names of ``joint_names`` (default NuiSI's).

    ``yaw_from``: ``"facing"`` (default): the yaw turns person 2's torso forward direction
    (shoulder line x up, circular mean over the kept repetitions' contact moments) opposite
    person 1's, and the translation puts the contacting joints together (weighted mean over
    the contact moments); ``"contact"``: the yaw-only Kabsch of the contacting joints alone
    (poorly determined on NuiSI: the module docstring has the figures).
    ``init_yaw_offset`` (rad) perturbs the first guess (measured: no change on v1 within
    +-20 deg; v2 moves by up to 4.5 deg / 5 cm)."""
    from .nuisi import JOINTS
    if yaw_from not in ("facing", "contact"):
        raise ValueError(f"yaw_from must be 'facing' or 'contact', got {yaw_from!r}")
    names = tuple(joint_names or JOINTS)
    ji = {n: i for i, n in enumerate(names)}
    for n in joints:
        if n not in ji:
            raise RecordingError(f"{recording}: contact joint {n!r} is not one of {', '.join(names)}")
    if len(reps) < 2:
        raise RecordingError(f"{recording}: {len(reps)} repetition(s); the registration needs >= 2")
    a, b, torso = ji[joints[0]], ji[joints[1]], ji["torso"]
    H1 = [r[0][:, a] for r in reps]
    H2 = [r[1][:, b] for r in reps]
    act = [tuple(r[2]) for r in reps]
    F1 = [forward_direction(r[0], names) for r in reps]
    F2 = [forward_direction(r[1], names) for r in reps]
    # 1. first guess: the torsos face each other and the hands are together at each apex
    apex = [_apex(h1, h2, r[0][:, torso], r[1][:, torso], f1, f2, ac)
            for h1, h2, r, f1, f2, ac in zip(H1, H2, reps, F1, F2, act)]
    yaw = _circmean([_facing_yaw(F1[k][i], F2[k][i]) for k, i in enumerate(apex)]) + init_yaw_offset
    t = np.median([H1[k][i] - yaw_matrix(yaw) @ H2[k][i] for k, i in enumerate(apex)], axis=0)

    def solve(P, Q, ang, keep):
        idx = np.flatnonzero(keep)
        w = np.concatenate([np.full(len(P[k]), 1.0 / len(P[k])) for k in idx])
        Pk, Qk = np.concatenate([P[k] for k in idx]), np.concatenate([Q[k] for k in idx])
        if yaw_from == "contact":
            return yaw_kabsch(Pk, Qk, w)
        y = _circmean(ang[idx])
        return y, (w @ Pk - yaw_matrix(y) @ (w @ Qk)) / w.sum()

    def gather(yaw, t):
        mom = [_moments(h1, h2, ac, yaw, t, span) for h1, h2, ac in zip(H1, H2, act)]
        P = [H1[k][m[1]] for k, m in enumerate(mom)]
        Q = [H2[k][m[1]] for k, m in enumerate(mom)]
        # the yaw that turns person 2's forward direction opposite person 1's, per repetition
        ang = np.array([_facing_yaw(F1[k][m[1]].mean(axis=0), F2[k][m[1]].mean(axis=0))
                        for k, m in enumerate(mom)])
        return mom, P, Q, ang

    def residuals(P, Q, yaw, t):
        return np.array([np.sqrt(np.mean(np.sum((p - (q @ yaw_matrix(yaw).T + t)) ** 2, axis=1)))
                         for p, q in zip(P, Q)])

    used = np.ones(len(reps), bool)
    it = 0
    for it in range(1, max_iter + 1):
        mom, P, Q, ang = gather(yaw, t)
        everyone = np.ones(len(reps), bool)
        y_new, t_new = solve(P, Q, ang, everyone)
        res = residuals(P, Q, y_new, t_new)
        keep = res <= max(outlier_factor * np.median(res), 0.03)
        if keep.sum() >= 2 and not keep.all():
            y_new, t_new = solve(P, Q, ang, keep)
        else:
            keep = everyone
        done = abs(_wrap(y_new - yaw)) < 1e-6 and np.allclose(t_new, t, atol=1e-6) \
            and np.array_equal(keep, used)
        yaw, t, used = float(_wrap(y_new)), t_new, keep
        if done:
            break
    R = yaw_matrix(yaw)
    mom, P, Q, ang = gather(yaw, t)
    res = residuals(P, Q, yaw, t)
    # validation: facing angle (by construction near 180 with yaw_from="facing"; its spread over
    # the repetitions is the figure), torso distance at the contact moment (not used by the fit)
    facing, dist = [], []
    for k, (p1, p2, _) in enumerate(reps):
        i = mom[k][0]
        f2 = R @ F2[k][i]
        facing.append(np.degrees(np.arccos(np.clip(F1[k][i] @ f2, -1.0, 1.0))))
        d = p1[i, torso] - (R @ p2[i, torso] + t)
        dist.append(np.hypot(d[0], d[1]))
    # facing at rest (the frames before the repetition's active part, which the fit never sees)
    rest = []
    for k in range(len(reps)):
        n = max(act[k][0], 1)
        f1, f2 = F1[k][:n].mean(axis=0), R @ F2[k][:n].mean(axis=0)
        rest.append(np.degrees(np.arccos(np.clip(f1 @ f2 / np.linalg.norm(f1) / np.linalg.norm(f2),
                                                 -1.0, 1.0))))
    # the yaw of the contact points alone, and its bootstrap sd over the kept repetitions
    idx = np.flatnonzero(used)
    wk = np.concatenate([np.full(len(P[k]), 1.0 / len(P[k])) for k in idx])
    yaw_c = yaw_kabsch(np.concatenate([P[k] for k in idx]), np.concatenate([Q[k] for k in idx]), wk)[0]
    rng = np.random.default_rng(seed)
    ys, yf = [], []
    for _ in range(bootstrap):
        pick = rng.choice(idx, len(idx))
        if len(set(pick.tolist())) < 2:
            continue
        w = np.concatenate([np.full(len(P[k]), 1.0 / len(P[k])) for k in pick])
        ys.append(yaw_kabsch(np.concatenate([P[k] for k in pick]),
                             np.concatenate([Q[k] for k in pick]), w)[0])
        yf.append(_circmean(ang[pick]))
    rms = (lambda v, c: float(np.degrees(np.sqrt(np.mean(_wrap(np.asarray(v) - c) ** 2))))
           if len(v) else float("nan"))
    sd = rms(ys, yaw_c) if yaw_from == "contact" else rms(yf, yaw)
    extra = {"yaw_from": yaw_from, "facing_rest_deg_median": round(float(np.median(rest)), 1),
             "yaw_contact_deg": round(float(np.degrees(yaw_c)), 1),
             "yaw_contact_sd_deg": round(rms(ys, yaw_c), 1),
             "yaw_facing_deg": round(float(np.degrees(_circmean(ang[idx]))), 1)}
    return Registration(recording=recording, joints=tuple(joints), yaw=float(yaw),
                        translation=np.asarray(t, np.float64), residual_cm=100 * res, used=used,
                        contact_frame=np.array([m[0] for m in mom]), facing_deg=np.array(facing),
                        torso_distance_m=np.array(dist), yaw_sd_deg=sd, iterations=it, extra=extra)


def recording_key(trial) -> str:
    """The recording a NuiSI trial comes from: v1 '<interaction>' (the file pair), v2 'rocket'."""
    src = trial.source
    group = src.get("repetition_group", trial.group)
    return ("v2:" if src.get("format") == "nuisi-v2" else "v1:") + group.rsplit("-r", 1)[0]


def interaction_kind(trial) -> str:
    """The recording's interaction without its number ('handshake2' -> 'handshake', 'rocket'),
    from the importer's group, so a ``--behavior`` relabel does not change the contact joints."""
    import re
    return re.sub(r"\d+$", "", recording_key(trial).split(":", 1)[1])


def _person1_first(trial):
    """(person 1's positions, person 2's positions, whether person 1 is the partner)."""
    src = trial.source
    p = int(src.get("partner_person", src.get("partner_agent", 1)))
    return (trial.partner, trial.controlled, True) if p == 1 else (trial.controlled, trial.partner, False)


def register_trials(trials, contact_joints=None, **fit_options):
    """NuiSI trials (:func:`nuisi.load_v1_pair` / :func:`nuisi.load_v2`, either role
    assignment) -> (the same trials with person 2 mapped into person 1's levelled frame and
    ``shared_frame`` True, {recording: Registration}). One transform per recording, fitted on
    its repetitions; ``trial.source["registration"]`` records its figures. The shared frame is
    person 1's levelled frame lifted so that z = 0 is the floor estimated under person 1
    (:data:`WAIST_HEIGHT_PER_TRUNK`; NuiSI has no feet; ``floor_m`` is its height in person 1's
    levelled frame, and the Registration's translation includes the lift); ``floor_gap_cm`` is
    person 2's floor estimate minus it (a check of the vertical translation). ``contact_joints``
    overrides :data:`CONTACT_JOINTS` (behaviour -> (person 1 joint, person 2 joint)). A
    behaviour without contact (the wave) is a RecordingError naming it."""
    import dataclasses
    contact = dict(CONTACT_JOINTS if contact_joints is None else contact_joints)
    groups: dict = {}
    for t in trials:
        if not str(t.source.get("format", "")).startswith("nuisi"):
            raise RecordingError(f"{t.group}: not a NuiSI trial (format {t.source.get('format')!r}); "
                                 f"the shared-frame registration is for nuisi-v1 / nuisi-v2")
        groups.setdefault(recording_key(t), []).append(t)
    regs = {}
    for key, ts in groups.items():
        beh = interaction_kind(ts[0])
        if beh not in contact:
            raise RecordingError(f"{key}: behaviour {beh!r} has no contact to register on (known: "
                                 f"{', '.join(sorted(contact))}); leave it out")
        reps = []
        for t in ts:
            p1, p2, _ = _person1_first(t)
            reps.append((p1, p2, tuple(t.active)))
        regs[key] = fit(reps, contact[beh], recording=key, joint_names=ts[0].partner_joints,
                        **fit_options)
    for key, ts in groups.items():   # the floor (z = 0) from person 1, checked against person 2
        names = ts[0].partner_joints
        p1 = np.concatenate([_person1_first(t)[0] for t in ts])
        p2 = regs[key].apply(np.concatenate([_person1_first(t)[1] for t in ts]))
        floor = [_floor(p, names) for p in (p1, p2)]
        regs[key].translation = regs[key].translation - np.array([0.0, 0.0, floor[0]])
        regs[key].extra.update(floor_m=round(float(floor[0]), 3),
                               floor_gap_cm=round(float(100 * (floor[1] - floor[0])), 1))
    out = []
    for t in trials:
        reg = regs[recording_key(t)]
        _, _, p1_is_partner = _person1_first(t)
        src = dict(t.source, registration=reg.as_dict(), shared_frame="registered")
        lift = np.array([0.0, 0.0, -reg.extra["floor_m"]])
        if p1_is_partner:
            new = dataclasses.replace(t, partner=t.partner + lift, controlled=reg.apply(t.controlled),
                                      shared_frame=True, source=src)
        else:
            new = dataclasses.replace(t, controlled=t.controlled + lift, partner=reg.apply(t.partner),
                                      shared_frame=True, source=src)
        out.append(new)
    return out, regs


def _floor(p, names) -> float:
    """Estimated floor height (m) under a person (T, J, 3): median waist height minus
    :data:`WAIST_HEIGHT_PER_TRUNK` x the median neck-waist length."""
    j = {n: i for i, n in enumerate(names)}
    trunk = np.median(np.linalg.norm(p[:, j["neck"]] - p[:, j["waist"]], axis=1))
    return float(np.median(p[:, j["waist"], 2]) - WAIST_HEIGHT_PER_TRUNK * trunk)


def load_registered(root, interaction: str, partner: int = 1, rate: float | None = None, **fit_options):
    """One recording of the NuiSI root (``<root>/v1/<interaction>_agent{1,2}.npz`` or, for
    ``"rocket"``, ``<root>/v2``) with person / agent ``partner`` as the partner, registered:
    (trials with shared_frame True, its Registration)."""
    import os
    from . import nuisi
    from .. import contract as rt
    rate = rt.MODEL_RATE_HZ if rate is None else rate
    if interaction == "rocket":
        trials = nuisi.load_v2(os.path.join(root, "v2"), rate, partner_person=partner)
    elif interaction in nuisi.V1_INTERACTIONS:
        trials = nuisi.load_v1_pair(os.path.join(root, "v1"), interaction, rate, partner_agent=partner)
    else:
        raise ValueError(f"interaction must be one of {', '.join(INTERACTIONS)}, got {interaction!r}")
    out, regs = register_trials(trials, **fit_options)
    return out, next(iter(regs.values()))


def swap_trials(root, interactions=INTERACTIONS, rate: float | None = None, **fit_options):
    """Both role assignments of every registered recording, the NuiSI "swap" split of
    :func:`nuisi.evaluation_trials` in one shared frame: each trial's ``group`` is its role
    assignment ``"partner=1"`` / ``"partner=2"`` (leave-one-group-out trains with person 1
    observed and tests with person 2 observed, and the reverse), its repetition name kept in
    ``source["repetition_group"]``. Returns (trials, {interaction: Registration})."""
    import dataclasses
    out, regs = [], {}
    for name in interactions:
        for a in (1, 2):
            trials, reg = load_registered(root, name, partner=a, rate=rate, **fit_options)
            regs.setdefault(name, reg)   # the same fit whichever role person 1 plays
            out += [dataclasses.replace(t, group=f"partner={a}",
                                        source=dict(t.source, repetition_group=t.group))
                    for t in trials]
    return out, regs


def write_swap_npz(folder, trials) -> list:
    """Write :func:`swap_trials` trials as interchange files ``<folder>/<repetition>@partner=<a>
    .npz`` (group = the role assignment, shared_frame true); returns the paths."""
    import os
    from . import interchange
    os.makedirs(folder, exist_ok=True)
    paths = []
    for t in trials:
        rep = t.source.get("repetition_group", t.group)
        paths.append(interchange.save(os.path.join(folder, f"{rep}@{t.group}.npz"), t))
    return paths
