"""NuiSI in one shared frame: person 2's levelled sensor frame registered into person 1's
(the development proxy with real hand contact; plain numpy, no rclpy).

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
(0.5-1.5 m plausible), the facing at rest, the contact-only yaw, the per-repetition residuals
(the hand gap left at each contact moment); the measured values: doc/contact.md section 8.
:meth:`Registration.summary` prints them, ``as_dict`` records them.

Contacting joints (:data:`CONTACT_JOINTS`): handshake, fist bump and rocket right hand with
right hand; the high five too (checked on the data: both people raise the right hand across to
their left, the left hands stay at the hip; pairing a right hand with the other's left hand
puts the torsos too close and one person far higher than the other).

Transfer (:func:`transfer`, :func:`register_all`): NuiSI v1's recordings share their sensors
(the three contact fits agree closely, doc/contact.md), so a recording can be registered with the
frame of the *other* v1 contact recordings, which does not use its own contact moments (how
close the hands then come, how well the floors and the facing agree: doc/contact.md section
8). The wave, which has no contact, is registered this way (the frame of all three).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import RecordingError

__all__ = ["CONTACT_JOINTS", "Registration", "yaw_kabsch", "yaw_matrix", "fit", "register_trials",
           "transfer", "forward_direction", "recording_key", "interaction_kind", "INTERACTIONS",
           "WAIST_HEIGHT_PER_TRUNK", "load_registered", "register_all", "swap_trials",
           "write_swap_npz"]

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
    """The estimated transform of one recording and its figures: ``yaw`` and ``translation``
    map person 2's levelled frame into person 1's; ``apply(points)`` maps (..., 3) person-2
    points into the shared frame (person 1's levelled frame with z from the floor ``floor_m``),
    ``lift(points)`` person 1's. ``yaw_sd_deg``: the bootstrap sd over repetitions (a transfer:
    the largest yaw difference among its sources)."""
    recording: str
    joints: tuple                   # (person 1's contacting joint, person 2's)
    yaw: float                      # rad
    translation: np.ndarray         # (3,) m
    residual_cm: np.ndarray         # (R,) per repetition: hand distance at its contact moment
    used: np.ndarray                # (R,) bool: repetitions kept by the outlier rejection
    contact_frame: np.ndarray       # (R,) contact moment (frame in the repetition's trial)
    facing_deg: np.ndarray          # (R,) angle between the two torsos' forward directions at
    #                                 the contact moment (extra["facing_rest_deg_median"]: at rest)
    torso_distance_m: np.ndarray    # (R,) horizontal torso-torso distance at the contact moment
    yaw_sd_deg: float               # bootstrap sd over repetitions
    iterations: int
    extra: dict = field(default_factory=dict)
    floor_m: float = 0.0            # the shared frame's floor (z = 0) in person 1's levelled frame

    @property
    def rotation(self) -> np.ndarray:
        return yaw_matrix(self.yaw)

    def apply(self, points) -> np.ndarray:
        """Person 2's levelled points -> the shared frame (person 1's levelled frame, z from the
        floor)."""
        return (np.asarray(points, np.float64) @ self.rotation.T + self.translation
                - np.array([0.0, 0.0, self.floor_m]))

    def lift(self, points) -> np.ndarray:
        """Person 1's levelled points -> the shared frame."""
        return np.asarray(points, np.float64) - np.array([0.0, 0.0, self.floor_m])

    def as_dict(self) -> dict:
        """JSON-able figures (recorded in the bag info / printed); None where not measured."""
        u = self.used

        def stat(fn, v, nd):
            v = np.asarray(v, np.float64)
            v = v[np.isfinite(v)]
            return round(float(fn(v)), nd) if len(v) else None
        src = self.extra.get("yaw_from", "facing")
        how = (f"transferred from {', '.join(self.extra.get('from', []))} (same sensors)"
               if src == "transfer" else
               f"translation from the assumed hand contact at each repetition's contact moment, "
               f"yaw from {src}")
        return {"recording": self.recording, "joints": list(self.joints),
                "method": f"{how} (a development proxy, not a measured placement)",
                "yaw_deg": round(float(np.degrees(self.yaw)), 2),
                "translation_m": [round(float(v), 4) for v in self.translation],
                "floor_m": round(float(self.floor_m), 3),
                "repetitions": int(len(u)), "used": int(u.sum()),
                "residual_cm_median": stat(np.median, self.residual_cm[u], 2),
                "residual_cm_max_used": stat(np.max, self.residual_cm[u], 2),
                "residual_cm": [None if not np.isfinite(v) else round(float(v), 2)
                                for v in self.residual_cm],
                "facing_deg_median": stat(np.median, self.facing_deg, 1),
                "torso_distance_m_median": stat(np.median, self.torso_distance_m, 3),
                "yaw_sd_deg": stat(np.mean, [self.yaw_sd_deg], 2), **self.extra}

    def summary(self) -> str:
        d = self.as_dict()
        f = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
        head = (f"{self.recording}: yaw {d['yaw_deg']:+.1f} deg from {d['yaw_from']}"
                + (f" of {', '.join(d['from'])}" if "from" in d else "")
                + (f" (bootstrap sd {f(d['yaw_sd_deg'], '.1f')}; contact points alone "
                   f"{d['yaw_contact_deg']:+.0f} +- {d['yaw_contact_sd_deg']:.0f})"
                   if "yaw_contact_deg" in d else ""))
        return (f"{head}, t [{', '.join(f'{v:+.2f}' for v in self.translation)}] m, "
                f"{'hand gap' if d['yaw_from'] == 'transfer' else 'residual'} median "
                f"{f(d['residual_cm_median'], '.1f')} cm (max used {f(d['residual_cm_max_used'], '.1f')}), "
                f"{d['used']}/{d['repetitions']} repetitions used, torsos facing "
                f"{f(d['facing_deg_median'], '.0f')} deg apart at contact "
                f"({f(d.get('facing_rest_deg_median'), '.0f')} at rest), "
                f"{f(d['torso_distance_m_median'], '.2f')} m apart"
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


def _validation(reps, names, moments, yaw, t):
    """Per repetition, what the fit does not use: the angle between the torsos' forward
    directions at the contact moment, the horizontal torso-torso distance there (m), and the
    facing angle at rest (the frames before the repetition's active part)."""
    R, torso = yaw_matrix(yaw), list(names).index("torso")
    facing, dist, rest = [], [], []
    for (p1, p2, act), i in zip(reps, moments):
        f1, f2 = forward_direction(p1, names), forward_direction(p2, names) @ R.T
        facing.append(np.degrees(np.arccos(np.clip(f1[i] @ f2[i], -1.0, 1.0))))
        d = p1[i, torso] - (R @ p2[i, torso] + t)
        dist.append(np.hypot(d[0], d[1]))
        n = max(act[0], 1)
        g1, g2 = f1[:n].mean(axis=0), f2[:n].mean(axis=0)
        rest.append(np.degrees(np.arccos(np.clip(g1 @ g2 / np.linalg.norm(g1) / np.linalg.norm(g2),
                                                 -1.0, 1.0))))
    return np.array(facing), np.array(dist), np.array(rest)


def transfer(regs, recording: str, reps, joints=None, joint_names=None) -> Registration:
    """The transform of other recordings made with the same sensors (``regs``: fitted
    Registrations) applied to ``recording`` (circular mean yaw, mean translation, in the levelled
    frames): for the wave, which has no contact to fit on, and for registering a recording
    without its own contact moments. On ``reps`` (as :func:`fit`) it records the figures: with
    ``joints`` the closest gap of the contacting joints per repetition (``residual_cm``, a
    held-out figure) and the facing / distance there, else at the middle of the active part."""
    from .nuisi import JOINTS
    names = tuple(joint_names or JOINTS)
    regs = list(regs)
    if not regs:
        raise RecordingError(f"{recording}: no registered recording to transfer the frame from")
    yaw = _circmean([r.yaw for r in regs])
    t = np.mean([r.translation for r in regs], axis=0)
    if joints is not None:
        a, b = names.index(joints[0]), names.index(joints[1])
        mom = [_moments(p1[:, a], p2[:, b], act, yaw, t, 0)[0] for p1, p2, act in reps]
        R = yaw_matrix(yaw)
        res = np.array([np.linalg.norm(p1[i, a] - (R @ p2[i, b] + t)) for (p1, p2, _), i in zip(reps, mom)])
    else:
        mom = [(act[0] + act[1] - 1) // 2 for _, _, act in reps]
        res = np.full(len(reps), np.nan)
    facing, dist, rest = _validation(reps, names, mom, yaw, t)
    spread = max(abs(float(np.degrees(_wrap(r.yaw - yaw)))) for r in regs)
    return Registration(recording=recording, joints=tuple(joints or ()), yaw=float(yaw),
                        translation=t, residual_cm=100 * res, used=np.ones(len(reps), bool),
                        contact_frame=np.array(mom), facing_deg=facing, torso_distance_m=dist,
                        yaw_sd_deg=spread, iterations=0,
                        extra={"yaw_from": "transfer", "from": [r.recording for r in regs],
                               "facing_rest_deg_median": round(float(np.median(rest)), 1),
                               "translation_spread_cm": round(float(100 * max(
                                   np.linalg.norm(r.translation - t) for r in regs)), 1)})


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
    mom, P, Q, ang = gather(yaw, t)
    res = residuals(P, Q, yaw, t)
    facing, dist, rest = _validation(reps, names, [m[0] for m in mom], yaw, t)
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


def register_trials(trials, contact_joints=None, given=None, **fit_options):
    """NuiSI trials (:func:`nuisi.load_v1_pair` / :func:`nuisi.load_v2`, either role
    assignment) -> (the same trials with both people in one shared frame and ``shared_frame``
    True, {recording: Registration}). One transform per recording, fitted on its repetitions
    (:func:`fit`), or for the recordings in ``given`` ({recording key: [Registrations of other
    recordings with the same sensors]}) transferred from those (:func:`transfer`; the wave has
    no contact and is registered only this way). ``trial.source["registration"]`` records the
    figures. The shared frame is person 1's levelled frame lifted so that z = 0 is the floor
    estimated under person 1 (:data:`WAIST_HEIGHT_PER_TRUNK`; NuiSI has no feet;
    ``Registration.floor_m``); ``floor_gap_cm`` is person 2's floor estimate minus it (a check
    of the vertical translation). ``contact_joints`` overrides :data:`CONTACT_JOINTS` (behaviour
    -> (person 1 joint, person 2 joint)). A behaviour without contact and not in ``given`` is a
    RecordingError naming it."""
    import dataclasses
    contact = dict(CONTACT_JOINTS if contact_joints is None else contact_joints)
    given = dict(given or {})
    groups: dict = {}
    for t in trials:
        if not str(t.source.get("format", "")).startswith("nuisi"):
            raise RecordingError(f"{t.group}: not a NuiSI trial (format {t.source.get('format')!r}); "
                                 f"the shared-frame registration is for nuisi-v1 / nuisi-v2")
        groups.setdefault(recording_key(t), []).append(t)
    regs = {}
    for key, ts in groups.items():
        beh = interaction_kind(ts[0])
        names = ts[0].partner_joints
        reps = [_person1_first(t)[:2] + (tuple(t.active),) for t in ts]
        if key in given:
            reg = transfer(given[key], key, reps, contact.get(beh), joint_names=names)
        elif beh in contact:
            reg = fit(reps, contact[beh], recording=key, joint_names=names, **fit_options)
        else:
            raise RecordingError(f"{key}: behaviour {beh!r} has no contact to register on (known: "
                                 f"{', '.join(sorted(contact))}); leave it out")
        # the floor (z = 0) from person 1, checked against person 2
        p1 = np.concatenate([r[0] for r in reps])
        p2 = reg.apply(np.concatenate([r[1] for r in reps]))
        floor = [_floor(p, names) for p in (p1, p2)]
        regs[key] = dataclasses.replace(reg, floor_m=floor[0], extra=dict(
            reg.extra, floor_gap_cm=round(float(100 * (floor[1] - floor[0])), 1)))
    out = []
    for t in trials:
        reg = regs[recording_key(t)]
        _, _, p1_is_partner = _person1_first(t)
        src = dict(t.source, registration=reg.as_dict(), shared_frame="registered")
        if p1_is_partner:
            new = dataclasses.replace(t, partner=reg.lift(t.partner), controlled=reg.apply(t.controlled),
                                      shared_frame=True, source=src)
        else:
            new = dataclasses.replace(t, controlled=reg.lift(t.controlled), partner=reg.apply(t.partner),
                                      shared_frame=True, source=src)
        out.append(new)
    return out, regs


def _floor(p, names) -> float:
    """Estimated floor height (m) under a person (T, J, 3): median waist height minus
    :data:`WAIST_HEIGHT_PER_TRUNK` x the median neck-waist length."""
    j = {n: i for i, n in enumerate(names)}
    trunk = np.median(np.linalg.norm(p[:, j["neck"]] - p[:, j["waist"]], axis=1))
    return float(np.median(p[:, j["waist"], 2]) - WAIST_HEIGHT_PER_TRUNK * trunk)


def _sensor_set(trial) -> str:
    """The recording session (same sensors) of a NuiSI trial: the folder of its files."""
    import os
    return os.path.dirname(next(iter(trial.source["files"].values())))


def register_all(trials, registration: str = "own", **fit_options):
    """:func:`register_trials` for a mixed set: the recordings with contact fitted on their own
    repetitions (``registration="own"``) or, with ``"others"``, each transferred from the
    *other* contact recordings of the same session (the same sensors: NuiSI v1's three contact
    file pairs; a session with one contact recording, v2's rocket, keeps its own fit); a
    recording without contact (the wave) is transferred from every contact recording of its
    session, and is a RecordingError when there is none."""
    if registration not in ("own", "others"):
        raise ValueError(f"registration must be 'own' or 'others', got {registration!r}")
    keys, session = {}, {}
    for t in trials:
        keys.setdefault(recording_key(t), interaction_kind(t))
        session.setdefault(recording_key(t), _sensor_set(t))
    contact = {k for k, kind in keys.items() if kind in CONTACT_JOINTS}
    _, own = register_trials([t for t in trials if recording_key(t) in contact], **fit_options) \
        if contact else ([], {})
    given = {}
    for k in keys:
        mates = [own[c] for c in sorted(contact) if session[c] == session[k] and c != k]
        if k not in contact:
            if not mates:
                raise RecordingError(f"{k}: behaviour {keys[k]!r} has no contact to register on and "
                                     f"no recording with contact from the same sensors "
                                     f"({session[k]}) to transfer the frame from")
            given[k] = mates
        elif registration == "others" and mates:
            given[k] = mates
    return register_trials(trials, given=given, **fit_options)


def load_registered(root, interactions=INTERACTIONS, partner: int = 1, rate: float | None = None,
                    registration: str = "own", **fit_options):
    """Recordings of the NuiSI root (``<root>/v1/<interaction>_agent{1,2}.npz``; ``"rocket"``:
    ``<root>/v2``) with person / agent ``partner`` as the partner, registered by
    :func:`register_all` (the v1 contact recordings are also read where they are the
    wave's or ``"others"``' sources): (trials of ``interactions`` with shared_frame True,
    {interaction: Registration})."""
    import os
    from . import nuisi
    from ..contract import MODEL_RATE_HZ
    rate = MODEL_RATE_HZ if rate is None else rate
    bad = [n for n in interactions if n not in INTERACTIONS + ("wave1",)]
    if bad:
        raise ValueError(f"interaction must be one of {', '.join(INTERACTIONS + ('wave1',))}, "
                         f"got {bad[0]!r}")
    # the v1 contact recordings are the wave's and "others"' sources
    need_v1 = "wave1" in interactions or (registration == "others" and any(
        n != "rocket" for n in interactions))
    names = [n for n in INTERACTIONS if n != "rocket"] if need_v1 else []
    names += [n for n in interactions if n not in names]
    trials = []
    for name in names:
        if name == "rocket":
            trials += nuisi.load_v2(os.path.join(root, "v2"), rate, partner_person=partner)
        else:
            trials += nuisi.load_v1_pair(os.path.join(root, "v1"), name, rate, partner_agent=partner)
    out, regs = register_all(trials, registration, **fit_options)
    by_name = {k.split(":", 1)[1]: r for k, r in regs.items()}
    keep = set(interactions)
    return ([t for t in out if recording_key(t).split(":", 1)[1] in keep],
            {n: by_name[n] for n in interactions})


def swap_trials(root, interactions=INTERACTIONS, rate: float | None = None,
                registration: str = "own", **fit_options):
    """Both role assignments of every registered recording, the NuiSI "swap" split of
    :func:`nuisi.evaluation_trials` in one shared frame: each trial's ``group`` is its role
    assignment ``"partner=1"`` / ``"partner=2"`` (leave-one-group-out trains with person 1
    observed and tests with person 2 observed, and the reverse), its repetition name kept in
    ``source["repetition_group"]``. Returns (trials, {interaction: Registration})."""
    import dataclasses
    out, regs = [], {}
    for a in (1, 2):
        trials, reg = load_registered(root, interactions, partner=a, rate=rate,
                                      registration=registration, **fit_options)
        for n in interactions:
            regs.setdefault(n, reg[n])   # the same fit whichever role person 1 plays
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
