"""Replay demonstrations on the free-standing simulated NAO, without ROS, faster than real time.

    python -m studies.balance_replay [BAG ...] [--margin M] [--sweep] [--json F]

For each demonstration bag (default: the held-out trials of the twelve martial-arts defences,
the high five and the handover in bags/manifest.json) the demonstrator's recorded postures (the
robot's part) go through the same chain as the ROS graph's retarget node: the human-to-NAO
correspondence, the balance IK (:mod:`nao_retarget.balance`) and the safety filter, into the
floating-base MuJoCo NAO standing on the floor with friction; :mod:`.balance_eval` judges the
result. Printed: one row per trial (fell, minimum support margin, foot slip, hand error in the
simulator and in the IK, the fixed-torso IK's hand error for reference, wall time).

``--sweep``: the trade-off between the hand error and the balance margin, for CoM margins of
0 to 7.5 cm (IK and simulator; the two-foot polygon's inradius is 8.1 cm), written to ``--json``. ``--fixed-reference``: also replay each
trial with the torso fixed in the air and the fixed-torso IK (the old main job) for the hand
error it gives in the simulator.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import json
import os
import sys
import time

import numpy as np

__all__ = ["replay_trial", "held_out_trials", "sweep", "main"]

DEFAULT_TASKS = ("martial_arts", "high_five", "handover")


def held_out_trials(bags_dir, tasks=DEFAULT_TASKS):
    """Paths of the held-out trials of ``tasks`` listed in ``bags_dir``/manifest.json."""
    path = os.path.join(bags_dir, "manifest.json")
    with open(path) as f:
        manifest = json.load(f)
    out = [os.path.join(bags_dir, b["path"]) for b in manifest["bags"]
           if b["split"] == "held_out" and b["task"] in tasks]
    if not out:
        raise ValueError(f"{path}: no held-out trials of {tasks}")
    return out


def replay_trial(bag, com_margin=0.02, rate=10.0, settle=1.0, sim=None, ik=None, fixed_ik=None,
                 interpolate=True, frames=None):
    """One demonstration on the floating NAO; returns the monitor's summary plus IK figures.

    The retarget node sends a position command per response (``rate``); with ``interpolate``
    the simulator's setpoint moves linearly to each new command over one period (with velocity
    feed-forward), as ``nao_sim`` does with ``command_interpolation``."""
    from interaction_learning.bagio import read_demonstration_bag
    from nao_retarget import nao_model as nm
    from nao_retarget.balance import BalanceIK, pelvis_rotation
    from nao_retarget.correspondence import HumanToNao
    from nao_retarget.safety import SafetyFilter
    from .balance_eval import BalanceMonitor
    from nao_sim_bridge.sim import NaoSim
    t0 = time.perf_counter()
    demo = read_demonstration_bag(bag)
    _, A, _ = demo.aligned(rate)
    if frames is not None:
        A = A[:frames]
    own = sim is None
    sim = sim or NaoSim(floating=True)
    sim.reset()
    ik = ik or BalanceIK(com_margin=com_margin)
    ik.reset()
    mapping = HumanToNao()
    safety = SafetyFilter()
    safety.reset(ik.joints)
    monitor = BalanceMonitor(sim.model)
    names = nm.JOINT_NAMES
    q_cmd = ik.joints
    sim.set_command(names, q_cmd)
    sim.step(int(settle / sim.model.opt.timestep))
    monitor.start(sim.data)
    period = int(round(1.0 / (rate * sim.model.opt.timestep)))
    n_sub = 10                                   # monitor samples per command
    sub_steps = max(1, period // n_sub)
    ik_hand, ik_margin, ik_times, fixed_hand = [], [], [], []
    q_fixed = None
    for k, a in enumerate(A):
        targets = mapping.targets(a)
        R = pelvis_rotation(a)
        s0 = time.thread_time()        # CPU time: the machine may be shared
        r = ik.step(targets, 1.0 / rate, R)
        ik_times.append(time.thread_time() - s0)
        ik_hand += list(r.hand_errors.values())
        ik_margin.append(r.support_margin)
        if fixed_ik is not None:
            rf = fixed_ik.solve(targets, q_fixed)
            q_fixed = rf.q
            fixed_hand += [rf.position_residuals[h] for h in ("left_hand", "right_hand")]
        q_cmd = safety(r.q, sim.time)      # the safety filter's clock: simulated time here
        sim.set_command(names, q_cmd, duration=1.0 / rate if interpolate else 0.0)
        for i in range(n_sub):
            sim.step(sub_steps)
            monitor.update(sim.data, sim.time, targets, R, r.torso_height_target)
    out = monitor.summary()
    out.update(trial=os.path.relpath(bag, os.path.dirname(os.path.dirname(bag))),
               behavior=demo.behavior, frames=len(A),
               ik_hand_error_cm=round(100 * float(np.median(ik_hand)), 2),
               ik_min_support_margin_cm=round(100 * float(np.min(ik_margin)), 2),
               ik_ms_p50=round(1e3 * float(np.median(ik_times)), 2),
               ik_ms_p99=round(1e3 * float(np.percentile(ik_times, 99)), 2),
               com_margin_cm=round(100 * com_margin, 2), wall_s=round(time.perf_counter() - t0, 2))
    if fixed_hand:
        out["fixed_torso_hand_error_cm"] = round(100 * float(np.median(fixed_hand)), 2)
    if own:
        sim.close()
    return out


def replay_fixed_trial(bag, sim, ik, rate=10.0, settle=1.0):
    """The reference: the same demonstration with the torso fixed in the air (the main job's
    old set-up) and the fixed-torso IK; median hand error (m) in the simulator, torso frame."""
    import mujoco
    from interaction_learning.bagio import read_demonstration_bag
    from nao_retarget import nao_model as nm
    from nao_retarget.correspondence import HumanToNao
    from nao_retarget.safety import SafetyFilter
    _, A, _ = read_demonstration_bag(bag).aligned(rate)
    sim.reset()
    mapping, safety = HumanToNao(), SafetyFilter()
    q = np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES])
    safety.reset(q)
    sim.set_command(nm.JOINT_NAMES, q)
    sim.step(int(settle / sim.model.opt.timestep))
    sites = {k: mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, s)
             for k, s in (("left_hand", "l_gripper"), ("right_hand", "r_gripper"))}
    torso = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    period = int(round(1.0 / (rate * sim.model.opt.timestep)))
    errors, q_ik = [], None
    for a in A:
        targets = mapping.targets(a)
        r = ik.solve(targets, q_ik)
        q_ik = r.q
        sim.set_command(nm.JOINT_NAMES, safety(r.q, sim.time), duration=1.0 / rate)
        for _ in range(10):
            sim.step(period // 10)
            T, Rt = sim.data.xpos[torso], sim.data.xmat[torso].reshape(3, 3)
            errors += [float(np.linalg.norm(Rt.T @ (sim.data.site_xpos[s] - T) - targets[k][0]))
                       for k, s in sites.items()]
    return float(np.median(errors))


def sweep(bags, margins=(0.0, 0.04, 0.06, 0.07, 0.075), frames=None):
    """Hand error vs balance margin: for each CoM margin, median hand error and the smallest
    support margin over the trials, in the IK and in the simulator."""
    from nao_sim_bridge.sim import NaoSim
    sim = NaoSim(floating=True)
    rows = []
    try:
        for m in margins:
            rs = [replay_trial(b, com_margin=m, sim=sim, frames=frames) for b in bags]
            rows.append(dict(com_margin_cm=round(100 * m, 2),
                             hand_error_cm=float(np.median([r["hand_error_cm"] for r in rs])),
                             ik_hand_error_cm=float(np.median([r["ik_hand_error_cm"] for r in rs])),
                             min_support_margin_cm=float(min(r["min_support_margin_cm"] for r in rs)),
                             ik_min_support_margin_cm=float(min(r["ik_min_support_margin_cm"] for r in rs)),
                             falls=int(sum(r["fell"] for r in rs))))
    finally:
        sim.close()
    return rows


def format_table(rows):
    """Markdown table of :func:`replay_trial` rows (hand errors: median over the trial)."""
    ref = any("fixed_torso_sim_hand_error_cm" in r for r in rows)
    head = (f"| {'trial':32s} | fell | min margin cm | foot slip cm | max tilt deg | hand err cm (sim) | "
            f"hand err cm (IK) | fixed-torso IK cm |" + (" fixed-torso sim cm |" if ref else "")
            + " IK ms p50 |")
    lines = [head, "|" + "|".join("-" * (len(c)) for c in head.split("|")[1:-1]) + "|"]
    nan = float("nan")
    for r in rows:
        lines.append(f"| {r['trial']:32s} | {'YES' if r['fell'] else 'no':4s} | {r['min_support_margin_cm']:13.2f} | "
                     f"{r['foot_slip_cm']:12.2f} | {r['max_tilt_deg']:12.1f} | {r['hand_error_cm']:17.2f} | "
                     f"{r['ik_hand_error_cm']:16.2f} | {r.get('fixed_torso_hand_error_cm', nan):17.2f} |"
                     + (f" {r.get('fixed_torso_sim_hand_error_cm', nan):18.2f} |" if ref else "")
                     + f" {r['ik_ms_p50']:9.2f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="balance_replay", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="*", help="demonstration bag folders (default: held-out trials)")
    ap.add_argument("--bags-dir", default="bags", help="folder with manifest.json (default bags/)")
    ap.add_argument("--margin", type=float, default=0.02, help="CoM margin inside the support polygon, m")
    ap.add_argument("--sweep", action="store_true", help="hand error vs margin trade-off")
    ap.add_argument("--frames", type=int, default=None, help="only the first N frames of each trial")
    ap.add_argument("--json", default=None, help="write the rows (and sweep) as JSON")
    ap.add_argument("--fixed-reference", action="store_true",
                    help="also the fixed-torso simulator's hand error per trial")
    args = ap.parse_args(argv)
    if not 0 <= args.margin < 0.1:
        ap.error(f"--margin must be in [0, 0.1) m, got {args.margin}")
    try:
        bags = args.bags or held_out_trials(args.bags_dir)
    except (OSError, ValueError) as exc:
        ap.error(str(exc))
    from nao_retarget.ik import NaoIK
    from nao_sim_bridge.sim import NaoSim
    sim = NaoSim(floating=True)
    sim_fixed = NaoSim(floating=False) if args.fixed_reference else None
    fixed = NaoIK()
    rows = []
    t0 = time.perf_counter()
    try:
        for b in bags:
            rows.append(replay_trial(b, com_margin=args.margin, sim=sim, fixed_ik=fixed, frames=args.frames))
            if sim_fixed is not None:
                rows[-1]["fixed_torso_sim_hand_error_cm"] = round(100 * replay_fixed_trial(b, sim_fixed, fixed), 2)
            print(f"  {rows[-1]['trial']}: fell={rows[-1]['fell']} ({rows[-1]['wall_s']} s)", file=sys.stderr, flush=True)
    finally:
        sim.close()
        if sim_fixed is not None:
            sim_fixed.close()
    print(format_table(rows))
    sim_s = sum(r["frames"] for r in rows) / 10.0
    print(f"\n{len(rows)} trials, {sum(r['fell'] for r in rows)} falls; hand error median "
          f"{np.median([r['hand_error_cm'] for r in rows]):.2f} cm (sim), "
          f"{np.median([r['ik_hand_error_cm'] for r in rows]):.2f} cm (IK), fixed-torso IK "
          f"{np.median([r['fixed_torso_hand_error_cm'] for r in rows]):.2f} cm"
          + (f", fixed-torso sim {np.median([r['fixed_torso_sim_hand_error_cm'] for r in rows]):.2f} cm"
             if args.fixed_reference else "") + f"; {sim_s:.0f} s of "
          f"motion replayed in {time.perf_counter() - t0:.1f} s wall")
    result = {"trials": rows}
    if args.sweep:
        result["sweep"] = sweep(bags, frames=args.frames)
        for s in result["sweep"]:
            print(f"  margin {s['com_margin_cm']:.0f} cm: hand error {s['hand_error_cm']:.2f} cm (IK "
                  f"{s['ik_hand_error_cm']:.2f}), min support margin {s['min_support_margin_cm']:.2f} cm, "
                  f"falls {s['falls']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
