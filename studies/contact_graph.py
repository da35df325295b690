"""The contact model at the simulated NAO through the whole ROS graph, measured from the
simulator's own output. No rclpy: ``python -m studies.contact_sim`` runs the graph
(skeleton_ingest -> interaction_inference -> retarget -> nao_sim, ``pipeline.launch.py``) and
hands what it received here.

:func:`measure` rebuilds the free-standing NAO's state from what ``nao_sim`` published
(``nao/joint_states`` + ``nao/odom``, :func:`.balance_report.set_state` on the same MuJoCo model
the simulator runs, generated from :mod:`nao_retarget.nao_model`) and reads the right gripper's
world position from it, the fall flag and support margin from :class:`.balance_eval.BalanceMonitor`.
Per partner frame k (published at wall time ``t_k``) the hand is the last measured state
stamped before ``t_k + 1 / rate`` (when the next frame arrives: the period the graph had for
frame k, as :func:`.contact_replay.replay_contact_model` measures it after one period), the
contact target is retarget's (the partner's hand in NAO's torso frame pulled into reach,
:func:`nao_retarget.contact_target.into_reach`, placed at the measured torso's x, y and the
standing torso height, as the balance IK places its targets).
"""
from __future__ import annotations

import numpy as np

from interaction_ros.stamps import stamp_to_ns

__all__ = ["measure"]


def measure(scene, frame_times, states, odoms, phases=(), rate=10.0, settle=0.5, render=False):
    """``scene``: :func:`.contact_replay.meet_scene`'s dict; ``frame_times``: (T,) wall-clock s
    at which partner frame k was published; ``states``: [sensor_msgs/JointState] of
    ``nao/joint_states``; ``odoms``: [nav_msgs/Odometry] of ``nao/odom`` (paired with the states
    by stamp); ``phases``: [interaction_msgs/ContactPhase] (their stamps are the partner frames');
    the balance is judged from ``settle`` s before the first frame to one period after the last.
    Returns per-frame arrays (``hand``, ``target``, ``to_target``, ``to_partner``, ``weight``,
    ``partner_robot``: the partner in the world at the measured torso) and the summary
    (``within_3cm``, ``median_to_target_cm``, ``median_to_partner_cm``, ``within_radius``:
    within the contact radius scaled to NAO, ``reachable``: the partner's hand inside NAO's
    reach, ``fell``, ``balance``)."""
    import mujoco
    from nao_retarget.balance import BalanceIK
    from nao_retarget.contact_target import into_reach
    from .balance_eval import BalanceMonitor
    from .balance_report import set_state
    from nao_sim_bridge.sim import NaoSim

    frame_times = np.asarray(frame_times, dtype=float)
    T, period = len(frame_times), 1.0 / float(rate)
    P, hk, contact = scene["partner_torso"], scene["hand"], np.asarray(scene["contact"], bool)
    if len(P) != T:
        raise ValueError(f"{T} frame times for a scene of {len(P)} frames")
    by_stamp = {stamp_to_ns(o.header.stamp): o for o in odoms}
    samples = sorted(((stamp_to_ns(js.header.stamp) * 1e-9, js) for js in states
                      if stamp_to_ns(js.header.stamp) in by_stamp), key=lambda x: x[0])
    t0, t1 = frame_times[0] - settle, frame_times[-1] + period
    samples = [(t, js) for t, js in samples if t0 <= t <= t1]
    if not samples:
        raise ValueError("no nao/joint_states with a matching nao/odom while the partner was "
                         "streamed (is nao_sim running with floating:=true?)")
    standing = BalanceIK().standing_height
    sim = NaoSim(floating=True)
    try:
        model, data = sim.model, sim.data
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "r_gripper")
        torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        mon = BalanceMonitor(model)
        times = np.array([t for t, _ in samples])
        hands, torsos = np.zeros((len(samples), 3)), np.zeros((len(samples), 3))
        for i, (t, js) in enumerate(samples):
            set_state(model, data, js, by_stamp[stamp_to_ns(js.header.stamp)])
            mon.update(data, t)
            hands[i], torsos[i] = data.site_xpos[site], data.xpos[torso]
        idx = np.searchsorted(times, frame_times + period, side="right") - 1
        if np.any(idx < 0):
            raise ValueError("no measured state before the first partner frame's period ended")
        origin = np.column_stack([torsos[idx, :2], np.full(T, standing)])
        goal = origin + np.array([into_reach(p) for p in P[:, hk]])
        hand = hands[idx]
        partner_hand = origin + P[:, hk]
        c_idx = np.flatnonzero(contact)
        snap = int(c_idx[len(c_idx) // 2]) if len(c_idx) else T // 2
        snapshot = None
        if render:
            set_state(model, data, samples[idx[snap]][1],
                      by_stamp[stamp_to_ns(samples[idx[snap]][1].header.stamp)])
            snapshot = sim.render(400, 400, azimuth=90.0, elevation=0.0, distance=1.0)
    finally:
        sim.close()
    weight = np.full(T, np.nan)
    for ph in phases:          # stamped with its observation's (the model-rate grid's) time
        s = stamp_to_ns(ph.header.stamp) * 1e-9
        k = int(np.argmin(np.abs(frame_times - s)))
        if abs(frame_times[k] - s) <= 0.5 * period and len(ph.weights):
            weight[k] = float(ph.weights[0])
    to_target = np.linalg.norm(hand - goal, axis=1)
    to_partner = np.linalg.norm(hand - partner_hand, axis=1)
    radius_robot = scene["radius"] * scene["scale"]
    reach = np.linalg.norm(goal - partner_hand, axis=1) < 1e-6
    summ = mon.summary()
    c = contact
    return {
        "hand": hand, "target": goal, "partner_hand": partner_hand, "to_target": to_target,
        "to_partner": to_partner, "weight": weight, "contact": contact, "snapshot": snapshot,
        "snapshot_frame": snap, "partner_robot": origin[:, None, :] + P,
        "partner_joints": list(scene["joints"]), "hand_joint": scene["joints"][hk],
        "radius_robot": radius_robot, "frames": int(c.sum()), "fell": bool(summ["fell"]),
        "balance": summ, "min_torso_height_m": float(torsos[:, 2].min()),
        "within_3cm": float(np.mean(to_target[c] <= 0.03)) if c.any() else None,
        "median_to_target_cm": float(np.median(to_target[c]) * 100) if c.any() else None,
        "max_to_target_cm": float(np.max(to_target[c]) * 100) if c.any() else None,
        "median_to_partner_cm": float(np.median(to_partner[c]) * 100) if c.any() else None,
        "within_radius": float(np.mean(to_partner[c] <= radius_robot)) if c.any() else None,
        "reachable": float(np.mean(reach[c])) if c.any() else None,
        "mean_weight_contact": float(np.nanmean(weight[c])) if c.any() and np.isfinite(weight[c]).any() else None,
        "max_weight_rest": float(np.nanmax(weight[:5])) if np.isfinite(weight[:5]).any() else None,
        "states": len(samples),
    }
