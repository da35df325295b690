"""Live position skeletons: k4abt markers, body selection, position ingest, and the
Azure Kinect MarkerArray -> skeleton_ingest -> interaction_inference chain in separate processes."""
import time

import numpy as np
import pytest

from conftest import driver_and_executor, shared_path, spin_until
from interaction_learning import skeleton as sk
from interaction_learning.body_tracking import INFERRED, TRACKED, PositionIngestor, bodies_from_markers
from interaction_learning.partner_policy import PartnerPolicy, robot_frame_points
from interaction_learning.features import position_features
from interaction_learning.ingest import FrameRejected
from ros_helpers import Proc
from sensor_msgs.msg import JointState


def ProcRetarget(exe, env=None):
    """nao_retarget's retarget node as a child process (fixed-torso IK)."""
    from interaction_bringup.processes import CAPTURE, Process
    return Process("nao_retarget", exe, "--ros-args", "-p", "balance:=false", env=env, log=CAPTURE)

# camera optical frame (x right, y down, z forward) -> z up (x forward, y left, z up)
CAMERA_TO_Z_UP = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
T0 = 1_700_000_000_000_000_000


def test_k4abt_table_is_the_sdk_order():
    assert len(sk.K4ABT_JOINTS) == 32 and len(set(sk.K4ABT_JOINTS)) == 32
    assert sk.K4ABT_JOINTS.index("PELVIS") == 0 and sk.K4ABT_JOINTS.index("HAND_LEFT") == 8
    assert sk.K4ABT_JOINTS.index("HAND_RIGHT") == 15 and sk.K4ABT_JOINTS.index("HEAD") == 26
    assert sk.K4ABT_JOINTS.index("EAR_RIGHT") == 31
    assert set(sk.NUISI_TO_K4ABT.values()) <= set(sk.K4ABT_JOINTS)


def test_bodies_from_markers_and_selection():
    ids = np.array([300, 326, 308, 700, 726, 799, 331])
    pos = np.array([[0, 0, 1.5], [0, -0.6, 1.5], [0.3, 0, 1.4], [1, 0, 3.0], [1, -0.6, 3.0],
                    [9, 9, 9], [np.nan, 0, 0]], dtype=float)
    bodies = bodies_from_markers(ids, pos)
    assert sorted(bodies) == [3, 7]
    P, present = bodies[3]
    assert present.sum() == 3 and present[[0, 8, 26]].all()            # EAR_RIGHT was NaN
    np.testing.assert_array_equal(P[26], [0, -0.6, 1.5])
    # the policy over the bodies' centroids in the robot's frame (camera -> z up; the robot at
    # the camera, facing along the camera's view)
    up = {str(b): robot_frame_points(np.nanmean(P, axis=0) @ CAMERA_TO_Z_UP.T)
          for b, (P, ok) in bodies.items()}
    sel = PartnerPolicy("nearest", hold_time=0.0)
    assert sel.update(0.0, up).body == "3"
    # once chosen, body 3 stays the partner while tracked, even when 7 comes nearer
    near7 = {**up, "7": up["7"] * 0.1}
    assert sel.update(0.1, near7).body == "3"
    assert sel.update(0.2, {"7": near7["7"]}).body == "3"             # kept through a dropout
    # 7 stands between the robot and where 3 was: 3 may be hidden, kept occluded_keep_time
    assert sel.update(1.0, {"7": near7["7"]}).body == "3"
    assert sel.update(2.5, {"7": near7["7"]}).body == "7"             # 3 lost: switch
    assert PartnerPolicy("fixed", "7", hold_time=0.0).update(0.0, up).body == "7"
    assert PartnerPolicy("fixed", "5", hold_time=0.0).update(0.0, up).body is None
    with pytest.raises(ValueError, match="body id"):
        PartnerPolicy("fixed")


def _person():
    names = list(sk.NUISI_TO_K4ABT.values())
    local = {"HEAD": [0, 0, 0.65], "NECK": [0, 0, 0.5], "SPINE_CHEST": [0, 0, 0.3],
             "PELVIS": [0, 0, 0], "SHOULDER_LEFT": [0, 0.2, 0.45], "ELBOW_LEFT": [0, 0.25, 0.15],
             "HAND_LEFT": [0.05, 0.25, -0.1], "SHOULDER_RIGHT": [0, -0.2, 0.45],
             "ELBOW_RIGHT": [0.1, -0.25, 0.2], "HAND_RIGHT": [0.35, -0.25, 0.3]}
    return names, np.array([local[n] for n in names]) + [0, 0, 1.0]


