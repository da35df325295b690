"""A real recording's partner in front of the simulated NAO, and the NAO's hand meeting theirs.
No rclpy.

    python -m studies.contact_replay [--shared ../shared] [--plot contact.png]
    python -m studies.contact_replay --model meet_contact.npz [--plot contact_model.png]

The KTH handover (giver = partner, taker = the robot's part): both people are expressed in the
taker's body frame (:mod:`interaction_learning.features`), scaled about the taker's pelvis by
NAO's torso height over the taker's pelvis height and lifted to NAO's standing torso height,
so the giver faces a 58 cm robot as they faced the taker. The giver is then put into a "sensor"
frame (a camera 1 m ahead of the robot, facing it) and brought back with
:func:`nao_retarget.contact_target.to_robot` and the static transform ``partner_to_robot``, the
path of a live skeleton. Per frame (10 Hz) the taker's own response gives the retarget targets
(:class:`nao_retarget.position_targets.PositionsToNao`), the balance IK solves them, the safety
filter limits them and MuJoCo runs them on the free-standing NAO. Contact frames: the frames
where the real taker's right hand is within ``radius`` (human scale; 0.45 m, the KTH hand markers
never come closer than 41 cm, the baton is between them) of the giver's right hand; on them (and
``lead_frames`` frames before, for the arm to get there) the right-hand target moves to the giver's
scaled hand, pulled into NAO's reach (:func:`~nao_retarget.contact_target.contact_override`).
Departure: the contact phase is the recording's own here (its real contact frames), not a
ContactModel's estimate: the test isolates the robot side.

Figures: the NAO hand's distance to its contact target (the giver's hand pulled into reach) and
to the giver's hand itself on every frame, and a side view at the middle contact frame.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import os

import numpy as np

__all__ = ["replay_kth_contact", "replay_contact_model", "partner_scene", "meet_scene", "kth_scene",
           "kth_recording", "plot", "plot_model"]

SENSOR = [1.0, 0.2, 0.6, 0.0, 0.0, 1.0, 0.0]     # sensor 1 m ahead, turned 180 deg about z


class _StandingNao:
    """The free-standing MuJoCo NAO behind retarget's position targets, balance IK and safety
    filter, settled for ``settle`` s; ``step(targets)`` runs one model period and returns (the
    IK result, the right gripper's world position)."""

    def __init__(self, joint_names_a, rate, settle=1.0, com_margin=0.02):
        from nao_retarget import nao_model as nm
        from nao_retarget.balance import BalanceIK
        from nao_retarget.position_targets import PositionsToNao
        from nao_retarget.safety import SafetyFilter
        import mujoco
        from .balance_eval import BalanceMonitor
        from nao_sim_bridge.sim import NaoSim
        self.nm, self.rate = nm, float(rate)
        self.sim = NaoSim(floating=True)
        self.ik = BalanceIK(com_margin=com_margin)
        self.ik.reset()
        self.mapping = PositionsToNao(joint_names_a)
        self.safety = SafetyFilter()
        self.safety.reset(self.ik.joints)
        self.monitor = BalanceMonitor(self.sim.model)
        self.hand_site = mujoco.mj_name2id(self.sim.model, mujoco.mjtObj.mjOBJ_SITE, "r_gripper")
        self.sim.set_command(nm.JOINT_NAMES, self.ik.joints)
        self.sim.step(int(settle / self.sim.model.opt.timestep))
        self.monitor.start(self.sim.data)
        self.period = int(round(1.0 / (self.rate * self.sim.model.opt.timestep)))

    def step(self, targets):
        sim = self.sim
        r = self.ik.step(targets, 1.0 / self.rate)
        sim.set_command(self.nm.JOINT_NAMES, self.safety(r.q, sim.time), duration=1.0 / self.rate)
        for _ in range(10):
            sim.step(self.period // 10)
            self.monitor.update(sim.data, sim.time)
        return r, sim.data.site_xpos[self.hand_site].copy()


def replay_kth_contact(shared, radius=0.45, lead_frames=3, rate=10.0, settle=1.0, com_margin=0.02,
                       render=False):
    """Run the replay; returns a dict of per-frame arrays and the summary figures."""
    from interaction_learning.features import body_frame
    from nao_retarget.contact_target import contact_override, into_reach, parse_transform, scale_partner, to_robot

    rec = kth_recording(shared, rate)
    names_a, names_b = list(rec.controlled_joints), list(rec.partner_joints)
    frame = body_frame(rec.controlled[0], names_a, rec.partner[0])
    A_local = frame.apply(rec.controlled).reshape(rec.n_frames, -1, 3)
    B_local = frame.apply(rec.partner).reshape(rec.n_frames, -1, 3)
    ha, hb = names_a.index("RHand"), names_b.index("RHand")
    real = np.linalg.norm(A_local[:, ha] - B_local[:, hb], axis=1)
    contact = real <= radius
    near = contact.copy()
    for k in range(1, lead_frames + 1):
        near[:-k] |= contact[k:]

    nao = _StandingNao(names_a, rate, settle, com_margin)
    sim, ik, mapping, monitor = nao.sim, nao.ik, nao.mapping, nao.monitor
    scale = ik.standing_height / float(rec.controlled[0, names_a.index("hip"), 2])
    partner_robot = scale_partner(B_local, np.zeros(3), scale, ik.standing_height)   # (T, K, 3)
    R, t = parse_transform(SENSOR)
    partner_sensor = (partner_robot - t) @ R          # what the sensor would see
    T = rec.n_frames
    c_idx = np.flatnonzero(contact)
    snap = int(c_idx[len(c_idx) // 2]) if len(c_idx) else -1
    out = {"snapshot_frame": snap, "snapshot": None, "partner_robot": partner_robot,
           "partner_joints": names_b, "to_target": np.full(T, np.nan), "to_partner": np.full(T, np.nan), "contact": contact,
           "hand": np.zeros((T, 3)), "target": np.zeros((T, 3)), "partner_hand": np.zeros((T, 3)),
           "margin": np.zeros(T), "scale": scale, "radius_robot": radius * scale}
    for k in range(T):
        targets = mapping.targets(A_local[k].ravel())
        p_world = to_robot(partner_sensor[k], (R, t))[hb]          # back in the robot frame
        base, _ = sim.base_pose()                                 # the robot's measured torso
        origin = np.array([base[0], base[1], ik.standing_height])
        if near[k]:
            targets = contact_override(targets, p_world - origin, 1.0)
        r, hand = nao.step(targets)
        goal = origin + into_reach(p_world - origin)
        out["hand"][k], out["target"][k], out["partner_hand"][k] = hand, goal, p_world
        out["to_target"][k] = np.linalg.norm(hand - goal)
        out["to_partner"][k] = np.linalg.norm(hand - p_world)
        out["margin"][k] = r.support_margin
        if k == snap and render:
            out["snapshot"] = sim.render(400, 400, azimuth=90.0, elevation=0.0, distance=1.0)
    summ = monitor.summary()
    c = contact
    out.update(fell=bool(summ["fell"]), frames=int(c.sum()),
               within_3cm=float(np.mean(out["to_target"][c] <= 0.03)) if c.any() else None,
               median_to_target_cm=float(np.median(out["to_target"][c]) * 100) if c.any() else None,
               median_to_partner_cm=float(np.median(out["to_partner"][c]) * 100) if c.any() else None,
               within_radius=float(np.mean(out["to_partner"][c] <= radius * scale)) if c.any() else None,
               balance=summ, sim=sim)
    return out


def partner_scene(model, A, B, names_a, names_b, pair, sensor=SENSOR):
    """A recording's partner (``A``, ``B``: (T, J, 3) world positions of the controlled person
    and the partner, one world frame) scaled to face the NAO as the contact model ``model``'s
    robot view scales the live scene (NAO's torso height over the model's
    ``controlled_height``, about the controlled person's pelvis = NAO's torso origin: the
    inverse of the view, so the ingest computes the features the model was trained on) and
    seen by ``sensor`` (the partner skeleton's frame in NAO's torso frame,
    ``partner_to_robot``). ``pair``: (controlled joint, partner joint) names of the contact.
    Returns {"joints" (the partner's), "hand" (the partner joint's index), "partner_torso"
    (T, K, 3) in NAO's torso frame, "partner_sensor" (T, K, 3) as the sensor sees it,
    "robot_in_sensor" (the controlled person's mean joint at frame 0, seen by the sensor),
    "contact" (T,) (the recording's real pair within the contact model's radius), "radius" (m,
    human scale), "view" (the RobotView), "scale"}."""
    from interaction_learning.features import body_frame
    from interaction_learning.model_io import load_library
    from interaction_learning.robot_view import RobotView
    from nao_retarget.contact_target import parse_transform
    library, meta = load_library(model)
    view = RobotView.for_model(meta.get("feature_options") or {}, model, transform=sensor)
    if view is None or library.contact is None:
        raise ValueError(f"{model}: not a contact model (train --contact-adapt)")
    names_a, names_b = list(names_a), list(names_b)
    fa = body_frame(A[0], names_a, B[0])
    R, t = parse_transform(sensor)
    B_torso = view.scale * fa.apply(B).reshape(B.shape)           # the partner facing NAO
    ja, hk = names_a.index(pair[0]), names_b.index(pair[1])
    radius = float(library.contact.contact_threshold_m)
    return {"joints": names_b, "hand": hk, "partner_torso": B_torso,
            "partner_sensor": (B_torso - t) @ R,                    # what the sensor sees
            "robot_in_sensor": (view.scale * fa.apply(A[0].mean(axis=0)[None]).ravel() - t) @ R,
            "contact": np.linalg.norm(A[:, ja] - B[:, hk], axis=1) <= radius,
            "radius": radius, "view": view, "scale": view.scale}


def meet_scene(model, distance=1.0, seed=9, sensor=SENSOR):
    """:func:`partner_scene` of a ``meet`` pair (:func:`interaction_learning.synthetic.
    contact_pairs`, the partner ``distance`` m away, the right hands meet half-way)."""
    from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs
    (A, B), = contact_pairs((distance,), seed=seed)
    return partner_scene(model, A, B, CONTACT_JOINTS, CONTACT_JOINTS, ("right_hand", "right_hand"),
                         sensor)


def kth_scene(model, shared, rate=10.0, sensor=SENSOR):
    """:func:`partner_scene` of the KTH handover (the giver is the partner, the taker the
    robot's part; contact: the right hands, RHand)."""
    rec = kth_recording(shared, rate)
    return partner_scene(model, rec.controlled, rec.partner, rec.controlled_joints,
                         rec.partner_joints, ("RHand", "RHand"), sensor)


def kth_recording(shared, rate=10.0):
    """The KTH handover sample (``shared``/mocap/kth_handover/handover_sample) at ``rate``."""
    from interaction_learning.importers import kth
    return kth.load(os.path.join(shared, "mocap", "kth_handover", "handover_sample"), rate=rate)[0]


def replay_contact_model(model, distance=1.0, seed=9, settle=1.0, com_margin=0.02,
                         sensor=SENSOR, use_phase=True):
    """The whole live chain without ROS, with a trained contact model (``train --contact-adapt``
    on ``synthetic.contact_pairs``, joints CONTACT_JOINTS) in charge of the contact phase: a
    ``meet`` partner at ``distance`` m, scaled to face the NAO (robot_view's scale: NAO's
    torso height over the model's ``controlled_height``, about the controlled person's pelvis =
    NAO's torso origin) and seen by ``sensor`` (the partner skeleton's frame in NAO's torso
    frame) goes through the ingest's :class:`~interaction_learning.body_tracking.PositionIngestor`
    with the model's :class:`~interaction_learning.robot_view.RobotView`, the
    :class:`~interaction_learning.inference.InteractionEngine` (its response and p(contact)),
    retarget's targets (:class:`~nao_retarget.position_targets.PositionsToNao`) with the
    contact override weighted by that p(contact) (``contact_source`` model), the balance IK,
    the safety filter and the free-standing MuJoCo NAO (``use_phase`` False: no override, the
    response's own hand target). Contact frames: the recording's real hands within the model's
    contact radius. Returns per-frame arrays and the summary."""
    from interaction_learning.body_tracking import PositionIngestor
    from interaction_learning.inference import InteractionEngine
    from nao_retarget.contact_target import contact_override, into_reach

    engine = InteractionEngine.load(model)
    scene = meet_scene(model, distance, seed, sensor)
    view, names, hk, contact = scene["view"], scene["joints"], scene["hand"], scene["contact"]
    B_torso, B_sensor = scene["partner_torso"], scene["partner_sensor"]
    T, rate = len(B_torso), engine.sample_rate
    ingest = PositionIngestor(rate=rate, joint_names=engine.joint_names_b,
                              robot_position=scene["robot_in_sensor"], robot_view=view)
    nao = _StandingNao(engine.joint_names_a, rate, settle, com_margin)
    sim, ik, mapping, monitor = nao.sim, nao.ik, nao.mapping, nao.monitor
    out = {"contact": contact, "weight": np.zeros(T), "to_target": np.full(T, np.nan),
           "to_partner": np.full(T, np.nan), "hand": np.zeros((T, 3)), "target": np.zeros((T, 3)),
           "partner_hand": B_torso[:, hk], "scale": view.scale}
    for k in range(T):
        [(stamp, values)], _ = ingest.push(names, B_sensor[k], None, int(k * 1e9 / rate))
        r = engine.step(engine.value_names_b, values)
        w = float(r.contact[0]) if use_phase and len(r.contact) else 0.0
        _, hand = nao.step(contact_override(mapping.targets(r.mean), B_torso[k, hk], w))
        base, _ = sim.base_pose()
        origin = np.array([base[0], base[1], ik.standing_height])
        goal = origin + into_reach(B_torso[k, hk])
        out["weight"][k], out["hand"][k], out["target"][k] = w, hand, goal
        out["to_target"][k] = np.linalg.norm(hand - goal)
        out["to_partner"][k] = np.linalg.norm(hand - origin - B_torso[k, hk])
    summ = monitor.summary()
    c = contact
    out.update(fell=bool(summ["fell"]), frames=int(c.sum()), balance=summ, sim=sim,
               within_3cm=float(np.mean(out["to_target"][c] <= 0.03)) if c.any() else None,
               median_to_target_cm=float(np.median(out["to_target"][c]) * 100) if c.any() else None,
               median_to_partner_cm=float(np.median(out["to_partner"][c]) * 100) if c.any() else None,
               mean_weight_contact=float(out["weight"][c].mean()) if c.any() else None,
               max_weight_rest=float(out["weight"][:5].max()))
    return out


def plot_model(out, path):
    """:func:`replay_contact_model`'s hand distances and p(contact) over time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = np.arange(len(out["weight"])) / 10.0
    fig, a = plt.subplots(figsize=(8, 3.6))
    a.plot(t, 100 * out["to_target"], label="NAO hand to contact target (partner's hand in reach)")
    a.plot(t, 100 * out["to_partner"], "--", label="NAO hand to the partner's hand")
    a.axhline(3.0, color="k", ls=":", label="3 cm")
    for i in np.flatnonzero(out["contact"]):
        a.axvspan(t[i] - 0.05, t[i] + 0.05, color="orange", alpha=0.15, lw=0)
    a.set_xlabel("s")
    a.set_ylabel("cm")
    b = a.twinx()
    b.plot(t, out["weight"], "g.-", label="p(contact) (ContactModel)")
    b.set_ylim(-0.05, 1.05)
    b.set_ylabel("p(contact)")
    h1, l1 = a.get_legend_handles_labels()
    h2, l2 = b.get_legend_handles_labels()
    a.legend(h1 + h2, l1 + l2, fontsize=7, loc="center left", bbox_to_anchor=(0.0, 0.62))
    a.set_title("meet partner scaled to face the simulated NAO; contact frames shaded")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot(out, path):
    """Side view (x-z) at the middle contact frame and the hand distances over time (also of
    :func:`studies.contact_graph.measure`'s ROS run: its ``hand_joint``, ``label``,
    ``title`` and the p(contact) ``weight`` per frame)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    c = np.flatnonzero(out["contact"])
    k = out["snapshot_frame"]
    fig, (a, s, b) = plt.subplots(1, 3, figsize=(15, 4.4), gridspec_kw={"width_ratios": [1, 1, 1.5]})
    if out["snapshot"] is not None:
        a.imshow(out["snapshot"])
    a.set_title(f"simulated NAO at contact frame {k}")
    a.axis("off")
    P = out["partner_robot"][k]
    s.scatter(P[:, 0], P[:, 2], c="tab:orange", s=14,
              label=out.get("label", "partner (KTH giver, scaled)"))
    hb = out["partner_joints"].index(out.get("hand_joint", "RHand"))
    s.scatter([P[hb, 0]], [P[hb, 2]], c="tab:red", s=40, marker="*", label="partner's right hand")
    s.scatter([out["target"][k, 0]], [out["target"][k, 2]], facecolors="none", edgecolors="k",
              s=60, label="contact target (in reach)")
    s.plot(out["hand"][c, 0], out["hand"][c, 2], "b.-", label="NAO right hand (contact frames)")
    s.plot([0, 0], [0, 0.58], color="0.6", lw=6, alpha=0.5, label="NAO (0.58 m)")
    s.set_aspect("equal")
    s.set_xlabel("x forward (m)")
    s.set_ylabel("z up (m)")
    s.set_title("side view at contact (robot frame)")
    s.legend(fontsize=7, loc="lower right")
    t = np.arange(len(out["to_target"])) / 10.0
    b.plot(t, 100 * out["to_target"], label="NAO hand to contact target")
    b.plot(t, 100 * out["to_partner"], label="NAO hand to partner's hand (scaled)")
    b.axhline(3.0, color="k", ls=":", label="3 cm")
    b.axhline(100 * out["radius_robot"], color="r", ls=":", label="contact radius (scaled)")
    for i in c:
        b.axvspan(t[i] - 0.05, t[i] + 0.05, color="orange", alpha=0.15, lw=0)
    b.set_xlabel("s")
    b.set_ylabel("cm")
    b.set_title("hand distances (contact frames shaded)")
    w = np.asarray(out.get("weight", []), dtype=float)
    if np.isfinite(w).any():
        bw = b.twinx()
        bw.plot(t, w, "g.-", lw=0.8, label="p(contact) (interaction/contact)")
        bw.set_ylim(-0.05, 1.05)
        bw.set_ylabel("p(contact)")
        h1, l1 = b.get_legend_handles_labels()
        h2, l2 = bw.get_legend_handles_labels()
        b.legend(h1 + h2, l1 + l2, fontsize=7, ncol=3, loc="upper center",
                 bbox_to_anchor=(0.5, -0.16))
    else:
        b.legend(fontsize=8)
    if out.get("title"):
        fig.suptitle(out["title"])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    from studies.paths import SHARED
    ap.add_argument("--shared", default=SHARED)
    ap.add_argument("--plot", metavar="PNG")
    ap.add_argument("--model", metavar="NPZ", help="instead of KTH: a contact model trained by "
                    "`train --contact-adapt` on synthetic.contact_pairs bags, its p(contact) in "
                    "charge of the contact phase (replay_contact_model)")
    args = ap.parse_args(argv)
    if args.model:
        out = replay_contact_model(args.model)
        print(f"contact frames {out['frames']}, within 3 cm of the contact target "
              f"{100 * out['within_3cm']:.0f} %, median {out['median_to_target_cm']:.1f} cm; "
              f"p(contact) mean {out['mean_weight_contact']:.2f} on them; fell {out['fell']}, "
              f"min support margin {out['balance']['min_support_margin_cm']} cm")
        if args.plot:
            print("wrote", plot_model(out, args.plot))
        out["sim"].close()
        return 0
    out = replay_kth_contact(args.shared, render=bool(args.plot))
    print(f"contact frames {out['frames']}, within 3 cm of the contact target "
          f"{100 * out['within_3cm']:.0f} %, median {out['median_to_target_cm']:.1f} cm; "
          f"to the partner's hand median {out['median_to_partner_cm']:.1f} cm (scaled radius "
          f"{100 * out['radius_robot']:.1f} cm, within it {100 * out['within_radius']:.0f} %); "
          f"fell {out['fell']}, min support margin {out['balance']['min_support_margin_cm']} cm")
    if args.plot:
        print("wrote", plot(out, args.plot))
    out["sim"].close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
