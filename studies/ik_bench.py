"""CPU cost and quality of the balance IK per command, on the sample bags' real postures.

    python -m studies.ik_bench [BAG ...] [--rate HZ] [--agent demonstrator|opponent|both]
                                   [--compare] [--reference] [--json F]

Each trial's recorded postures (default: the held-out martial-arts trials in bags/manifest.json,
the demonstrator's part -- the robot's -- and, with ``--agent both`` (the default), also the opponent's, whose
kicks exercise the single-support path) go through what the retarget node does per response:
the human-to-NAO correspondence and pelvis tilt (``targets``), the balance IK
(:class:`nao_retarget.balance.BalanceIK` with the node's default settings, one ``step`` per frame
at ``--rate``) and the safety filter. Printed per configuration: CPU ms (``time.thread_time``,
so load on the other core counts little) of the IK step and of the whole command, median and
p99; QP iterates per frame; the hand error (m, median and max), the lowest CoM margin in the
support polygon, the worst planted-foot drift, and the frames breaking a joint limit, a
velocity limit or the CoM margin.

``--reference``: the IK with its convergence shortcuts off (``fast=False``: the step-norm test
alone, as before the speed-up). ``--compare``: both, and per frame the difference between them
(hand error, joint angles). A script that prints figures, not a timed test.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import json
import os
import sys
import time

import numpy as np

__all__ = ["command_stream", "replay", "summary", "main"]

DEFAULT_BAGS = os.path.join("bags", "martial_arts")


def command_stream(bag, rate=30.0, agent="demonstrator"):
    """(T, 54) canonical angles of one agent of a demonstration bag resampled at ``rate``."""
    from interaction_learning.bagio import read_demonstration_bag
    _, A, B = read_demonstration_bag(bag).aligned(rate)
    return A if agent == "demonstrator" else B


def replay(angles, ik, rate=30.0, mapping=None):
    """One stream of postures through correspondence -> balance IK -> safety filter, as the
    retarget node does per response. Returns per-frame arrays: ``q`` (T, 24) IK joints,
    ``hand`` (T, 2) hand errors (m), ``margin`` (T,) CoM margin (m) and ``required`` (T,) the
    margin the IK must keep there, ``foot`` (T,) worst planted-foot drift (m), ``iterations``,
    ``ik_ms`` and ``command_ms`` (CPU ms), ``success``, ``support`` (number of planted feet)."""
    from nao_retarget.balance import HAND_FRAMES, pelvis_rotation
    from nao_retarget.correspondence import HumanToNao
    from nao_retarget.safety import SafetyFilter
    mapping = mapping or HumanToNao()
    safety = SafetyFilter()
    ik.reset()
    safety.reset(ik.joints)
    T = len(angles)
    out = {"q": np.empty((T, 24)), "hand": np.full((T, 2), np.nan), "margin": np.empty(T),
           "required": np.empty(T), "foot": np.zeros(T), "iterations": np.empty(T, int),
           "ik_ms": np.empty(T), "command_ms": np.empty(T), "success": np.empty(T, bool),
           "support": np.empty(T, int)}
    dt = 1.0 / rate
    for k, a in enumerate(angles):
        t0 = time.thread_time()
        targets, R = mapping.targets(a), pelvis_rotation(a)
        t1 = time.thread_time()
        r = ik.step(targets, dt, R)
        t2 = time.thread_time()
        safety(r.q, k * dt)
        t3 = time.thread_time()
        out["ik_ms"][k], out["command_ms"][k] = 1e3 * (t2 - t1), 1e3 * (t3 - t0)
        out["q"][k] = r.q
        out["hand"][k] = [r.hand_errors.get(h, np.nan) for h in HAND_FRAMES]
        out["margin"][k], out["required"][k] = r.support_margin, ik._margin
        out["foot"][k] = max((e[0] for e in r.foot_errors.values()), default=0.0)
        out["iterations"][k], out["success"][k], out["support"][k] = r.iterations, r.success, len(r.support)
    return out


def summary(runs, rate=30.0, velocity_scale=0.5) -> dict:
    """Figures over the concatenated per-frame arrays of several :func:`replay` runs."""
    from nao_retarget import nao_model as nm
    lo, hi, vel = nm.limits()
    cat = {k: np.concatenate([r[k] for r in runs]) for k in runs[0]}
    # Slack 1e-6 rad: DAQP's primal feasibility tolerance (many iterates add up to it).
    over_limits = sum(int(np.sum(np.any((r["q"] < lo - 1e-6) | (r["q"] > hi + 1e-6), axis=1))) for r in runs)
    over_velocity = sum(int(np.sum(np.any(np.abs(np.diff(r["q"], axis=0)) > velocity_scale * vel / rate + 1e-6,
                                          axis=1))) for r in runs)
    hand = cat["hand"][np.isfinite(cat["hand"])]
    return {"frames": int(len(cat["ik_ms"])),
            "ik_ms_p50": float(np.median(cat["ik_ms"])), "ik_ms_p99": float(np.percentile(cat["ik_ms"], 99)),
            "command_ms_p50": float(np.median(cat["command_ms"])),
            "command_ms_p99": float(np.percentile(cat["command_ms"], 99)),
            "iterations_mean": float(np.mean(cat["iterations"])), "iterations_max": int(np.max(cat["iterations"])),
            "hand_error_m_p50": float(np.median(hand)), "hand_error_m_max": float(np.max(hand)),
            "min_com_margin_m": float(np.min(cat["margin"])),
            "com_margin_violations": int(np.sum(cat["margin"] < cat["required"] - 1e-4)),
            "max_foot_drift_m": float(np.max(cat["foot"])),
            "joint_limit_violations": over_limits, "velocity_violations": over_velocity,
            "qp_failures": int(np.sum(~cat["success"])),
            "single_support_frames": int(np.sum(cat["support"] == 1))}


def _print(label, s):
    print(f"{label:10s} frames {s['frames']}  IK CPU ms p50 {s['ik_ms_p50']:.3f} p99 {s['ik_ms_p99']:.3f}  "
          f"command CPU ms p50 {s['command_ms_p50']:.3f} p99 {s['command_ms_p99']:.3f}  "
          f"iterates mean {s['iterations_mean']:.2f} max {s['iterations_max']}")
    print(f"{'':10s} hand error m p50 {s['hand_error_m_p50']:.4f} max {s['hand_error_m_max']:.4f}  "
          f"min CoM margin m {s['min_com_margin_m']:.4f} (violations {s['com_margin_violations']})  "
          f"max foot drift m {s['max_foot_drift_m']:.2e}  joint-limit violations {s['joint_limit_violations']}  "
          f"velocity violations {s['velocity_violations']}  QP failures {s['qp_failures']}  "
          f"single-support frames {s['single_support_frames']}")


def main(argv=None):
    from interaction_learning.cli.args import ArgumentParser, number, output_file
    ap = ArgumentParser(prog="ik_bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                        epilog="Figures only: nothing is asserted (see test_balance.py).")
    ap.add_argument("bags", nargs="*", help=f"demonstration bags (default: the held-out trials under "
                                            f"{DEFAULT_BAGS} in its manifest.json)")
    ap.add_argument("--rate", type=number(float, 0, 1000, low_open=True, what="--rate"), default=30.0,
                    help="command rate, Hz (default 30)")
    ap.add_argument("--agent", choices=("demonstrator", "opponent", "both"), default="both",
                    help="whose postures NAO plays (default both: every trial twice)")
    ap.add_argument("--max-iterations", type=number(int, 1, 1000, what="--max-iterations"), default=8,
                    help="BalanceIK max_iterations (default 8, the retarget node's)")
    ap.add_argument("--reference", action="store_true", help="the IK without the convergence shortcuts")
    ap.add_argument("--compare", action="store_true", help="fast and reference, and their differences")
    ap.add_argument("--json", type=output_file, help="write the figures here")
    args = ap.parse_args(argv)
    from interaction_learning.dataset import held_out_bags

    from nao_retarget.balance import BalanceIK
    bags = args.bags
    if not bags and os.path.isdir(DEFAULT_BAGS):
        bags = sorted(held_out_bags([DEFAULT_BAGS]) & {os.path.abspath(os.path.join(DEFAULT_BAGS, d))
                                                     for d in os.listdir(DEFAULT_BAGS)})
    if not bags:
        ap.error(f"no bags given and no held-out trials under {DEFAULT_BAGS} (run from the repository top)")
    agents = ("demonstrator", "opponent") if args.agent == "both" else (args.agent,)
    try:
        streams = [(b, a, command_stream(b, args.rate, a)) for b in bags for a in agents]
    except (OSError, ValueError) as exc:        # bagio.BagError names the bag and the problem
        ap.error(str(exc))
    print(f"{len(streams)} streams from {len(bags)} bags at {args.rate:g} Hz, "
          f"{sum(len(s) for *_, s in streams)} frames; BLAS threads pinned "
          f"({os.environ.get('OPENBLAS_NUM_THREADS', '?')})")
    configs = [("reference", False), ("fast", True)] if args.compare else \
        [("reference" if args.reference else "fast", not args.reference)]
    results, runs = {}, {}
    for label, fast in configs:
        ik = BalanceIK(max_iterations=args.max_iterations, **({} if fast else {"fast": False}))
        runs[label] = [replay(s, ik, args.rate) for *_, s in streams]
        results[label] = summary(runs[label], args.rate)
        _print(label, results[label])
    if args.compare:
        from nao_retarget import nao_model as nm
        # The wrist yaws barely move the grippers (1.2 cm lever): the position targets leave
        # them nearly free, so they are compared apart.
        wy = [nm.JOINT_NAMES.index(n) for n in ("LWristYaw", "RWristYaw")]
        rest = [i for i in range(len(nm.JOINT_NAMES)) if i not in wy]
        dq = np.concatenate([np.max(np.abs(a["q"][:, rest] - b["q"][:, rest]), axis=1)
                             for a, b in zip(runs["reference"], runs["fast"])])
        dwy = np.concatenate([np.max(np.abs(a["q"][:, wy] - b["q"][:, wy]), axis=1)
                              for a, b in zip(runs["reference"], runs["fast"])])
        dh = np.concatenate([np.abs(a["hand"] - b["hand"]).ravel() for a, b in zip(runs["reference"], runs["fast"])])
        dh = dh[np.isfinite(dh)]
        results["difference"] = {"joint_rad_p50": float(np.median(dq)), "joint_rad_max": float(np.max(dq)),
                                 "wrist_yaw_rad_p50": float(np.median(dwy)), "wrist_yaw_rad_max": float(np.max(dwy)),
                                 "hand_error_m_p50": float(np.median(dh)), "hand_error_m_p99": float(np.percentile(dh, 99)),
                                 "hand_error_m_max": float(np.max(dh)),
                                 "ik_speedup_p50": results["reference"]["ik_ms_p50"] / results["fast"]["ik_ms_p50"]}
        d = results["difference"]
        print(f"fast vs reference, per frame: joints but the wrist yaws max |dq| p50 {d['joint_rad_p50']:.2e} "
              f"max {d['joint_rad_max']:.2e} rad, wrist yaws p50 {d['wrist_yaw_rad_p50']:.2e} max {d['wrist_yaw_rad_max']:.2e}; "
              f"hand error |d| p50 {d['hand_error_m_p50']:.2e} p99 {d['hand_error_m_p99']:.2e} max "
              f"{d['hand_error_m_max']:.2e} m; IK speed-up (p50) {d['ik_speedup_p50']:.2f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