def test_position_ingest_camera_frame_hold_and_errors():
    names, P = _person()
    ing = PositionIngestor(rate=10.0, joint_names=names, up_rotation=CAMERA_TO_Z_UP)
    cam = (P + [-2.0, 0.3, 0.0]) @ CAMERA_TO_Z_UP       # the person 2 m in front of the camera
    out, state = ing.push(names, cam, None, T0)
    assert state == TRACKED and len(out) == 1 and out[0][0] == T0
    ref, _ = position_features(P[None], names)
    np.testing.assert_allclose(out[0][1], ref[0], atol=1e-12)
    # a joint with low confidence is held at its last position: INFERRED
    moved = cam.copy()
    moved[6] += [0.0, -0.5, 0.0]
    conf = np.ones(len(names))
    conf[6] = 0.1
    out, state = ing.push(names, moved, conf, T0 + 100_000_000)
    assert state == INFERRED
    np.testing.assert_allclose(out[0][1], ref[0], atol=1e-12)
    with pytest.raises(FrameRejected, match="not after"):
        ing.push(names, cam, None, T0)
    with pytest.raises(FrameRejected, match="only 0 of 10"):
        ing.push(names, cam, np.zeros(10), T0 + 200_000_000)
    with pytest.raises(FrameRejected, match="lacks 1 joints"):
        PositionIngestor(joint_names=names).push(names[:-1], cam[:-1], None, T0)
    assert PositionIngestor(joint_names=names).covers(sk.K4ABT_JOINTS) == []
    assert PositionIngestor(joint_names=["pelvis"]).covers(sk.K4ABT_JOINTS) == ["pelvis"]
    with pytest.raises(ValueError, match="proper rotation"):
        PositionIngestor(up_rotation=np.diag([1.0, 1.0, -1.0]))


def test_positions_to_nao_targets():
    from nao_retarget import nao_model as nm
    from nao_retarget.position_targets import PositionsToNao, joint_names_of_values
    from interaction_learning.features import feature_names
    names, P = _person()
    assert joint_names_of_values(feature_names(names)) == names
    assert joint_names_of_values(list(sk.ANGLE_NAMES)) is None
    m = PositionsToNao(names)
    t = m.targets(P.ravel())
    assert sorted(t) == ["left_hand", "right_hand"]            # upper body: no feet, no head
    i = {n: k for k, n in enumerate(names)}
    human_arm = max(np.linalg.norm(P[i[f"ELBOW_{s}"]] - P[i[f"SHOULDER_{s}"]])
                    + np.linalg.norm(P[i[f"HAND_{s}"]] - P[i[f"ELBOW_{s}"]]) for s in ("LEFT", "RIGHT"))
    assert m.scales["arm"] == pytest.approx(nm.LIMB_LENGTHS["arm"] / human_arm)
    np.testing.assert_allclose(t["right_hand"][0], nm.LIMB_ROOTS["right_hand"] + m.scales["arm"]
                               * (P[i["HAND_RIGHT"]] - P[i["SHOULDER_RIGHT"]]))
    assert t["right_hand"][0][0] > nm.LIMB_ROOTS["right_hand"][0]   # the hand in front
    with pytest.raises(ValueError, match="no shoulder and hand"):
        PositionsToNao(["PELVIS", "HEAD"])


# -- the chain in separate processes, driven by a real recording ------------------------------
def _k4abt_trials():
    from interaction_learning.importers import nuisi
    folder = shared_path("mocap", "nuisi", "v1")
    trials = nuisi.load_v1_pair(folder, "wave1")[:6] + nuisi.load_v1_pair(folder, "highfive1")[:6]
    for t in trials:
        t.partner_joints = t.controlled_joints = tuple(sk.NUISI_TO_K4ABT[j] for j in t.partner_joints)
    return trials


def _marker_array(Marker, MarkerArray, Header, stamp, bodies):
    msg = MarkerArray()
    for body, (P, keep) in bodies.items():
        for name, p, k in zip(sk.NUISI_TO_K4ABT.values(), P, keep):
            if not k:
                continue
            m = Marker()
            m.header = Header(frame_id="depth_camera_link", stamp=stamp)
            m.id = body * 100 + sk.K4ABT_JOINTS.index(name)
            m.type, m.action = Marker.SPHERE, Marker.ADD
            m.pose.position.x, m.pose.position.y, m.pose.position.z = map(float, p)
            m.pose.orientation.w = 1.0
            msg.markers.append(m)
    return msg


