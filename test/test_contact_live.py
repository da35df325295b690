"""Task-space contact on the live path (issue 20): ``train --contact-adapt`` writes the contact
model into the model file, the live pipeline computes the partner-relative channels from the
partner's frame in the robot's (static transform or /tf), online equals offline."""
import numpy as np
import pytest

from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs

RATE = 10.0
TRAIN_DISTANCES = (0.75, 0.9, 1.05, 1.2, 0.82, 0.97, 1.12, 1.27)
TEST_DISTANCES = (0.8, 1.0, 1.18)


def _write_bags(folder, distances, seed=0, shared=True):
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.importers import PairRecording as Rec
    for k, (A, B) in enumerate(contact_pairs(distances, seed=seed)):
        write_trial_bag(folder / f"m{k}", Rec(B, A, CONTACT_JOINTS, CONTACT_JOINTS, "meet", f"m{k}",
                                              (0, len(A)), np.arange(len(A)) / RATE, RATE,
                                              shared_frame=shared))
    return folder


@pytest.fixture(scope="module")
def meet_models(tmp_path_factory):
    """ppca_im trained by ``train`` on the synthetic ``meet`` bags, with and without
    ``--contact-adapt`` (both in plain body-frame metres, so the contact model is the only
    difference)."""
    from interaction_learning.cli import train
    tmp = tmp_path_factory.mktemp("meet")
    bags = _write_bags(tmp / "bags", TRAIN_DISTANCES)
    common = [str(bags), "--features", "positions", "--algorithm", "ppca_im", "--tau", "3",
              "--latent-dims", "2", "--no-recalibrate", "--quiet"]
    paths = {"plain": tmp / "plain.npz", "contact": tmp / "contact.npz"}
    assert train.main(common + ["--no-rest-relative", "--no-size-normalised", "--no-contact-adapt",
                                "--out", str(paths["plain"])]) == 0
    assert train.main(common + ["--no-rest-relative", "--no-size-normalised", "--contact-adapt",
                                "--contact-threshold", "0.05", "--out", str(paths["contact"])]) == 0
    return paths


def _reach(pred, A, B, radius=0.05):
    """Reach figures (contact.ContactAccumulator) of body-frame predictions on one recording."""
    from interaction_learning.contact import ContactAccumulator, contact_trial, world_info
    from interaction_learning.features import body_frame
    world = world_info(body_frame(A[0], CONTACT_JOINTS, B[0]), A, B, CONTACT_JOINTS, CONTACT_JOINTS)
    acc = ContactAccumulator(1)
    j = CONTACT_JOINTS.index("right_hand")
    acc.add(contact_trial(pred, world, [(j, j)], slice(0, len(A)), radius, RATE))
    return acc


def _offline_B(A, B, partner_relative):
    from interaction_learning.features import body_frame, position_features, with_partner_relative
    fa = body_frame(A[0], CONTACT_JOINTS, B[0])
    Bf, _ = position_features(B, CONTACT_JOINTS, A)
    return with_partner_relative(Bf, fa, B) if partner_relative else Bf


def test_train_contact_adapt_model_file_adapts(meet_models):
    """The model file of ``train --contact-adapt`` carries the ContactModel (pairs found without
    joint names, partner_relative and the controlled height recorded); its library's predict on
    partners at new distances reaches their hand where the same model without it does not."""
    from interaction_learning.model_io import load_library
    plain, pmeta = load_library(meet_models["plain"])
    lib, meta = load_library(meet_models["contact"])
    assert lib.contact is not None and plain.contact is None
    assert meta["feature_options"]["partner_relative"] is True
    assert meta["feature_options"]["controlled_height"] == pytest.approx(1.0, abs=0.01)
    assert pmeta.get("feature_options", {}) in ({}, None)
    assert [(d["controlled"], d["partner"]) for d in lib.contact.describe(
        meta["joint_names_a"], meta["joint_names_b"])] == [("right_hand", "right_hand")]
    from interaction_learning.contact import ContactAccumulator
    accs = {k: ContactAccumulator(1) for k in ("plain", "contact")}
    for A, B in contact_pairs(TEST_DISTANCES, seed=5):
        for name, library, rel in (("plain", plain, False), ("contact", lib, True)):
            pred = library.predict(_offline_B(A, B, rel))["mean"]
            accs[name].parts[0] += _reach(pred, A, B).parts[0]
    s = {k: a.summary() for k, a in accs.items()}
    assert s["plain"]["frames"] == s["contact"]["frames"] >= 30
    # measured (radius 5 cm, 30 contact frames): reach 100 % / median miss 0.06 cm with the
    # contact model, 60 % / 4.0 cm without (one of the 3 partners never reached)
    assert s["contact"]["reach_rate"] >= 0.95 and s["plain"]["reach_rate"] <= 0.7
    assert s["contact"]["median_miss_cm"] < 1.0 < s["plain"]["median_miss_cm"]
    assert s["contact"]["never_reached"] == 0 < s["plain"]["never_reached"]


