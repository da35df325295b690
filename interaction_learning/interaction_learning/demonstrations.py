"""Generator of plausible two-person interactions for the paper's four tasks.

No two-person Kinect recordings ship with the project, so this synthesises them on the canonical
skeleton (:mod:`.skeleton`, a 175 cm adult): the *opponent* attacks (or offers), the
*demonstrator* (the part the robot will play) answers. Each behaviour is a sequence of key
postures blended with minimum-jerk timing. Per trial, seeded: onset, durations and reaction
delay vary (+-15 %), the attack's height and direction vary continuously, and the defence is
computed from the *actual* attack of that trial (the block's height follows the punch's height,
the blocking arm is the one on the side the blow comes from), so a model that ignores the
attack cannot do well. Sensor noise (white, 0.5 deg) and a slow drift are added.

Tasks and behaviours:
* boxing: ``punch_{left,right}_{high,centre,low}`` (6)
* martial_arts: ``punch_{left,right}_{high,low}``, ``kick_{left,right}_{high,low}``,
  ``hook_{left,right}``, ``uppercut_{left,right}`` (12); a low kick is answered by kneeling
  and blocking low with one arm, a high kick by a two-arm block
* high_five: ``high_five`` (1)
* handover: ``handover`` (1): the opponent offers an object, the demonstrator takes it

Heights: ``high`` = 1, ``centre`` = 0.5, ``low`` = 0 on a continuous scale (``height=`` overrides,
e.g. for the generalisation experiment).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import skeleton as sk

__all__ = ["TASKS", "GeneratedTrial", "generate_trial", "behavior_names", "min_jerk"]

TASKS = {
    "boxing": [f"punch_{s}_{h}" for s in ("left", "right") for h in ("high", "centre", "low")],
    "martial_arts": ([f"punch_{s}_{h}" for s in ("left", "right") for h in ("high", "low")]
                     + [f"kick_{s}_{h}" for s in ("left", "right") for h in ("high", "low")]
                     + [f"hook_{s}" for s in ("left", "right")]
                     + [f"uppercut_{s}" for s in ("left", "right")]),
    "high_five": ["high_five"],
    "handover": ["handover"],
}
HEIGHTS = {"high": 1.0, "centre": 0.5, "low": 0.0}
SEPARATION_CM = 95.0     # distance between the two people's hips


def behavior_names():
    return sorted({b for v in TASKS.values() for b in v})


def min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)


@dataclass
class GeneratedTrial:
    behavior: str
    rate: float
    opponent: np.ndarray           # (T, 54) canonical angles, rad
    demonstrator: np.ndarray       # (T, 54)
    opponent_root: np.ndarray      # (T, 3) hips position, cm
    demonstrator_root: np.ndarray  # (T, 3)
    height: float                  # attack height actually used (0 low .. 1 high)
    onset: float                   # attack onset, s


_IDX = {name: i for i, name in enumerate(sk.ANGLE_NAMES)}


def _pose(**deg) -> np.ndarray:
    """A posture (54,) from keyword angles in degrees: Joint_axis=value, e.g. LeftArm_x=-90."""
    v = np.zeros(len(sk.ANGLE_NAMES))
    for key, val in deg.items():
        joint, axis = key.rsplit("_", 1)
        v[_IDX[f"{joint}.{axis}"]] = np.radians(val)
    return v


def _mirror(side: str, **deg) -> dict:
    """Angles for one side's limb given as Side* keys: SideArm_z=... -> LeftArm_z (or Right
    with the sign of z and y flipped, the mirror image through the sagittal plane)."""
    out = {}
    for key, val in deg.items():
        joint, axis = key.rsplit("_", 1)
        joint = joint.replace("Side", "Left" if side == "left" else "Right")
        if side == "right" and axis in ("z", "y"):
            val = -val
        out[f"{joint}_{axis}"] = val
    return out


REST = dict(LeftArm_z=8, RightArm_z=-8, LeftForeArm_x=-12, RightForeArm_x=-12)
GUARD = dict(LeftArm_x=-35, LeftArm_z=18, LeftForeArm_x=-115, LeftForeArm_y=20,
             RightArm_x=-35, RightArm_z=-18, RightForeArm_x=-115, RightForeArm_y=-20)


def _other(side):
    return "right" if side == "left" else "left"


def _with(base: dict, **over) -> dict:
    d = dict(base)
    d.update(over)
    return d


def _arm_guard(side):
    return {k: v for k, v in GUARD.items() if k.startswith("Left" if side == "left" else "Right")}


def _attack_pose(kind, side, h, rng):
    """Opponent's peak posture for an attack; h in [0, 1] is the height."""
    jitter = rng.normal(0.0, 4.0)   # direction variation, degrees
    if kind == "punch":
        arm = _mirror(side, SideArm_x=-(60 + 55 * h), SideArm_z=-6 + jitter, SideForeArm_x=-6)
        return _with(_with(GUARD, **arm), Spine_y=(-14 if side == "left" else 14) + jitter / 2)
    if kind == "hook":
        arm = _mirror(side, SideArm_x=-85, SideArm_z=55 + jitter, SideArm_y=-30, SideForeArm_x=-95)
        return _with(_with(GUARD, **arm), Spine_y=(-25 if side == "left" else 25))
    if kind == "uppercut":
        arm = _mirror(side, SideArm_x=-(50 + 30 * h), SideArm_z=-5 + jitter, SideForeArm_x=-135)
        return _with(_with(GUARD, **arm), Spine_x=-6)
    if kind == "kick":
        leg = _mirror(side, SideUpLeg_x=-(35 + 55 * h), SideUpLeg_z=-4 + jitter, SideLeg_x=8)
        support = _mirror(_other(side), SideLeg_x=12, SideUpLeg_x=-6)
        return _with(_with(_with(GUARD, **leg), **support), Spine_x=-(4 + 10 * h))
    raise ValueError(kind)