def test_azure_kinect_markers_drive_ingest_and_inference_in_separate_processes(
        ros_context, installed_env, tmp_path):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Header
    from visualization_msgs.msg import Marker, MarkerArray
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import save_library
    from interaction_msgs.msg import InteractionResponse
    from builtin_interfaces.msg import Time

    trials = _k4abt_trials()
    held = trials.pop(2)                                 # a wave repetition never trained on
    demos = {}
    for t in trials:
        demos.setdefault(t.behavior, []).append(t.features())
    lib = InteractionLibrary("pm_im", n_states=8, n_iter=10, random_state=0).fit(demos)
    model = tmp_path / "k4abt.npz"
    save_library(model, lib, list(held.controlled_joints), list(held.partner_joints), 10.0,
                 features="positions")

    # the held-out partner as the camera sees it; a second body further away; the partner's
    # left hand marker is dropped in some frames (held by ingest), body 7 loses joints too
    P = held.partner
    T = len(P)
    rng = np.random.default_rng(0)
    keep = np.ones((T, 10), bool)
    keep[1:, 6] = rng.random(T - 1) > 0.3
    keep7 = rng.random((T, 10)) > 0.2
    cam3 = P @ CAMERA_TO_Z_UP
    cam7 = (P + [-2.0, 0.8, 0.0]) @ CAMERA_TO_Z_UP
    # offline reference through the same hold: the last marker seen of a dropped joint
    held_P = P.copy()
    for k in range(1, T):
        held_P[k, ~keep[k]] = held_P[k - 1, ~keep[k]]
    ref_b, _ = position_features(held_P, held.partner_joints)
    engine = InteractionEngine.load(model)
    names_b = engine.value_names_b
    offline = np.array([engine.step(names_b, b).mean for b in ref_b])

    up = ",".join(f"{v:g}" for v in CAMERA_TO_Z_UP.ravel())   # integers, as a user types them
    ingest = Proc("skeleton_ingest", "--ros-args", "-p", "input_type:=azure_kinect",
                  "-p", "input_qos:=reliable", "-p", f"model:={model}",
                  "-p", f"up_rotation:=[{up}]",
                  # the robot faces the partner (who stands at -x); answered from the first frame
                  "-p", "robot_yaw:=3.141592653589793", "-p", "hold_time:=0.0", env=installed_env)
    inference = Proc("interaction_inference", "--ros-args", "-p", f"model:={model}",
                     env=installed_env)
    retarget = ProcRetarget("retarget", env=installed_env)
    with driver_and_executor(ros_context, name="body_tracker") as (node, ex):
        responses = []
        node.create_subscription(InteractionResponse, "/interaction/response", responses.append, 200)
        commands = []
        node.create_subscription(JointState, "/nao/joint_commands", commands.append, 500)
        pub = node.create_publisher(MarkerArray, "/body_tracking_data",
                                    QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE))
        try:
            assert spin_until(ex, lambda: pub.get_subscription_count() > 0
                              and node.count_publishers("/interaction/observed") > 0
                              and node.count_subscribers("/interaction/observed") > 0
                              and node.count_publishers("/interaction/response") > 0
                              and node.count_publishers("/nao/joint_commands") > 0
                              and node.count_subscribers("/interaction/response") >= 2, 30.0)
            # This node sees every endpoint now, but ingest and inference must also have matched
            # each other (reliable, volatile: a posture sent before that is lost); nothing outside
            # the two processes can observe that match, and under load it took over 1 s in CI.
            spin_until(ex, lambda: False, 3.0)
            base = node.get_clock().now().nanoseconds - (T + 10) * 100_000_000
            for k in range(T):
                ns = base + k * 100_000_000
                stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
                pub.publish(_marker_array(Marker, MarkerArray, Header, stamp,
                                          {7: (cam7[k], keep7[k]), 3: (cam3[k], keep[k])}))
                spin_until(ex, lambda: False, 0.08)   # about the model rate: no queue overflows
            assert spin_until(ex, lambda: len(responses) >= T, 20.0), (T, len(responses), ingest.stop(), inference.stop())
            stamps = {(r.header.stamp.sec, r.header.stamp.nanosec) for r in responses}
            answered = lambda: [c for c in commands  # noqa: E731
                                if (c.header.stamp.sec, c.header.stamp.nanosec) in stamps]
            spin_until(ex, lambda: len(answered()) >= T, 20.0)   # IK is slow on a loaded machine
        finally:
            out_ret = retarget.stop()
            out_inf = inference.stop()
            out_ing = ingest.stop()
    assert len(responses) == T, (out_ing, out_inf)
    assert list(responses[0].joint_names) == engine.value_names_a
    online = np.array([r.positions for r in responses])
    np.testing.assert_allclose(online, offline, atol=1e-6)
    assert "Traceback" not in out_ing + out_inf + out_ret
    # retarget answered the position responses: NAO raises its right arm with the wave
    # (RShoulderPitch < 0 is up), and every command is finite and inside the joint limits
    from nao_retarget import nao_model as nm
    moving = answered()                      # the commands that answer a response (its stamp)
    assert len(moving) == T, (len(moving), out_ret)
    q = np.array([c.position for c in moving])
    k = list(moving[0].name).index("RShoulderPitch")
    assert np.all(np.isfinite(q)) and q[:, k].min() < nm.REST_POSTURE["RShoulderPitch"] - 0.5