def test_train_contact_errors_are_one_line(tmp_path, capsys):
    from interaction_learning.cli import train
    nuisi_like = _write_bags(tmp_path / "own", TRAIN_DISTANCES[:2], shared=False)
    base = ["--features", "positions", "--out", str(tmp_path / "m.npz")]
    assert train.main([str(nuisi_like), "--contact-adapt"] + base) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not in one world frame" in err[0] and "m0" in err[0]
    assert not (tmp_path / "m.npz").exists()
    for argv, words in (([str(nuisi_like), "--contact-adapt", "--out", str(tmp_path / "m.npz")],
                         "need --features positions"),
                        ([str(nuisi_like), "--contact-adapt", "--velocity"] + base,
                         "cannot be combined with --velocity"),
                        ([str(nuisi_like), "--contact-threshold", "0.2"] + base,
                         "give --contact-adapt too")):
        with pytest.raises(SystemExit):
            train.main(argv)
        assert words in capsys.readouterr().err
    with pytest.raises(SystemExit):
        train.main(["--help"])
    out = capsys.readouterr().out
    assert "--contact-adapt" in out and "--contact-radius" in out and "--partner-relative" in out


# -- the live path: the partner seen from the robot (robot_view), online == offline ------------
SENSOR = [1.0, 0.2, 0.6, 0.0, 0.0, 1.0, 0.0]      # a sensor 1 m ahead of NAO's torso, facing it


def _robot_scene(controlled_height=None, distance=1.0, seed=9):
    """A meet recording's partner scaled about the controlled person's pelvis to face the robot
    (the contact_replay construction, by NAO's torso height over ``controlled_height``, default
    the recording's own pelvis height; the torso frame stands for the pelvis frame) and seen by
    SENSOR: (A_world, B_world, B_sensor (T, K, 3), scale)."""
    from interaction_learning.contract import ROBOT_TORSO_HEIGHT_M
    from interaction_learning.features import body_frame
    from interaction_learning.tf_tree import Transform, parse_transform
    (A, B), = contact_pairs((distance,), seed=seed)
    fa = body_frame(A[0], CONTACT_JOINTS, B[0])
    s = ROBOT_TORSO_HEIGHT_M / (controlled_height or fa.origin[2])
    B_torso = s * fa.apply(B).reshape(B.shape)
    B_sensor = Transform(*parse_transform(SENSOR)).inverse().apply(B_torso)
    return A, B, B_sensor, s


def test_robot_view_gives_the_trained_channels():
    """The partner scaled to face the robot and seen through a sensor: RobotView (the
    partner_to_robot transform, then the human/NAO height ratio) gives exactly the
    partner-relative channels the model was trained on; the transform's format and the view's
    errors are one line."""
    from interaction_learning.features import body_frame, with_partner_relative
    from interaction_learning.robot_view import RobotView
    from interaction_learning.contract import ROBOT_TORSO_HEIGHT_M
    A, B, B_sensor, s = _robot_scene()
    fa = body_frame(A[0], CONTACT_JOINTS, B[0])
    view = RobotView(fa.origin[2], SENSOR)
    assert view.scale == pytest.approx(s) and 0.3 < s < 0.34
    trained = with_partner_relative(np.zeros((len(B), B.shape[1] * 3)), fa, B)[:, B.shape[1] * 3:]
    np.testing.assert_allclose(view.apply(B_sensor), trained, atol=1e-12)
    np.testing.assert_allclose(view.own(s * np.ones(3)), np.ones(3), atol=1e-15)
    np.testing.assert_allclose(view.robot_from_model(view.apply(B_sensor)),
                               B_sensor @ np.diag([-1.0, -1, 1]) + SENSOR[:3], atol=1e-12)
    with pytest.raises(ValueError, match="controlled_height"):
        RobotView.for_model({"partner_relative": True}, "m.npz")
    assert RobotView.for_model({}, "m.npz") is None
    with pytest.raises(ValueError, match="not unit length"):
        RobotView(1.0, [0, 0, 0, 0, 0, 0, 0])
    # the robot's height is nao_retarget's (one number in the contract, checked against the IK)
    from nao_retarget.balance import BalanceIK
    ik = BalanceIK()
    ik.reset()
    assert ik.standing_height == pytest.approx(ROBOT_TORSO_HEIGHT_M, abs=0.002)


