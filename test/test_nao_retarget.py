"""NAO model (one source for URDF and MJCF), IK, correspondence, safety, retarget node."""
import re
import time

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from conftest import MARTIAL_ARTS, driver_and_executor, publish_time, spin_until
from interaction_learning import skeleton as sk
from nao_retarget import nao_model as nm
from nao_retarget.correspondence import HumanToNao, retarget_to_nao
from nao_retarget.ik import NaoIK
from nao_retarget.safety import SafetyFilter

FRAMES = ["l_gripper", "r_gripper", "l_sole", "r_sole", "gaze"]


@pytest.fixture(scope="module")
def ik():
    return NaoIK()


def _random_q(rng):
    lo, hi, _ = nm.limits()
    q = rng.uniform(lo, hi)
    q[nm.JOINT_NAMES.index("RHipYawPitch")] = q[nm.JOINT_NAMES.index("LHipYawPitch")]
    return q


def _pose(**deg):
    a = np.zeros(54)
    for k, v in deg.items():
        joint, axis = k.rsplit("_", 1)
        a[sk.ANGLE_NAMES.index(f"{joint}.{axis}")] = np.radians(v)
    return a


# -- one source: URDF (Pinocchio) and MJCF (MuJoCo) agree ----------------------------------------
def test_urdf_and_mjcf_forward_kinematics_agree():
    model = pin.buildModelFromXML(nm.urdf())
    data = model.createData()
    mj = mujoco.MjModel.from_xml_string(nm.mjcf(floating=False, torso_height=0.0))
    md = mujoco.MjData(mj)
    rng = np.random.default_rng(0)
    for _ in range(100):
        q = _random_q(rng)
        qp = pin.neutral(model)
        for i, n in enumerate(nm.JOINT_NAMES):
            qp[model.joints[model.getJointId(n)].idx_q] = q[i]
            md.qpos[mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, n)]] = q[i]
        pin.framesForwardKinematics(model, data, qp)
        mujoco.mj_kinematics(mj, md)
        for f in FRAMES:
            a = data.oMf[model.getFrameId(f)].translation
            b = md.site_xpos[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SITE, f)]
            assert np.abs(a - b).max() < 1e-6, f


def test_mass_and_com_match_the_facts():
    # nao_facts.md 5c: V6 total 5.35939 kg, CoM (0.0212, 0.0002, -0.0328) m; V5 5.30535 kg.
    assert nm.total_mass() == pytest.approx(5.35939, abs=1e-6)
    np.testing.assert_allclose(nm.zero_pose_com(), [0.0212, 0.0002, -0.0328], atol=1e-4)
    mj = mujoco.MjModel.from_xml_string(nm.mjcf(floating=False, torso_height=0.0))
    assert mj.body_mass.sum() == pytest.approx(5.35939, abs=1e-6)
    md = mujoco.MjData(mj)
    mujoco.mj_forward(mj, md)
    np.testing.assert_allclose(md.subtree_com[0], [0.0212, 0.0002, -0.0328], atol=1e-4)
    model = pin.buildModelFromXML(nm.urdf())
    assert pin.computeTotalMass(model) + model.inertias[0].mass == pytest.approx(5.35939, abs=1e-6)
    v5 = pin.buildModelFromXML(nm.urdf("V5"))
    assert pin.computeTotalMass(v5) + v5.inertias[0].mass == pytest.approx(5.30535, abs=1e-6)


def test_aldebaran_names_limits_and_coupling():
    assert len(nm.JOINT_NAMES) == 24 and "LHipYawPitch" in nm.JOINT_NAMES
    lo, hi, vel = nm.limits(["LElbowRoll", "RElbowRoll", "RKneePitch"])
    np.testing.assert_allclose(lo, [-1.5446, 0.0349, -0.103083])
    text = nm.urdf()
    assert re.search(r'<joint name="RHipYawPitch".*<mimic joint="LHipYawPitch"', text)
    mj = mujoco.MjModel.from_xml_string(nm.mjcf())
    assert mj.neq == 1 and mj.nu == 23
    assert mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, "RHipYawPitch") == -1
    assert "mesh" not in text and "mesh" not in nm.mjcf()    # primitive geometry only


