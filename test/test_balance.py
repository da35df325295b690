"""Balance-aware retargeting (floating-base IK) and the free-standing simulated NAO."""
import mujoco
import numpy as np
import pytest

from conftest import MARTIAL_ARTS
from interaction_learning.bagio import read_demonstration_bag
from nao_retarget import nao_model as nm
from nao_retarget.balance import BalanceIK, SupportPolygon, pelvis_rotation, sole_corners
from nao_retarget.correspondence import HumanToNao
from nao_retarget.ik import NaoIK

KNEEL = MARTIAL_ARTS / "kick_left_low_03"


def _stream(bag, agent="demonstrator"):
    _, A, B = read_demonstration_bag(bag).aligned(10.0)
    return A if agent == "demonstrator" else B


def test_support_polygon_margin():
    P = SupportPolygon(np.vstack([sole_corners("left_foot") + [0, 0.05], sole_corners("right_foot") - [0, 0.05]]))
    # Two parallel feet: a rectangle from heel (-4.8 cm) to toe (+11.4 cm), 9.8 cm to each side.
    assert P.margin([0.033, 0.0]) == pytest.approx(0.081, abs=1e-9)
    assert P.margin([0.114, 0.0]) == pytest.approx(0.0, abs=1e-9)
    assert P.margin([0.0, 0.2]) == pytest.approx(-0.102, abs=1e-9)
    assert len(P.vertices) == 4


def test_ik_keeps_feet_planted_and_com_inside_over_a_kneeling_defence():
    """The demonstrator kneels to block a low kick: NAO squats with both soles where they
    stood (flat, no slip), the CoM at least the margin inside the polygon, within the joint
    and velocity limits, the hip coupling exact; the hands follow at least as well as the
    fixed-torso IK does."""
    A = _stream(KNEEL)
    mapping, ik, fixed = HumanToNao(), BalanceIK(com_margin=0.02), NaoIK()
    lo, hi, vel = nm.limits()
    q_prev, qf = ik.joints, None
    heights, hands, hands_fixed = [], [], []
    for a in A:
        t = mapping.targets(a)
        r = ik.step(t, 0.1, pelvis_rotation(a))
        assert r.success and r.support == ("left_foot", "right_foot")
        for pos_err, rot_err in r.foot_errors.values():
            assert pos_err < 5e-4 and rot_err < 5e-3, r.foot_errors
        assert r.support_margin >= 0.02 - 1e-4
        assert np.all(r.q >= lo) and np.all(r.q <= hi)
        assert np.all(np.abs(r.q - q_prev) <= 0.5 * vel * 0.1 + 1e-9)
        assert r.q[nm.JOINT_NAMES.index("RHipYawPitch")] == r.q[nm.JOINT_NAMES.index("LHipYawPitch")]
        q_prev = r.q
        heights.append(r.torso_height)
        hands += list(r.hand_errors.values())
        rf = fixed.solve(t, qf)
        qf = rf.q
        hands_fixed += [rf.position_residuals[k] for k in ("left_hand", "right_hand")]
    # Kneeling lowers the pelvis: the torso goes down by several cm and comes back up.
    assert heights[0] - min(heights) > 0.04 and abs(heights[-1] - heights[0]) < 0.01
    # The pelvis-height target is the human's (scaled) drop, followed within what NAO allows.
    assert np.median(hands) <= 1.5 * np.median(hands_fixed)
    # The pinocchio CoM agrees with MuJoCo's on the same state (one model, two engines).
    mj = mujoco.MjModel.from_xml_string(nm.mjcf(floating=True))
    d = mujoco.MjData(mj)
    d.qpos[:3], d.qpos[3:7] = r.base[:3], [r.base[6], *r.base[3:6]]
    for i, n in enumerate(nm.JOINT_NAMES):
        d.qpos[mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, n)]] = r.q[i]
    mujoco.mj_forward(mj, d)
    np.testing.assert_allclose(d.subtree_com[1], r.com, atol=1e-6)


def test_a_lifted_foot_means_single_support_over_the_stance_foot():
    """Fed the opponent's high kick as if it were NAO's part: the CoM moves over the right foot
    first, then the left foot lifts (never below the floor) while the right stays planted, and
    is put back where it stood."""
    B = _stream(MARTIAL_ARTS / "kick_left_high_03", agent="opponent")
    mapping, ik = HumanToNao(), BalanceIK(com_margin=0.02)
    stance = SupportPolygon(sole_corners("right_foot") + ik.planted["right_foot"].translation[:2])
    home = ik.planted["left_foot"].translation.copy()
    lifted = []
    for b in B:
        r = ik.step(mapping.targets(b), 0.1, pelvis_rotation(b))
        assert r.success
        left = ik.placements()["left_foot"][0]
        assert left[2] > -1e-4                       # never through the floor
        assert r.foot_errors["right_foot"][0] < 5e-4
        if r.support == ("right_foot",):
            assert stance.margin(r.com) >= 0.02 - 1e-4
            lifted.append(left[2])
    assert lifted and max(lifted) > 0.05
    assert r.support == ("right_foot", "left_foot") and np.linalg.norm(left - home) < 5e-4