def test_azure_kinect_model_joints_not_k4abt_is_a_startup_error(installed_env, tmp_path):
    from interaction_learning.importers import nuisi
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import save_library
    trials = nuisi.load_v2(shared_path("mocap", "nuisi", "v2"))[:2]
    lib = InteractionLibrary("pm_im", n_states=4, n_iter=3).fit({"rocket": [t.features() for t in trials]})
    model = tmp_path / "nuitrack.npz"
    save_library(model, lib, list(nuisi.JOINTS), list(nuisi.JOINTS), 10.0, features="positions")
    p = Proc("skeleton_ingest", "--ros-args", "-p", "input_type:=azure_kinect",
             "-p", f"model:={model}", env=installed_env)
    p.popen.wait(timeout=30)
    out = p.stop()
    assert p.popen.returncode == 1 and "are not k4abt joints" in out and "Traceback" not in out
    p = Proc("skeleton_ingest", "--ros-args", "-p", "input_type:=skeleton3d",
             "-p", "up_rotation:=[1,0,0]", env=installed_env)
    p.popen.wait(timeout=30)
    out = p.stop()
    assert p.popen.returncode == 1 and "up_rotation" in out and "9 finite numbers" in out
    assert "Traceback" not in out


def test_offline_converter_from_a_recorded_marker_stream(tmp_path):
    """A recorded /body_tracking_data bag (two bodies, dropped joints) -> a training bag through
    the same grouping and hold code; its features are the recording's."""
    import subprocess
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from std_msgs.msg import Header
    from visualization_msgs.msg import Marker, MarkerArray
    from builtin_interfaces.msg import Time
    from conftest import INSTALL
    from interaction_learning.bagio import read_demonstration_bag, typestore
    trial = _k4abt_trials()[1]
    T = trial.n_frames
    keep = np.ones((T, 10), bool)
    keep[1:, 9] = np.random.default_rng(1).random(T - 1) > 0.3        # HAND_RIGHT drops out
    cam_p = trial.partner @ CAMERA_TO_Z_UP
    cam_c = (trial.controlled + [0.0, 1.5, 0.0]) @ CAMERA_TO_Z_UP
    src = tmp_path / "stream"
    w = Writer(src, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    c = w.add_connection("/body_tracking_data", "visualization_msgs/msg/MarkerArray",
                         typestore=typestore())
    for k in range(T):
        ns = T0 + k * 100_000_000
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        msg = _marker_array(Marker, MarkerArray, Header, stamp,
                            {3: (cam_p[k], keep[k]), 7: (cam_c[k], np.ones(10, bool))})
        w.write(c, ns, serialize_message(msg))
    w.close()
    exe = INSTALL / "interaction_learning" / "lib" / "interaction_learning" / "skeleton_stream_to_bag"
    up = [f"{v:.1f}" for v in CAMERA_TO_Z_UP.ravel()]
    r = subprocess.run([str(exe), str(src), "--input-type", "azure_kinect", "--partner-body", "3",
                        "--controlled-body", "7", "--behavior", "wave", "--body-x", "forward",
                        "--up-rotation", *up, "--out", str(tmp_path / "train")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    d = read_demonstration_bag(tmp_path / "train")
    names = d.opponent_skeleton.names           # the joints the stream carries, in k4abt order
    assert sorted(names) == sorted(trial.partner_joints) and d.behavior == "wave"
    assert names == tuple(j for j in sk.K4ABT_JOINTS if j in names)
    _, A, B = d.aligned_features(10.0, "positions")
    assert len(A) == T
    held_P = trial.partner.copy()
    for k in range(1, T):
        held_P[k, ~keep[k]] = held_P[k - 1, ~keep[k]]
    order = [trial.partner_joints.index(j) for j in names]
    ref_b, _ = position_features(held_P[:, order], names)
    ref_a, _ = position_features(trial.controlled[:, order], names)
    np.testing.assert_allclose(B, ref_b, atol=1e-6)
    np.testing.assert_allclose(A, ref_a, atol=1e-6)