# -- IK -----------------------------------------------------------------------------------------
def test_jacobians_match_finite_differences(ik):
    rng = np.random.default_rng(1)
    v = ik.variables_of(_random_q(rng))
    eps = 1e-6
    for target in ("left_hand", "right_foot", "head"):
        J = ik.jacobian(v, target)[:3]
        num = np.zeros_like(J)
        for i in range(len(v)):
            dv = np.zeros_like(v)
            dv[i] = eps
            p1 = ik.forward(ik.full(v + dv))[target][0]
            p0 = ik.forward(ik.full(v - dv))[target][0]
            num[:, i] = (p1 - p0) / (2 * eps)
        np.testing.assert_allclose(J, num, atol=1e-6)


def test_ik_reaches_reachable_targets_within_1cm_with_limits_and_coupling(ik):
    rng = np.random.default_rng(2)
    lo, hi, _ = nm.limits()
    for _ in range(60):
        P = ik.forward(_random_q(rng))
        targets = {k: (P[k][0], None) for k in ("left_hand", "right_hand", "left_foot", "right_foot")}
        r = ik.solve(targets)
        assert r.success and max(r.position_residuals.values()) < 0.01, r.position_residuals
        assert np.all(r.q >= lo - 1e-9) and np.all(r.q <= hi + 1e-9)
        assert r.q[nm.JOINT_NAMES.index("RHipYawPitch")] == r.q[nm.JOINT_NAMES.index("LHipYawPitch")]


def test_unreachable_target_gives_best_posture_not_nan(ik):
    far = {"left_hand": (np.array([2.0, 2.0, 2.0]), None)}
    r = ik.solve(far)
    assert np.all(np.isfinite(r.q)) and not r.success
    reach = ik.forward(r.q)["left_hand"][0]
    # The hand points at the far target: it is as close as an outstretched arm gets.
    d = far["left_hand"][0] - np.array([0, 0.098, 0.1])
    assert np.dot(reach - np.array([0, 0.098, 0.1]), d / np.linalg.norm(d)) > 0.2


# -- correspondence: human postures give NAO postures with the expected signs --------------------
def _nao(angles, ik):
    r = retarget_to_nao(angles, ik)
    return dict(zip(nm.JOINT_NAMES, r.q)), r


def test_t_pose(ik):
    q, r = _nao(_pose(LeftArm_z=90, RightArm_z=-90), ik)
    assert q["LShoulderRoll"] > 1.2 and q["RShoulderRoll"] < -1.2      # arms out to the sides
    hands = ik.forward(r.q)
    assert hands["left_hand"][0][1] > 0.25 and hands["right_hand"][0][1] < -0.25
    assert abs(hands["left_hand"][0][2] - 0.1) < 0.05                  # at shoulder height
    # NAO's ShoulderRoll stops at 76 deg: the sideways reach is the best within the limits.
    assert r.position_residuals["left_hand"] < 0.05 and r.position_residuals["left_foot"] < 0.01


def test_arms_raised_means_negative_shoulder_pitch(ik):
    q, r = _nao(_pose(LeftArm_x=-170, RightArm_x=-170), ik)
    assert q["LShoulderPitch"] < -1.2 and q["RShoulderPitch"] < -1.2
    assert r.success
    q, _ = _nao(_pose(LeftArm_z=8, RightArm_z=-8), ik)                 # arms down
    assert q["LShoulderPitch"] > 1.3 and q["RShoulderPitch"] > 1.3


def test_left_arm_block(ik):
    q, r = _nao(_pose(LeftArm_x=-100, LeftArm_z=30, LeftForeArm_x=-80), ik)
    assert q["LShoulderPitch"] < 0.0          # upper arm raised forward
    assert q["LElbowRoll"] < -0.8             # elbow bent
    assert q["RShoulderPitch"] > 1.3          # the other arm stays down
    assert r.success


