"""Balance figures for the main job's report: the free-standing NAO, judged from a recording of
the ROS graph (``/nao/joint_states`` + ``/nao/odom``) and from the ROS-free replays.

* :func:`recorded_balance` - per replayed trial of a recording: fell, minimum support margin,
  foot slip, hand error (:class:`.balance_eval.BalanceMonitor` on the recorded states, the hand
  targets from the recorded ``/interaction/response``);
* :func:`offline_balance` - :mod:`.balance_replay` over the defences (table) and a CoM-margin
  sweep (:func:`tradeoff_figure`: hand error vs balance margin);
* :func:`set_state` - put a recorded state into a simulator for a snapshot.
"""
from __future__ import annotations

import bisect
import os

import mujoco
import numpy as np

from interaction_ros.topics import NAO_JOINT_STATES, NAO_ODOM, RESPONSE, bag_topic
from interaction_ros.stamps import stamp_to_ns

__all__ = ["recorded_balance", "offline_balance", "tradeoff_figure", "set_state", "odom_base"]


def odom_base(odom) -> np.ndarray:
    """(7,) MuJoCo free-joint qpos (x, y, z, qw, qx, qy, qz) from a nav_msgs/Odometry."""
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    return np.array([p.x, p.y, p.z, o.w, o.x, o.y, o.z], dtype=float)


def _stamp(m):
    return stamp_to_ns(m.header.stamp)


def set_state(model, data, joint_state, odom=None):
    """Recorded JointState (+ Odometry for the floating base) -> ``data`` (mj_forward done)."""
    from .balance_eval import qpos_from_state
    base = odom_base(odom) if odom is not None else model.qpos0[:7]
    if model.nq >= 7 and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE:
        data.qpos[:] = qpos_from_state(model, base, dict(zip(joint_state.name, joint_state.position)))
    else:
        for n, v in zip(joint_state.name, joint_state.position):
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
            if j >= 0:
                data.qpos[model.jnt_qposadr[j]] = v
    mujoco.mj_forward(model, data)


def recorded_balance(data, segments, model=None):
    """``data``: {topic: [(log time ns, msg)]} of the recording; ``segments``: [(label, trial,
    wall t0 s, wall t1 s)]. Returns {trial: BalanceMonitor summary}; a trial whose recording has
    no odometry (fixed torso) gets ``{"floating": False}``."""
    from interaction_learning import skeleton as sk
    from nao_retarget.balance import BalanceIK, pelvis_rotation, torso_height_target
    from nao_retarget.correspondence import HumanToNao
    from .balance_eval import BalanceMonitor
    from nao_sim_bridge.sim import NaoSim
    states = data.get(bag_topic(NAO_JOINT_STATES), [])
    odoms = {_stamp(m): m for _, m in data.get(bag_topic(NAO_ODOM), [])}
    resp = sorted(data.get(bag_topic(RESPONSE), []), key=lambda x: x[0])
    resp_t = [t for t, _ in resp]
    own = model is None
    sim = NaoSim(floating=True) if own else None
    model = sim.model if own else model
    mdata = mujoco.MjData(model)
    mapping = HumanToNao()
    standing = BalanceIK().standing_height
    out = {}
    try:
        for label, trial, w0, w1 in segments:
            lo, hi = int(w0 * 1e9), int(w1 * 1e9) + int(0.5e9)
            seg = [(t, m) for t, m in states if lo <= t <= hi and _stamp(m) in odoms]
            if not seg:
                out[trial] = {"floating": False}
                continue
            mon = BalanceMonitor(model)
            cache = {}
            for t, js in seg:
                set_state(model, mdata, js, odoms[_stamp(js)])
                k = bisect.bisect_right(resp_t, t) - 1
                targets = R = h = None
                if k >= 0 and resp_t[k] >= lo:
                    if k not in cache:
                        m = resp[k][1]
                        pos = dict(zip(m.joint_names, m.positions))
                        a = np.array([pos[n] for n in sk.ANGLE_NAMES], dtype=float)
                        tg = mapping.targets(a)
                        Rk = pelvis_rotation(a)
                        cache[k] = (tg, Rk, torso_height_target(tg, Rk, standing))
                    targets, R, h = cache[k]
                mon.update(mdata, t * 1e-9, targets, R, h)
            out[trial] = mon.summary()
    finally:
        if own:
            sim.close()
    return out