def _defence_pose(kind, side, h):
    """Demonstrator's answer to an attack with the opponent's ``side`` limb at height h.

    Facing each other, a blow from the opponent's right arrives on the defender's left, so
    the blocking arm is the other side's name."""
    block = _other(side)
    if kind in ("punch", "uppercut"):
        # Low: arm swept down-forward, nearly straight; centre: forearm upright before the
        # chest; high: forearm above the forehead. Continuous in h.
        arm = _mirror(block, SideArm_x=-(30 + 70 * h), SideArm_z=15 + 20 * h,
                      SideForeArm_x=-(10 + 170 * h - 100 * h * h), SideForeArm_y=20 * h)
        return _with(_with(GUARD, **arm), Spine_x=-4 + 10 * (1 - h),
                     Spine_y=(-8 if block == "left" else 8))
    if kind == "hook":
        arm = _mirror(block, SideArm_x=-40, SideArm_z=70, SideForeArm_x=-140, SideForeArm_y=10)
        return _with(_with(GUARD, **arm), Head_z=(-8 if block == "left" else 8))
    if kind == "kick" and h < 0.5:
        # Kneel and block low with one arm.
        legs = dict(LeftUpLeg_x=-75, LeftLeg_x=105, LeftFoot_x=-25,
                    RightUpLeg_x=-20, RightLeg_x=110, RightFoot_x=-10)
        arm = _mirror(block, SideArm_x=-25, SideArm_z=20, SideForeArm_x=-40)
        return _with(_with(_with(GUARD, **legs), **arm), Spine_x=18)
    if kind == "kick":
        arms = dict(_mirror(block, SideArm_x=-45, SideArm_z=60, SideForeArm_x=-110),
                    **_mirror(_other(block), SideArm_x=-70, SideArm_z=25, SideForeArm_x=-100))
        return _with(_with(GUARD, **arms), Spine_z=(-10 if block == "left" else 10))
    raise ValueError(kind)


def _trajectory(times, keys):
    """Blend key postures [(t_i, pose_i)] with minimum-jerk segments; holds at the ends."""
    out = np.repeat(keys[0][1][None], len(times), axis=0)
    for (t0, p0), (t1, p1) in zip(keys[:-1], keys[1:]):
        s = min_jerk((times - t0) / max(t1 - t0, 1e-6))[:, None]
        seg = (times >= t0)[:, None]
        out = np.where(seg, p0 + s * (p1 - p0), out)
    return out