def test_kneeling(ik):
    q, r = _nao(_pose(LeftUpLeg_x=-75, LeftLeg_x=105, LeftFoot_x=-25,
                      RightUpLeg_x=-20, RightLeg_x=110, RightFoot_x=-10), ik)
    assert q["LKneePitch"] > 1.2 and q["RKneePitch"] > 1.2             # knees bent
    assert q["LHipPitch"] < -0.8                                         # thigh forward
    assert r.success


def test_head_turn(ik):
    q, _ = _nao(_pose(Head_y=40), ik)        # head yawed to the left
    assert q["HeadYaw"] > 0.4


# -- safety -------------------------------------------------------------------------------------
def test_safety_filter_limits_velocity_clamps_and_never_outputs_nan():
    f = SafetyFilter(velocity_scale=0.5)
    q0 = f.rest.copy()
    f.reset(q0)
    far = q0 + 10.0
    f(far, now=10.0)                   # the first call is credited no time
    out = f(far, now=10.1)
    _, _, vel = nm.limits()
    assert np.all(np.abs(out - q0) <= 0.5 * vel * 0.1 + 1e-12)
    for k in range(100):
        out = f(far, 10.2 + 0.1 * k)
    assert np.all(out <= f.upper + 1e-12)
    nan = f(np.full(24, np.nan), 21.0)
    np.testing.assert_array_equal(nan, out)
    assert out[nm.JOINT_NAMES.index("RHipYawPitch")] == out[nm.JOINT_NAMES.index("LHipYawPitch")]