def _run_live(ros_context, model, B_sensor, ingest_params=(), tf_publish=None, timeout=10.0,
              late=0):
    """skeleton_ingest + interaction_inference in one executor over DDS: the Skeleton3D frames
    B_sensor at 10 Hz stamps in (the last ``late`` of them 2 s later), the observed postures,
    the responses and (received, dropped by reason, inference drops) out."""
    from geometry_msgs.msg import Point
    from rclpy.parameter import Parameter
    from conftest import driver_and_executor, spin_until
    from interaction_ros.topics import CONTACT_PHASE, HUMAN_SKELETON, OBSERVED, PARTNER_FORECAST, RESPONSE, qos
    from interaction_ros.stamps import NS_PER_S, ns_to_stamp
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    from interaction_msgs.msg import (AgentPosture, ContactPhase, InteractionResponse,
                                      PartnerForecast, Skeleton3D)
    ingest = SkeletonIngestNode(context=ros_context, parameter_overrides=[
        Parameter("model", value=str(model)), Parameter("input_type", value="skeleton3d"),
        *ingest_params])
    inference = InteractionInferenceNode(context=ros_context,
                                         parameter_overrides=[Parameter("model", value=str(model))])
    observed, responses, phases, forecasts = [], [], [], []
    with driver_and_executor(ros_context, ingest, inference) as (driver, ex):
        if tf_publish is not None:
            tf_publish(driver, ex)
        pub = driver.create_publisher(Skeleton3D, HUMAN_SKELETON, qos("sensor_data"))
        driver.create_subscription(AgentPosture, OBSERVED, observed.append, qos("reliable", 100))
        driver.create_subscription(InteractionResponse, RESPONSE, responses.append,
                                   qos("reliable", 100))
        driver.create_subscription(ContactPhase, CONTACT_PHASE, phases.append,
                                   qos("reliable", 100))
        driver.create_subscription(PartnerForecast, PARTNER_FORECAST, forecasts.append,
                                   qos("reliable", 100))
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0
                          and inference.pub_response.get_subscription_count() > 0, 5.0)
        t0 = driver.get_clock().now().nanoseconds - 10 * NS_PER_S
        for k, frame in enumerate(B_sensor):
            m = Skeleton3D(joint_names=list(CONTACT_JOINTS),
                           positions=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in frame],
                           confidences=[1.0] * len(CONTACT_JOINTS))
            lag = 2 * NS_PER_S if k >= len(B_sensor) - late else 0
            m.header.stamp = ns_to_stamp(t0 + k * NS_PER_S // 10 + lag, type(m.header.stamp))
            m.header.frame_id = "camera"
            pub.publish(m)
            assert spin_until(ex, lambda: ingest.received > k, 2.0)
        spin_until(ex, lambda: len(responses) >= len(B_sensor) - late, timeout)
        if late:
            spin_until(ex, lambda: False, 0.3)
        spin_until(ex, lambda: len(phases) >= len(responses), 1.0)
        stats = (ingest.received, dict(ingest.dropped), inference.dropped, phases, forecasts)
    return observed, responses, stats


def _robot_position(A, B, s):
    """The controlled person's mean joint at the first frame (what training's partner body frame
    points its x at) as the sensor sees the robot scene: skeleton_ingest's robot_position."""
    from interaction_learning.features import body_frame
    from interaction_learning.tf_tree import Transform, parse_transform
    fa = body_frame(A[0], CONTACT_JOINTS, B[0])
    mean = s * fa.apply(A[0].mean(axis=0)[None]).ravel()
    return Transform(*parse_transform(SENSOR)).inverse().apply(mean).tolist()


def test_live_contact_model_equals_offline_predict(meet_models, ros_context):
    """Over real DDS: skeleton_ingest (static partner_to_robot) sees a meet recording's partner
    scaled to face the robot, computes the features of the contact model's file (the scene at
    the trained person's scale), interaction_inference answers: the observed features equal the
    offline features of the recording itself and the responses equal
    InteractionLibrary.predict on it; the contact model moved the right hand."""
    from rclpy.parameter import Parameter
    from interaction_learning.model_io import load_library
    from interaction_learning.robot_view import partner_relative_names
    lib, meta = load_library(meet_models["contact"])
    height = meta["feature_options"]["controlled_height"]
    A, B, B_sensor, s = _robot_scene(height)
    observed, responses, stats = _run_live(
        ros_context, meet_models["contact"], B_sensor,
        [Parameter("partner_to_robot", value=SENSOR), Parameter("body_x", value="robot"),
         Parameter("robot_position", value=_robot_position(A, B, s))])
    T, K3 = len(B_sensor), 3 * len(CONTACT_JOINTS)
    assert len(responses) == T and stats[1] == {} and stats[2] == 0, stats
    assert list(observed[0].joint_names)[K3:] == partner_relative_names(CONTACT_JOINTS)
    live_B = np.array([m.angles for m in observed])
    offline_B = _offline_B(A, B, True)                  # evaluate's / train's features
    np.testing.assert_allclose(live_B, offline_B, atol=1e-9)
    off = lib.predict(offline_B)["mean"]
    np.testing.assert_allclose(np.array([r.positions for r in responses]), off, atol=1e-9)
    # the contact model moved the right hand (and nothing else) on the contact frames
    import copy
    bare = copy.copy(lib)
    bare.contact = None
    moved = np.abs(off - bare.predict(offline_B[:, :K3])["mean"]).reshape(T, -1, 3).max(axis=2)
    hand = CONTACT_JOINTS.index("right_hand")
    assert moved[:, hand].max() > 0.01 and np.delete(moved, hand, axis=1).max() < 1e-12
    # p(contact) on interaction/contact, one ContactPhase per frame, as the library computes it
    phases = stats[3]
    assert len(phases) == T and [p.header.stamp for p in phases] == [r.header.stamp for r in responses]
    assert {(tuple(p.controlled_joints), tuple(p.partner_joints)) for p in phases} == {
        (("right_hand",), ("right_hand",))}
    raw = bare.predict(offline_B[:, :K3])
    np.testing.assert_allclose([p.weights[0] for p in phases],
                               lib.contact.phase_track(offline_B, raw["mean"], 0)[:, 0], atol=1e-9)
    # the partner forecast names the model's own partner values (not the robot/ channels)
    from interaction_learning.features import feature_names
    assert stats[4] and all(list(f.joint_names) == feature_names(CONTACT_JOINTS)
                            and len(f.positions) == f.steps * K3 for f in stats[4])
    w = np.array([p.weights[0] for p in phases])
    assert w[:3].max() < 0.1 and w.max() > 0.9          # at rest: no contact; reaching: contact
    # and the live answer meets the partner's hand: measured 10/10 contact frames, 0.06 cm
    reach = _reach(np.array([r.positions for r in responses]), A, B).summary()
    assert reach["frames"] >= 8 and reach["reach_rate"] == 1.0 and reach["median_miss_cm"] < 1.0


# -- /tf: the partner's frame -> the robot's torso through the tf tree -------------------------
def test_tf_tree_composes_inverts_and_goes_stale():
    from interaction_learning.tf_tree import TfLookupError, TfTree, Transform
    rng = np.random.default_rng(0)

    def rand():
        q = rng.normal(size=4)
        return Transform.from_xyz_quat(rng.normal(size=3), q / np.linalg.norm(q))
    world_torso, torso_head, head_cam, world_odom = rand(), rand(), rand(), rand()
    tree = TfTree()
    tree.set("world", "torso", world_torso, stamp_ns=10**9)
    tree.set("torso", "head", torso_head, static=True)
    tree.set("/head", "camera", head_cam, static=True)          # a leading slash is ignored
    tree.set("world", "odom", world_odom, static=True)
    p = rng.normal(size=(5, 3))
    np.testing.assert_allclose(tree.lookup("torso", "camera").apply(p),
                               torso_head.apply(head_cam.apply(p)), atol=1e-12)
    np.testing.assert_allclose(tree.lookup("camera", "torso").apply(torso_head.apply(head_cam.apply(p))),
                               p, atol=1e-12)
    np.testing.assert_allclose(   # across the root: camera -> head -> torso -> world -> odom
        tree.lookup("odom", "camera").apply(p),
        world_odom.inverse().apply(world_torso.apply(torso_head.apply(head_cam.apply(p)))), atol=1e-12)
    np.testing.assert_allclose(tree.lookup("head", "head").apply(p), p, atol=1e-15)
    # staleness: the dynamic world -> torso edge, not the static ones
    tree.lookup("torso", "camera", at_ns=5 * 10**9, max_age=0.5)           # static only: fine
    with pytest.raises(TfLookupError, match=r"'world' -> 'torso' is 4.000 s old"):
        tree.lookup("odom", "camera", at_ns=5 * 10**9, max_age=0.5)
    tree.lookup("odom", "camera", at_ns=int(1.4e9), max_age=0.5)
    with pytest.raises(TfLookupError, match="'kinect' is not in the tree"):
        tree.lookup("torso", "kinect")
    tree.set("map", "sensor", rand())
    with pytest.raises(TfLookupError, match="not connected"):
        tree.lookup("torso", "sensor")
    with pytest.raises(ValueError, match="not unit length"):
        Transform.from_xyz_quat([0, 0, 0], [0, 0, 0, 0.2])


def test_tf_needs_tf2_msgs_or_says_so(ros_context, monkeypatch, meet_models):
    """Without tf2_msgs, asking for a /tf lookup is a start-up error naming the package."""
    import sys
    from rclpy.parameter import Parameter
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    monkeypatch.setitem(sys.modules, "tf2_msgs.msg", None)        # import fails: not installed
    monkeypatch.setitem(sys.modules, "tf2_msgs", None)
    with pytest.raises(ValueError, match="needs the tf2_msgs package"):
        SkeletonIngestNode(context=ros_context, parameter_overrides=[
            Parameter("model", value=str(meet_models["contact"])),
            Parameter("input_type", value="skeleton3d"), Parameter("partner_frame", value="camera")])


def test_live_contact_through_tf(meet_models, ros_context):
    """The same scene, the transform from the tf tree instead of partner_to_robot: a static
    world -> camera (/tf_static, latched, sent before the nodes start) and a 10 Hz world -> torso
    (/tf) in real tf2_msgs over DDS; the features equal the offline ones. A frame whose
    world -> torso transform is older than tf_max_age is dropped (reason transform), the node
    keeps running."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        pytest.skip("tf2_msgs is not installed (../shared/ros2_tools builds it; scripts/test.sh "
                    "sources $ROS2_TOOLS_SETUP): no /tf to test")
    from geometry_msgs.msg import TransformStamped
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from interaction_ros.topics import TF, TF_STATIC, qos
    from interaction_ros.stamps import NS_PER_S, ns_to_stamp
    from interaction_learning.model_io import read_metadata
    from interaction_learning.tf_tree import Transform, parse_transform
    height = read_metadata(meet_models["contact"])["feature_options"]["controlled_height"]
    A, B, B_sensor, s = _robot_scene(height)
    world_torso = Transform.from_xyz_quat([0.3, -0.2, 0.32], [0, 0, np.sin(0.2), np.cos(0.2)])
    world_cam = world_torso @ Transform(*parse_transform(SENSOR))   # torso -> camera is SENSOR

    def stamped(parent, child, T, stamp_ns):
        q = _quat(T.R)
        ts = TransformStamped()
        ts.header.frame_id, ts.child_frame_id = parent, child
        ts.header.stamp = ns_to_stamp(stamp_ns, type(ts.header.stamp))
        (ts.transform.translation.x, ts.transform.translation.y,
         ts.transform.translation.z) = map(float, T.t)
        (ts.transform.rotation.x, ts.transform.rotation.y, ts.transform.rotation.z,
         ts.transform.rotation.w) = map(float, q)
        return ts

    holder = {}

    def tf_publish(driver, ex):
        static = driver.create_publisher(TFMessage, TF_STATIC, QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
            reliability=ReliabilityPolicy.RELIABLE))
        static.publish(TFMessage(transforms=[stamped("world", "camera", world_cam, 0)]))
        holder["tf"] = driver.create_publisher(TFMessage, TF, qos("reliable", 100))
        t0 = driver.get_clock().now().nanoseconds - 10 * NS_PER_S
        holder["tf"].publish(TFMessage(transforms=[
            stamped("world", "torso", world_torso, t0 + k * NS_PER_S // 10)
            for k in range(len(B_sensor))]))
    observed, responses, stats = _run_live(
        ros_context, meet_models["contact"], B_sensor,
        [Parameter("partner_frame", value="camera"), Parameter("body_x", value="robot"),
         Parameter("robot_position", value=_robot_position(A, B, s))], tf_publish=tf_publish,
        late=1)
    T = len(B_sensor)
    assert len(responses) == T - 1 and stats[1] == {"transform": 1}, stats
    np.testing.assert_allclose(np.array([m.angles for m in observed]),
                               _offline_B(A, B, True)[:-1], atol=1e-9)


def _quat(R):
    """Rotation matrix -> quaternion (x, y, z, w)."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(R).as_quat()


def test_retarget_takes_the_partner_from_the_same_tf_tree(ros_context):
    """retarget with partner_frame: the partner's hand reaches NAO's torso frame through the tf
    tree (the one skeleton_ingest reads), equal to the static partner_to_robot of the same
    transform; an unknown frame drops the partner frame with the reason, the node runs on."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        pytest.skip("tf2_msgs is not installed (../shared/ros2_tools builds it; scripts/test.sh "
                    "sources $ROS2_TOOLS_SETUP): no /tf to test")
    from geometry_msgs.msg import Point, TransformStamped
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from conftest import driver_and_executor, spin_until
    from interaction_ros.topics import TF_STATIC
    from interaction_msgs.msg import Skeleton3D
    from nao_retarget.contact_target import to_robot
    from nao_retarget.nodes.retarget import RetargetNode
    node = RetargetNode(context=ros_context, parameter_overrides=[
        Parameter("contact_radius", value=0.1), Parameter("partner_frame", value="camera")])
    with driver_and_executor(ros_context, node) as (driver, ex):
        static = driver.create_publisher(TFMessage, TF_STATIC, QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
            reliability=ReliabilityPolicy.RELIABLE))
        ts = TransformStamped()
        ts.header.frame_id, ts.child_frame_id = "torso", "camera"
        tr, q = ts.transform.translation, ts.transform.rotation
        tr.x, tr.y, tr.z = SENSOR[:3]
        q.x, q.y, q.z, q.w = SENSOR[3:]
        static.publish(TFMessage(transforms=[ts]))
        assert spin_until(ex, lambda: "camera" in node.tf.tree.frames(), 5.0)
        hand = [0.4, 0.1, 0.2]
        sk3 = Skeleton3D(joint_names=["pelvis", "right_hand"],
                         positions=[Point(), Point(x=hand[0], y=hand[1], z=hand[2])])
        node.on_partner(sk3)
        np.testing.assert_allclose(node.contact.partner, to_robot(hand, SENSOR), atol=1e-12)
        before = node.contact.partner.copy()
        node.partner_frame = "kinect"            # not in the tree: dropped, nothing changes
        node.on_partner(Skeleton3D(joint_names=["pelvis", "right_hand"],
                                   positions=[Point(), Point(x=9.0)]))
        np.testing.assert_array_equal(node.contact.partner, before)
        assert len(node.tf.subs) == 2
        assert node.set_parameters([Parameter("contact_radius", value=0.0)])[0].successful
        assert node.tf is None and node.sub_partner is None      # no tf subscriptions left


def test_retarget_contact_weight_from_the_model(ros_context):
    """contact_source model: the hand goes to the partner's hand by the ContactPhase's p(contact)
    even where the geometric rule gives 0 (the response's hand 15 cm away, beyond twice the
    radius); a phase of 0 leaves it on the response's target; a malformed phase is dropped."""
    from geometry_msgs.msg import Point
    from rclpy.parameter import Parameter
    from interaction_msgs.msg import ContactPhase, InteractionResponse, Skeleton3D
    from nao_retarget.nodes.retarget import RetargetNode
    names = [f"{j}.{a}" for j in ("pelvis", "left_shoulder", "right_shoulder", "right_hand")
             for a in "xyz"]
    pose = np.array([[0, 0, 0], [0, 0.2, 0.4], [0, -0.2, 0.4], [0.45, -0.2, 0.35]])
    ends = {}
    for source, phase in (("geometric", None), ("model", 1.0), ("model", 0.0)):
        node = RetargetNode(context=ros_context, parameter_overrides=[
            Parameter("contact_radius", value=0.05), Parameter("contact_source", value=source)])
        try:
            assert (node.sub_phase is not None) == (source == "model")
            m = InteractionResponse(joint_names=names, positions=pose.ravel().tolist())
            targets, _ = node._targets_of(m)
            goal = targets["right_hand"][0] + [-0.10, 0.0, 0.11]     # 15 cm, in reach
            sk3 = Skeleton3D(joint_names=["pelvis", "right_hand"],
                             positions=[Point(), Point(x=float(goal[0]), y=float(goal[1]),
                                                       z=float(goal[2]))])
            node.on_contact_phase(ContactPhase(controlled_joints=["right_hand"], weights=[0.5, 0.5]))
            for k in range(20):
                node.on_partner(sk3)
                if phase is not None:
                    node.on_contact_phase(ContactPhase(controlled_joints=["right_hand"],
                                                       partner_joints=["right_hand"],
                                                       weights=[phase]))
                m.header.stamp.sec, m.header.stamp.nanosec = 100 + k // 10, (k % 10) * 100_000_000
                node.on_response(m)
            pl = node.balance_ik.placements()
            hand = pl["right_hand"][0] - [pl["torso"][0][0], pl["torso"][0][1],
                                          node.balance_ik._h_prev]
            ends[(source, phase)] = (np.linalg.norm(hand - goal), node.contact.weight)
            assert not node.set_parameters([Parameter("contact_source", value="x")])[0].successful
        finally:
            node.destroy_node()
    assert ends[("geometric", None)][1] == 0.0 and ends[("model", 1.0)][1] == 1.0
    assert ends[("model", 1.0)][0] < 0.03 < 0.1 < ends[("model", 0.0)][0]
    assert ends[("model", 0.0)][1] == 0.0


def test_simulated_nao_meets_the_partner_by_the_models_phase(meet_models):
    """The whole chain without ROS (studies.contact_replay.replay_contact_model): a meet partner scaled
    to face the free-standing MuJoCo NAO, the ingest's robot view, the engine's response and
    p(contact), retarget's override weighted by it, balance IK, safety filter. On the contact
    frames NAO's hand is within 3 cm of its contact target on >= 90 % of them (measured 9/10,
    median 1.0 cm; p(contact) 1.0 there, ~0 at rest), no fall; without the override it stays
    far from the partner's hand."""
    from studies.contact_replay import replay_contact_model
    out = replay_contact_model(meet_models["contact"])
    out["sim"].close()
    assert out["frames"] >= 8 and not out["fell"]
    assert out["within_3cm"] >= 0.9 and out["median_to_target_cm"] < 2.0
    assert out["mean_weight_contact"] > 0.9 and out["max_weight_rest"] < 0.05
    assert out["balance"]["min_support_margin_cm"] > 0
    bare = replay_contact_model(meet_models["contact"], use_phase=False)
    bare["sim"].close()
    assert bare["median_to_partner_cm"] > 3 * out["median_to_partner_cm"] + 3.0


def test_ingest_robot_view_parameters(ros_context, meet_models):
    """skeleton_ingest with a contact model: partner_to_robot set at run time takes effect (the
    view's transform) or is refused with the reason; tf_max_age too; partner_frame and
    robot_frame are read-only; without partner_frame there is no tf subscription."""
    from rclpy.parameter import Parameter
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    node = SkeletonIngestNode(context=ros_context, parameter_overrides=[
        Parameter("model", value=str(meet_models["contact"])),
        Parameter("input_type", value="skeleton3d")])
    try:
        assert node.tf is None and node.robot_view is not None
        bad = node.set_parameters([Parameter("partner_to_robot", value=[0.0] * 7)])[0]
        assert not bad.successful and "not unit length" in bad.reason
        assert node.set_parameters([Parameter("partner_to_robot", value=SENSOR)])[0].successful
        np.testing.assert_allclose(node.robot_view.apply(np.zeros((1, 3))),
                                   np.array(SENSOR[:3]) / node.robot_view.scale, atol=1e-12)
        assert node.set_parameters([Parameter("tf_max_age", value=2.0)])[0].successful
        assert node.tf_max_age == 2.0
        assert not node.set_parameters([Parameter("tf_max_age", value=-1.0)])[0].successful
        for name in ("partner_frame", "robot_frame"):
            assert not node.set_parameters([Parameter(name, value="x")])[0].successful
    finally:
        node.destroy_node()


def test_partner_body_frame_points_at_the_robot_of_the_transform():
    """body_x robot with a partner-relative model and robot_position left at its default: the
    partner's body frame x points (horizontally) at the robot's torso as the same transform
    places it in the sensor frame -- one source for where the robot is."""
    from interaction_learning.body_tracking import PositionIngestor
    from interaction_learning.robot_view import RobotView
    A, B, B_sensor, s = _robot_scene()
    view = RobotView(1.0, SENSOR)
    ing = PositionIngestor(joint_names=CONTACT_JOINTS, robot_position=[0.0, 0.0, 0.0],
                           robot_view=view, robot_from_view=True)
    ing.push(CONTACT_JOINTS, B_sensor[0], None, 0)
    robot = view.robot_origin()
    np.testing.assert_allclose(robot, [1.0, 0.2, -0.6], atol=1e-12)   # SENSOR's inverse
    want = (robot - B_sensor[0].mean(axis=0)) * [1, 1, 0]     # body_frame: from the joints' mean
    np.testing.assert_allclose(ing.frame.rotation[0], want / np.linalg.norm(want), atol=1e-9)


# -- the contact model on the person-invariant features (rest-relative + size-normalised) -----
def test_train_contact_adapt_on_default_features_and_tuned(tmp_path):
    """``train --contact-adapt`` on the default position features (rest-relative +
    size-normalised, no flag) and with ``--tune``: the file records both, the engine answers
    each frame as the offline library does (the partner-relative half passes the transform in
    metres, the contact model adapts in the trained person's metres), and a partner at a new
    distance is met where the same features without the contact model miss."""
    from interaction_learning.cli import train
    from interaction_learning.contact import ContactAccumulator
    from interaction_learning.features import FeatureTransform, feature_names, hold_mask
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.model_io import load_library
    from interaction_learning.robot_view import partner_relative_names
    bags = _write_bags(tmp_path / "bags", TRAIN_DISTANCES)
    common = [str(bags), "--features", "positions", "--algorithm", "ppca_im", "--tau", "3",
              "--quiet"]
    out = tmp_path / "m.npz"
    assert train.main(common + ["--contact-adapt", "--contact-threshold", "0.05", "--tune",
                                "--tune-grid", "n_components=2,3", "--out", str(out)]) == 0
    lib, meta = load_library(out)
    fo = meta["feature_options"]
    assert fo["rest_own"] and fo["size_normalised"] and fo["partner_relative"]
    assert meta["provenance"]["tuning"]["chosen"]["n_components"] in (2, 3)
    assert lib.contact is not None and lib.contact.err_ is not None    # cross-fitted
    plain_out = tmp_path / "plain.npz"
    assert train.main(common + ["--latent-dims", "2", "--no-contact-adapt",
                                "--out", str(plain_out)]) == 0
    plain, _ = load_library(plain_out)
    engine = InteractionEngine.load(str(out))
    names = feature_names(CONTACT_JOINTS) + partner_relative_names(CONTACT_JOINTS)
    ft = FeatureTransform.from_options(fo)
    accs = {k: ContactAccumulator(1) for k in ("plain", "contact")}
    for A, B in contact_pairs(TEST_DISTANCES, seed=5):
        engine.reset()
        Bx = _offline_B(A, B, True)
        live = np.array([engine.step(names, b).mean for b in Bx])
        pred = lib.predict(ft.transform_b(Bx, CONTACT_JOINTS),
                           a_map=ft.run_time_map(fo["size_a"], fo["rest_a"]))
        # the default idle-joint hold: the joints a behaviour does not use at the own rest
        off = pred["mean"] * hold_mask(fo.get("idle_joints", {}), lib.behaviors_,
                                       CONTACT_JOINTS)[pred["selected"]]
        np.testing.assert_allclose(live, ft.inverse_transform_a(off, fo["size_a"], fo["rest_a"]),
                                   atol=1e-9)
        accs["contact"].parts[0] += _reach(live, A, B).parts[0]
        ftp = FeatureTransform(rest_own=True, size_normalised=True)     # the plain defaults
        p = plain.predict(ftp.transform_b(_offline_B(A, B, False), CONTACT_JOINTS))["mean"]
        pm = ftp.inverse_transform_a(p, size_a=fo["size_a"], rest_a=fo["rest_a"])
        accs["plain"].parts[0] += _reach(pm, A, B).parts[0]
    s = {k: a.summary() for k, a in accs.items()}
    assert s["contact"]["frames"] >= 30
    assert s["contact"]["reach_rate"] >= 0.9 and s["contact"]["median_miss_cm"] < 2.0, s
    assert s["contact"]["median_miss_cm"] < s["plain"]["median_miss_cm"], s


def test_evaluate_contact_adapt_on_default_features(tmp_path, capsys):
    """``evaluate --contact-adapt`` keeps the default person-invariant features and reports each
    project model twice: adapted, and NAME/no_contact (the same fitted model before the
    adaptation), whose figures equal a run without --contact-adapt; the baselines see what
    the models see (the partner in their own frame) in both runs."""
    import json
    from interaction_learning.cli import evaluate
    bags = _write_bags(tmp_path / "bags", TRAIN_DISTANCES[:6])
    base = [str(bags), "--features", "positions", "--methods", "ppca_im", "ridge",
            "--set", "ppca_im.tau=3", "--set", "ppca_im.n_components=2",
            "--contact", "right_hand:right_hand", "--quiet"]
    res = {}
    for name, extra in (("plain", ["--no-contact-adapt"]), ("adapt", ["--contact-adapt"])):
        assert evaluate.main(base + extra + ["--json", str(tmp_path / f"{name}.json")]) == 0
        res[name] = json.loads((tmp_path / f"{name}.json").read_text())["methods"]
    out = capsys.readouterr().out
    assert "rest_own" in out and "size_normalised" in out     # the features line
    assert set(res["adapt"]) == {"ppca_im", "ppca_im/no_contact", "ridge"}
    for key in ("rmse_cm", "recognition"):
        assert res["adapt"]["ppca_im/no_contact"][key] == pytest.approx(res["plain"]["ppca_im"][key], abs=1e-9)
    assert res["adapt"]["ridge"]["rmse_cm"] == pytest.approx(res["plain"]["ridge"]["rmse_cm"], abs=1e-9)
    c, c0 = res["adapt"]["ppca_im"]["contact"], res["adapt"]["ppca_im/no_contact"]["contact"]
    assert c["frames"] == c0["frames"] > 0
    assert c["median_miss_cm"] < c0["median_miss_cm"] and c["reach_rate"] >= c0["reach_rate"]