def generate_trial(behavior: str, rng: np.random.Generator, rate: float = 30.0,
                   duration: float = 5.0, height: float | None = None,
                   noise_deg: float = 0.5) -> GeneratedTrial:
    """One two-person trial of ``behavior`` (see module docstring), seeded by ``rng``."""
    if behavior not in behavior_names():
        raise ValueError(f"unknown behaviour {behavior!r}; known: {behavior_names()}")
    t = np.arange(int(round(duration * rate))) / rate
    v = lambda x: x * rng.uniform(0.85, 1.15)   # noqa: E731  timing variation
    onset = v(2.0)   # a rest lead-in fills the temporal window (tau = 20 at 10 Hz is 2 s)
    rest = _pose(**REST)
    guard = _pose(**GUARD)
    parts = behavior.split("_")
    kind = parts[0]

    if kind in ("punch", "hook", "uppercut", "kick"):
        side = parts[1]
        nominal = HEIGHTS[parts[2]] if len(parts) > 2 else 0.5
        h = float(np.clip((nominal if height is None else height) + rng.normal(0, 0.06), -0.1, 1.1))
        strike, hold, back = v(0.35 if kind != "kick" else 0.45), v(0.35), v(0.5)
        react = rng.uniform(0.15, 0.28)
        attack = _pose(**_attack_pose(kind, side, h, rng))
        defence = _pose(**_defence_pose(kind, side, h))
        t_peak = onset + 0.25 + strike
        opp = _trajectory(t, [(0.0, rest), (onset, guard), (onset + 0.25, guard),
                              (t_peak, attack), (t_peak + hold, attack),
                              (t_peak + hold + back, guard)])
        t_def = onset + 0.25 + react
        dem = _trajectory(t, [(0.0, rest), (onset + react * 0.5, guard), (t_def, guard),
                              (t_def + 0.6 * strike, defence), (t_peak + hold + 0.1, defence),
                              (t_peak + hold + 0.1 + back, guard)])
    elif kind == "high":      # high five
        h = 1.0 if height is None else height
        up = lambda: _pose(**_with(REST, RightArm_x=-(150 + rng.normal(0, 5)), RightArm_z=-15,  # noqa: E731
                                   RightForeArm_x=-15))
        lift, hold, back = v(0.55), v(0.25), v(0.6)
        react = rng.uniform(0.12, 0.25)
        opp = _trajectory(t, [(0.0, rest), (onset, rest), (onset + lift, up()),
                              (onset + lift + hold, up()), (onset + lift + hold + back, rest)])
        dem = _trajectory(t, [(0.0, rest), (onset + react, rest), (onset + lift, up()),
                              (onset + lift + hold, up()), (onset + lift + hold + back + 0.1, rest)])
    else:                     # handover
        h = float(np.clip(0.5 + rng.normal(0, 0.1), 0, 1)) if height is None else height
        offer = _pose(**_with(REST, RightArm_x=-(55 + 30 * h), RightArm_z=8, RightForeArm_x=-35))
        take = _pose(**_with(REST, RightArm_x=-(50 + 30 * h), RightArm_z=10, RightForeArm_x=-45))
        hold_obj = _pose(**_with(REST, RightArm_x=-20, RightForeArm_x=-95))
        reach, wait, back = v(0.7), v(0.4), v(0.7)
        opp = _trajectory(t, [(0.0, rest), (onset, rest), (onset + reach, offer),
                              (onset + reach + wait + 0.3, offer),
                              (onset + reach + wait + 0.3 + back, rest)])
        dem = _trajectory(t, [(0.0, rest), (onset + 0.3, rest), (onset + reach + 0.25, take),
                              (onset + reach + wait + 0.25, take),
                              (onset + reach + wait + 0.25 + back, hold_obj)])

    def sensor(x):
        drift = np.cumsum(rng.normal(0, np.radians(0.05), size=x.shape), axis=0)
        return x + drift + rng.normal(0, np.radians(noise_deg), size=x.shape)

    # Face each other: the opponent at the origin facing +Z, the demonstrator facing -Z.
    opp = sensor(opp)
    dem = sensor(dem)
    dem[:, _IDX["Hips.y"]] += np.pi
    hips = sk.default_offsets()["Hips"]
    opp_root = np.tile(hips, (len(t), 1))
    dem_root = np.tile(hips + np.array([0.0, 0.0, SEPARATION_CM]), (len(t), 1))
    if kind == "kick" and h < 0.5:
        # The kneeling defender's hips go down with the bent knees.
        knee = dem[:, _IDX["LeftLeg.x"]] / np.radians(105)
        dem_root[:, 1] -= 38.0 * np.clip(knee, 0, 1)
    return GeneratedTrial(behavior=behavior, rate=rate, opponent=opp, demonstrator=dem,
                 opponent_root=opp_root, demonstrator_root=dem_root, height=h, onset=onset)


def world_positions(trial: GeneratedTrial):
    """Both people's canonical joints in one world frame: (opponent (T, 18, 3), demonstrator
    (T, 18, 3)) in metres, z up (the generator's Y-up frame turned as the BVH importer turns
    it, (x, y, z) -> (z, x, y)), joints :data:`skeleton.JOINTS`; for the contact metric."""
    turn = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    out = []
    for angles, root in ((trial.opponent, trial.opponent_root),
                         (trial.demonstrator, trial.demonstrator_root)):
        p, _ = sk.global_pose(angles, None, root)
        out.append((p / 100.0) @ turn.T)
    return out[0], out[1]