def tradeoff_figure(rows, path):
    """Hand error vs CoM margin (IK and simulator) with the smallest support margin reached."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    m = [r["com_margin_cm"] for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    a1.plot(m, [r["hand_error_cm"] for r in rows], "o-", label="simulator (floating base)")
    a1.plot(m, [r["ik_hand_error_cm"] for r in rows], "s--", label="balance IK")
    a1.set_xlabel("CoM margin required inside the support polygon [cm]")
    a1.set_ylabel("median hand error [cm]")
    a1.grid(alpha=0.3)
    a1.legend()
    a2.plot([r["min_support_margin_cm"] for r in rows], [r["hand_error_cm"] for r in rows], "o-",
            label="simulator")
    a2.plot([r["ik_min_support_margin_cm"] for r in rows], [r["ik_hand_error_cm"] for r in rows], "s--",
            label="balance IK")
    for r in rows:
        a2.annotate(f"{r['com_margin_cm']:g} cm" + (f", {r['falls']} falls" if r["falls"] else ""),
                    (r["min_support_margin_cm"], r["hand_error_cm"]), fontsize=8)
    a2.set_xlabel("smallest support margin over the trials [cm]")
    a2.set_ylabel("median hand error [cm]")
    a2.grid(alpha=0.3)
    a2.legend()
    fig.suptitle("Balance vs hand tracking: the free-standing NAO (CoM-margin sweep)")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


SWEEP_TRIALS = ("martial_arts/kick_left_low_03", "martial_arts/kick_right_low_03",
                "martial_arts/hook_left_03", "martial_arts/punch_right_high_03")


def offline_balance(bags_dir, report_dir, quick=False, log=print):
    """The ROS-free replays of the defences (:mod:`.balance_replay`) and the trade-off sweep.
    ``quick``: a kneeling defence, the high five and the handover; a two-margin sweep on part
    of the kneel. Returns {"rows": [...], "sweep": [...], "figure": path}."""
    from nao_retarget.ik import NaoIK
    from .balance_replay import held_out_trials, replay_trial, sweep
    from nao_sim_bridge.sim import NaoSim
    if quick:
        bags = [os.path.join(bags_dir, p) for p in ("martial_arts/kick_left_low_03", "high_five/high_five_03",
                                                    "handover/handover_03")]
        sweep_bags, margins, frames = [os.path.join(bags_dir, SWEEP_TRIALS[0])], (0.0, 0.07), None
    else:
        bags = held_out_trials(bags_dir)
        sweep_bags, margins, frames = [os.path.join(bags_dir, p) for p in SWEEP_TRIALS], \
            (0.0, 0.04, 0.06, 0.07, 0.075), None
    sim = NaoSim(floating=True)
    fixed = NaoIK()
    rows = []
    try:
        for b in bags:
            rows.append(replay_trial(b, sim=sim, fixed_ik=fixed))
            log(f"   balance replay {rows[-1]['trial']}: fell {rows[-1]['fell']}, margin "
                f"{rows[-1]['min_support_margin_cm']} cm, hand error {rows[-1]['hand_error_cm']} cm")
    finally:
        sim.close()
    rows_sweep = sweep(sweep_bags, margins=margins, frames=frames)
    fig = tradeoff_figure(rows_sweep, os.path.join(report_dir, "fig_balance_tradeoff.png"))
    return {"rows": rows, "sweep": rows_sweep, "figure": fig}