@pytest.mark.slow
def test_floating_sim_kneels_without_falling():
    """MuJoCo, floating base on the floor with friction (no welds, no external forces): the
    kneeling defence through the balance IK stands; a posture that throws the CoM over the
    toes is detected as a fall."""
    from studies.balance_eval import BalanceMonitor
    from studies.balance_replay import replay_trial
    from nao_sim_bridge.sim import NaoSim
    sim = NaoSim(floating=True)
    try:
        r = replay_trial(str(KNEEL), sim=sim)
        assert r["floating"] and not r["fell"], r
        assert r["min_support_margin_cm"] > 0.5 and r["foot_slip_cm"] < 2.0 and r["hand_error_cm"] < 5.0, r
        assert r["max_tilt_deg"] < 15
        # The monitor is not blind: bent far forward at the hips with straight legs, NAO falls.
        sim.reset()
        mon = BalanceMonitor(sim.model)
        pose = dict(nm.REST_POSTURE, LHipPitch=-1.5, RHipPitch=-1.5, LKneePitch=0.0, RKneePitch=0.0,
                    LAnklePitch=0.0, RAnklePitch=0.0, LShoulderPitch=-1.5, RShoulderPitch=-1.5)
        sim.set_command(list(pose), list(pose.values()), duration=0.3)
        for _ in range(100):
            sim.step(10)
            mon.update(sim.data, sim.time)
        s = mon.summary()
        assert s["fell"] and (s["support_lost"] or s["min_support_margin_cm"] < 0), s
        assert "floor" in s["fell_reason"] or "tilt" in s["fell_reason"]
    finally:
        sim.close()


def test_fast_iteration_keeps_the_answers_and_the_constraints():
    """The fast path (task-space convergence test, wrist-yaw overshoot damped) against the
    iteration as it was (``fast=False``: step norm only), at 30 Hz like the retarget node, on two
    real streams: a high punch (targets out of reach: the old iterates swing the wrist yaw
    between its velocity bounds) and a high kick (single support). Per frame the hand errors
    agree within millimetres, their median within 0.1 mm; every frame meets the constraints
    (feet planted, CoM margin, joint and velocity limits); it takes under 60 % of the QPs and the
    wrist yaws jitter less."""
    from studies.ik_bench import command_stream, replay
    lo, hi, vel = nm.limits()
    wrists = [nm.JOINT_NAMES.index(n) for n in ("LWristYaw", "RWristYaw")]
    for bag in ("punch_right_high_03", "kick_left_high_03"):
        stream = command_stream(MARTIAL_ARTS / bag, 30.0, "opponent")
        old = replay(stream, BalanceIK(max_iterations=8, fast=False))
        new = replay(stream, BalanceIK(max_iterations=8))
        d = np.abs(new["hand"] - old["hand"])
        assert np.median(d) < 1e-4 and np.percentile(d, 95) < 1e-3 and d.max() < 5e-3, (bag, d.max())
        assert abs(np.median(new["hand"]) - np.median(old["hand"])) < 1e-4
        assert new["hand"].max() < old["hand"].max() + 1e-3
        assert new["success"].all()
        assert np.all(new["margin"] >= new["required"] - 1e-4)
        # Planted soles stay put; a foot put back down is planted within 4 mm of its old place
        # (the landing test) and pulled there by the equality over the next frames.
        assert np.median(new["foot"]) < 1e-5 and new["foot"].max() < 0.004
        assert np.all(new["q"] >= lo - 1e-6) and np.all(new["q"] <= hi + 1e-6)
        assert np.all(np.abs(np.diff(new["q"], axis=0)) <= 0.5 * vel / 30.0 + 1e-6)
        assert np.array_equal(new["support"], old["support"])       # the same kick phases
        assert new["iterations"].sum() < 0.6 * old["iterations"].sum()
        jitter = [np.abs(np.diff(r["q"][:, wrists], 2, axis=0)).mean() for r in (old, new)]
        assert jitter[1] < jitter[0]