# -- node ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("balance", [True, False])
def test_retarget_node_from_recorded_responses(ros_context, balance):
    """In-process: a demonstrator's recorded posture stream as InteractionResponses in,
    NAO commands out: finite, within limits, velocity limited; rest after a timeout. With
    ``balance`` the free-standing robot's IK (feet planted, CoM inside the support polygon),
    without it the fixed-torso IK."""
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from interaction_learning.bagio import read_demonstration_bag
    from interaction_msgs.msg import InteractionResponse
    from nao_retarget.nodes.retarget import RetargetNode
    from trajectory_msgs.msg import JointTrajectory
    from visualization_msgs.msg import MarkerArray
    node = RetargetNode(context=ros_context, parameter_overrides=[Parameter("timeout", value=0.3),
                                                                  Parameter("publish_markers", value=True),
                                                                  Parameter("publish_trajectory", value=True),
                                                                  Parameter("balance", value=balance)])
    with driver_and_executor(ros_context, node) as (test, ex):
        cmds, sent = [], []

        def on_cmd(m, info):
            sent.append(publish_time(info))
            cmds.append(m)
        test.create_subscription(JointState, "/nao/joint_commands", on_cmd, 100)
        markers, trajs = [], []
        test.create_subscription(MarkerArray, "/nao/retarget_markers", markers.append, 100)
        test.create_subscription(JointTrajectory, "/nao/joint_trajectory", trajs.append, 100)
        pub = test.create_publisher(InteractionResponse, "/interaction/response", 10)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
        d = read_demonstration_bag(MARTIAL_ARTS / "kick_left_low_03")
        _, A, _ = d.aligned(10.0)
        t0 = time.monotonic()
        for k, a in enumerate(A):
            m = InteractionResponse(algorithm="pm_im", behavior="kick_left_low",
                                    joint_names=list(sk.ANGLE_NAMES), positions=a.tolist())
            m.header.stamp.sec, m.header.stamp.nanosec = 100 + k // 10, (k % 10) * 100_000_000
            # At the model rate in wall-clock time: the safety limits count elapsed time.
            spin_until(ex, lambda: time.monotonic() >= t0 + 0.1 * k, 1.0, step=0.005)
            pub.publish(m)
            n = len(cmds)
            spin_until(ex, lambda: len(cmds) > n, 1.0, step=0.005)
        bad = InteractionResponse(joint_names=list(sk.ANGLE_NAMES), positions=[float("nan")] * 54)
        pub.publish(bad)
        spin_until(ex, lambda: node.dropped == 1, 1.0)
        assert node.dropped == 1
        n_stream = len(cmds)
        assert n_stream >= len(A) - 1
        lo, hi, vel = nm.limits()
        Q = np.array([c.position for c in cmds])
        assert list(cmds[0].name) == nm.JOINT_NAMES
        assert np.all(np.isfinite(Q)) and np.all(Q >= lo) and np.all(Q <= hi)
        # The node moves each joint at most 0.5 x its velocity limit over the elapsed time (the
        # property test in test_safety.py checks that exactly); over publish times, + 50 ms, the
        # full limit leaves a factor 2 for timer jitter on a loaded machine.
        gaps = np.diff(np.array(sent))[:, None] + 0.05
        assert np.all(np.abs(np.diff(Q, axis=0)) <= vel * gaps)
        # The demonstrator kneels to block the low kick: so does NAO.
        knee = Q[:, nm.JOINT_NAMES.index("LKneePitch")]
        assert knee.max() > 1.0 and knee[0] < 0.8
        # Feet and head follow closely; the hands miss by up to ~3.5 cm where the human's elbow
        # bends more than NAO's 88.5 deg (the fists-up guard).
        if balance:
            # Both feet stay planted (no foot targets: the feet are constraints), the CoM stays
            # 2 cm inside the support polygon, the head follows.
            assert set(node.residuals) == {"left_hand", "right_hand", "head"}
            assert min(node.support_margins) >= 0.02 - 1e-4
            assert np.median(node.residuals["head"]) < 0.01
            assert np.median(node.residuals["left_hand"] + node.residuals["right_hand"]) < 0.03
        else:
            for k in ("left_foot", "right_foot", "head"):
                assert np.median(node.residuals[k]) < 0.005, k
            assert max(max(node.residuals["left_hand"]), max(node.residuals["right_hand"])) < 0.04
        # Markers: one target and one reached frame per IK target; trajectories mirror commands.
        assert markers and len(markers[-1].markers) == 10
        assert {m.ns for m in markers[-1].markers} == {"human_targets", "nao_reached"}
        assert trajs and list(trajs[-1].joint_names) == nm.JOINT_NAMES
        assert len(trajs[-1].points) == 1 and len(trajs[-1].points[0].positions) == 24
        # Timeout: the commands move smoothly to the rest posture.
        assert spin_until(ex, lambda: np.allclose(cmds[-1].position, node.safety.rest, atol=1e-3), 10.0)
        tail = np.array([c.position for c in cmds[n_stream:]])
        gaps = np.diff(np.array(sent[n_stream:]))[:, None] + 0.05
        assert np.all(np.abs(np.diff(tail, axis=0)) <= vel * gaps)


def test_retarget_statistics_are_bounded_rings(ros_context, monkeypatch):
    """A node never grows: the per-frame IK figures are rings of STATS_FRAMES entries; the
    command period follows the responses' stamps."""
    from nao_retarget.nodes import retarget
    from interaction_msgs.msg import InteractionResponse
    monkeypatch.setattr(retarget, "STATS_FRAMES", 4)
    node = retarget.RetargetNode(context=ros_context)
    try:
        for k in range(7):
            m = InteractionResponse(joint_names=list(sk.ANGLE_NAMES), positions=[0.0] * 54)
            m.header.stamp.sec, m.header.stamp.nanosec = 100, k * 50_000_000     # 20 Hz
            node.on_response(m)
        assert len(node.ik_times) == 4 and all(len(v) == 4 for v in node.residuals.values())
        assert node._last_dt == pytest.approx(0.05)
    finally:
        node.destroy_node()
