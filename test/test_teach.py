"""Teaching a behaviour live (the teach node): the repetitions of a continuous session found
(NuiSI v2 Rocket against its listed ranges, NuiSI v1 plausible), the session written as the
demonstration bags train reads, retrained in a separate process, cross-validated and swapped
into a running interaction_inference over real DDS; bad sessions change nothing."""
import json
import os
import sys
import time

import numpy as np
import pytest

from conftest import REPO, shared_path
from test_ros2_cli import ros2, ros2_env  # noqa: F401  (the real ros2 command line, or a skip)

sys.path.insert(0, str(REPO))       # the scenes are the study's (python -m studies.teach_segmentation)
from studies.teach_segmentation import repetitions as _repetitions  # noqa: E402
from studies.teach_segmentation import rocket_scene, session as _session, v1_scene  # noqa: E402


def test_rocket_repetitions_against_the_listed_ranges():
    """The 12 rocket fist bumps of NuiSI v2 found by the default segmenter, each matched to the
    listed frame range (nuisi.V2_REPETITIONS), boundaries compared in seconds."""
    from interaction_learning.importers.nuisi import V2_REPETITIONS
    t, fi, bodies = rocket_scene(shared_path("mocap", "nuisi", "v2"))
    buf, ns = _session(bodies, t)
    demo, partner, t_ns, seg = _repetitions(buf)
    assert (demo, partner) == ("7", "3")                 # by where they stand
    found = [((t_ns[r.start] - ns[0]) * 1e-9, (t_ns[r.stop - 1] - ns[0]) * 1e-9)
             for r in seg.repetitions_]
    assert len(found) == 12
    err = np.array([[abs(f[0] - t[s]), abs(f[1] - t[e])] for f, (s, e) in zip(found, V2_REPETITIONS)])
    within = int(np.sum(err.max(axis=1) <= 0.3))
    # measured (doc/teach.md): 8 of 12 with both boundaries within 0.3 s, 11 within 0.7 s (the
    # last one's listed end is 1.6 s into the rest after it); the target is 11 of 12 within 0.3 s,
    # out of reach of the annotation for any signal tried (doc/teach.md, `--evidence --grid`)
    assert within >= 8, err.round(2)
    assert np.sum(err.max(axis=1) <= 0.7) >= 11, err.round(2)
    # the same windows from the signal alone (how the study tries other signals)
    from interaction_learning.segmentation import RepetitionSegmenter
    again = RepetitionSegmenter().fit_signal(seg.signal_, 30.0)
    assert [(r.start, r.stop) for r in again.repetitions_] == [(r.start, r.stop) for r in seg.repetitions_]
    assert again.windows_ == seg.windows_


def test_v1_repetitions_plausible():
    """NuiSI v1 (no labels): the hand shakes of handshake2 counted and measured plausibly."""
    t, bodies = v1_scene(shared_path("mocap", "nuisi", "v1"), "handshake2")
    buf, _ = _session(bodies, t)
    *_, seg = _repetitions(buf)
    lengths = np.array([r.length for r in seg.repetitions_])
    # measured: 14 repetitions of 3.5-7.6 s; the importer (importers.detect_active on the
    # hands' height) finds 19: hand shakes with no rest between them stay joined in pairs
    assert 12 <= len(lengths) <= 30, lengths
    assert np.all((lengths >= 2.0 - 1e-9) & (lengths <= 8.0 + 1e-9)), lengths


def test_bad_sessions_say_why():
    from interaction_learning import teaching as tc
    t, fi, bodies = rocket_scene(shared_path("mocap", "nuisi", "v2"))
    one, _ = _session({"7": bodies["7"][:600]}, t[:600])
    with pytest.raises(tc.TeachError, match="no second person: only body 7"):
        tc.choose_demonstrator(one)
    two, ns = _session({b: P[:900] for b, P in bodies.items()}, t[:900])
    gone = tc.SessionBuffer()
    for b in ("3", "7"):
        s = two.stream(b)
        keep = s.stamps_ns < ns[400] if b == "3" else slice(None)
        for st, p in zip(s.stamps_ns[keep], s.positions[keep]):
            gone.add(b, int(st), s.names, p)
    with pytest.raises(tc.TeachError, match="the partner left the session: not tracked from 14.5 s"):
        tc.check_presence({"partner": gone.stream("3"), "demonstrator": gone.stream("7")},
                          gone.span_ns(), 1.0)
    with pytest.raises(tc.TeachError, match="must be 1-64 letters"):
        tc.check_behavior_name("../evil")
    with pytest.raises(tc.TeachError, match="demonstrator body 9 was not tracked"):
        tc.choose_demonstrator(two, body_id="9")


# -- the teach node over real DDS ------------------------------------------------------------
def _handshake_library(root):
    """A library of one taught behaviour (NuiSI v1 handshake2, 8 repetitions) and its model."""
    from interaction_learning import teaching as tc
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.importers import nuisi
    lib = tc.BehaviorLibrary(root / "library")
    trials = nuisi.load_v1_pair(shared_path("mocap", "nuisi", "v1"), "handshake2")[:8]
    for k, tr in enumerate(trials):
        write_trial_bag(os.path.join(lib.path("handshake"), "s0", f"rep_{k:02d}"), tr)
    model = str(root / "start.npz")
    tc.train_and_validate(lib.training_sets(), model, say=lambda *a, **k: None)
    return lib, model


def _skeleton(names, P, stamp_ns, body):
    from geometry_msgs.msg import Point
    from interaction_ros.stamps import ns_to_stamp
    from interaction_msgs.msg import Skeleton3D
    m = Skeleton3D(body_id=body, joint_names=list(names),
                   positions=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in P])
    m.header.stamp = ns_to_stamp(int(stamp_ns), type(m.header.stamp))
    m.header.frame_id = "camera"
    return m


def test_teach_rocket_live_and_swap_under_stream(tmp_path, ros_context):
    """Rocket reps 1-5 streamed as a live two-person sensor into teach (the bodies' topic),
    the session ended: 5 repetitions found, the library retrained (handshake kept) in a
    separate process, cross-validated, swapped into the running interaction_inference while
    the partner keeps streaming through skeleton_ingest: no response lost across the swap
    (every model period answered), and the held-out rocket repetitions replayed afterwards
    are recognised as rocket. The time from the session's end to the swap is printed."""
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger
    from conftest import driver_and_executor, spin_until
    from interaction_ros.topics import HUMAN_SKELETON, RESPONSE, qos
    from interaction_ros.stamps import stamp_to_ns
    from interaction_learning.importers.nuisi import JOINTS
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    from interaction_learning.nodes.teach import TeachNode
    from interaction_msgs.action import TeachBehavior
    from interaction_msgs.msg import InteractionResponse, Skeleton3D
    from interaction_msgs.srv import ForgetBehavior
    lib, model = _handshake_library(tmp_path)
    t, fi, bodies = rocket_scene(shared_path("mocap", "nuisi", "v2"))
    ns = 1_700_000_000 * 10**9 + np.round(t * 1e9).astype(np.int64)
    teach = TeachNode(context=ros_context, parameter_overrides=[
        Parameter("library_dir", value=str(lib.root)), Parameter("model_dir", value=str(tmp_path / "models")),
        Parameter("input_topic", value="tracker/bodies"), Parameter("summary_period", value=0.5)])
    ingest = SkeletonIngestNode(context=ros_context, parameter_overrides=[
        Parameter("model", value=model), Parameter("input_type", value="skeleton3d")])
    inference = InteractionInferenceNode(context=ros_context, parameter_overrides=[
        Parameter("model", value=model)])
    responses, summaries, feedback = [], [], []
    with driver_and_executor(ros_context, teach, ingest, inference) as (driver, ex):
        bodies_pub = driver.create_publisher(Skeleton3D, "tracker/bodies", qos("sensor_data"))
        partner_pub = driver.create_publisher(Skeleton3D, HUMAN_SKELETON, qos("reliable", 100))
        driver.create_subscription(InteractionResponse, RESPONSE, responses.append,
                                   qos("reliable", 1000))
        from std_msgs.msg import String
        driver.create_subscription(String, "teach/summary", lambda m: summaries.append(json.loads(m.data)),
                                   qos("reliable", 100))
        client = ActionClient(driver, TeachBehavior, "teach/teach")
        end = driver.create_client(Trigger, "teach/end_session")
        assert client.wait_for_server(timeout_sec=5.0) and spin_until(
            ex, lambda: bodies_pub.get_subscription_count() > 0 and partner_pub.get_subscription_count() > 0, 5.0)
        goal = client.send_goal_async(TeachBehavior.Goal(behavior="rocket"),
                                      feedback_callback=lambda f: feedback.append(f.feedback))
        assert spin_until(ex, goal.done, 5.0) and goal.result().accepted
        stop = 1140                                        # the end of repetition 5 (frame index)
        for k in range(stop):                              # 3x real time, the recorded stamps
            for b, P in bodies.items():
                bodies_pub.publish(_skeleton(JOINTS, P[k], ns[k], b))
            spin_until(ex, lambda: teach.received >= 2 * (k + 1), 0.5, step=0.005)
        spin_until(ex, lambda: False, 0.6)
        fut = end.call_async(Trigger.Request())
        assert spin_until(ex, fut.done, 5.0) and fut.result().success
        t_end = time.monotonic()
        result = goal.result().get_result_async()
        # the partner keeps streaming (repetitions 6-8, held out) through the swap
        k, n0 = stop, len(responses)
        while not result.done() and k < 2300:
            partner_pub.publish(_skeleton(JOINTS, bodies["3"][k], ns[k], "3"))
            spin_until(ex, lambda: False, 0.033)
            k += 1
        assert spin_until(ex, result.done, 120.0)
        seconds = time.monotonic() - t_end
        res = result.result().result
        assert res.success, res.message
        print(f"\nteach: {res.message} ({seconds:.1f} s from the end of the session)")
        assert res.repetitions >= 4 and sorted(res.behaviors) == ["handshake", "rocket"]
        assert seconds <= 60.0
        # replay held-out repetitions 7-8 on the new model
        k_swap, n_swap = k, len(responses)
        for k in range(k_swap, min(k_swap + 200, 2300)):
            partner_pub.publish(_skeleton(JOINTS, bodies["3"][k], ns[k], "3"))
            spin_until(ex, lambda: False, 0.01)
        spin_until(ex, lambda: False, 0.5)
        # forgetting a behaviour: retrained without it and swapped the same way
        forget = driver.create_client(ForgetBehavior, "teach/forget")
        fut = forget.call_async(ForgetBehavior.Request(behavior="handshake"))
        assert spin_until(ex, fut.done, 60.0) and fut.result().success, fut.result().message
        assert list(fut.result().behaviors) == ["rocket"] == inference.engine.behaviors
    stamps = np.array([stamp_to_ns(r.header.stamp) for r in responses[n0:]])
    gaps = np.diff(stamps) * 1e-9
    assert len(stamps) > 50 and gaps.max() <= 0.1 + 1e-6, gaps.max()     # one model period
    after = [r.behavior for r in responses[n_swap:]]
    print(f"teach: {len(stamps)} responses across the swap, largest stamp gap {gaps.max():.3f} s; "
          f"after it {after.count('rocket')} of {len(after)} answered as rocket")
    assert len(after) > 30 and after.count("rocket") / len(after) >= 0.5, after
    phases = {f.phase for f in feedback}
    assert {"recording", "segmenting", "training", "swapping"} <= phases
    found = [s for s in summaries if s.get("event") == "segmented"]
    assert found and found[0]["repetitions"] == res.repetitions
    assert lib.behaviors() == ["rocket"]


def test_teach_failures_keep_the_running_model(tmp_path, ros_context):
    """Over DDS: a name that exists (refused, replace: true to replace it), one person only,
    the partner leaving mid-session, too few repetitions, a training process that crashes (killed mid-training): each answer says why,
    interaction_inference keeps its model, the library is unchanged and no model file is left;
    forgetting the only behaviour is refused (the library would be empty); forgetting an
    unknown one is refused by name."""
    import signal
    from rclpy.action import ActionClient
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger
    from conftest import driver_and_executor, spin_until
    from interaction_ros.topics import qos
    from interaction_learning.importers.nuisi import JOINTS
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_learning.nodes.teach import TeachNode
    from interaction_msgs.action import TeachBehavior
    from interaction_msgs.msg import Skeleton3D
    from interaction_msgs.srv import ForgetBehavior
    lib, model = _handshake_library(tmp_path)
    t, fi, bodies = rocket_scene(shared_path("mocap", "nuisi", "v2"))
    ns = 1_700_000_000 * 10**9 + np.round(t * 1e9).astype(np.int64)
    models = tmp_path / "models"
    teach = TeachNode(context=ros_context, parameter_overrides=[
        Parameter("library_dir", value=str(lib.root)), Parameter("model_dir", value=str(models)),
        Parameter("input_topic", value="tracker/bodies"), Parameter("summary_period", value=0.5)])
    inference = InteractionInferenceNode(context=ros_context, parameter_overrides=[
        Parameter("model", value=model)])
    with driver_and_executor(ros_context, teach, inference) as (driver, ex):
        pub = driver.create_publisher(Skeleton3D, "tracker/bodies", qos("sensor_data"))
        client = ActionClient(driver, TeachBehavior, "teach/teach")
        end = driver.create_client(Trigger, "teach/end_session")
        forget = driver.create_client(ForgetBehavior, "teach/forget")
        assert client.wait_for_server(timeout_sec=5.0)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 5.0)

        def session(goal, frames, during=None):
            g = client.send_goal_async(goal)
            assert spin_until(ex, g.done, 5.0)
            if not g.result().accepted:
                return None
            for k in range(frames):
                for b, P in bodies.items():
                    pub.publish(_skeleton(JOINTS, P[k], ns[k], b))
                spin_until(ex, lambda: teach.received >= len(bodies) * (k + 1) + session.base, 0.5,
                           step=0.005)
            session.base += len(bodies) * frames
            fut = end.call_async(Trigger.Request())
            assert spin_until(ex, fut.done, 5.0)
            res = g.result().get_result_async()
            if during is not None:
                assert spin_until(ex, lambda: res.done() or during(), 60.0)
            assert spin_until(ex, res.done, 60.0)
            return res.result().result
        session.base = teach.received
        r = session(TeachBehavior.Goal(behavior="handshake"), 300)
        assert not r.success and "behaviour 'handshake' exists; send replace: true" in r.message
        full = bodies
        bodies = {"7": full["7"]}                           # one person only
        r = session(TeachBehavior.Goal(behavior="rocket"), 300)
        assert not r.success and "no second person: only body 7 was tracked" in r.message, r.message
        bodies = full
        g = client.send_goal_async(TeachBehavior.Goal(behavior="rocket"))   # the partner leaves
        assert spin_until(ex, g.done, 5.0) and g.result().accepted
        for k in range(900):
            for b, P in (full.items() if k < 600 else [("7", full["7"])]):
                pub.publish(_skeleton(JOINTS, P[k], ns[k], b))
            spin_until(ex, lambda: teach.received >= session.base + 2 * min(k + 1, 600)
                       + max(k + 1 - 600, 0), 0.5, step=0.005)
        session.base = teach.received
        fut = end.call_async(Trigger.Request())
        assert spin_until(ex, fut.done, 5.0)
        res = g.result().get_result_async()
        assert spin_until(ex, res.done, 30.0)
        r = res.result().result
        assert not r.success and "the partner left the session: not tracked from 21.2 s (for 10.0 s" in r.message, r.message
        r = session(TeachBehavior.Goal(behavior="rocket", min_repetitions=4), 600)
        assert not r.success and "fewer than the minimum 4" in r.message, r.message

        def crash():
            if teach.training_pid:
                os.kill(teach.training_pid, signal.SIGKILL)
                return True
            return False
        r = session(TeachBehavior.Goal(behavior="rocket"), 1140, during=crash)
        assert not r.success and "the training process failed (exit code -9" in r.message, r.message
        for name, words in (("nothing", "no taught behaviour 'nothing'"),
                            ("handshake", "no behaviour left to train on")):
            fut = forget.call_async(ForgetBehavior.Request(behavior=name))
            assert spin_until(ex, fut.done, 60.0)
            assert not fut.result().success and words in fut.result().message, fut.result().message
        assert inference.engine.path == model and inference.engine.behaviors == ["handshake"]
    assert lib.behaviors() == ["handshake"]
    assert not models.exists() or not [f for f in os.listdir(models) if f.endswith(".npz")]


def test_training_process_on_a_full_disk_writes_nothing(tmp_path):
    """The training process (python -m interaction_learning.teaching) with a file-size limit
    standing in for a full disk: it answers why in its RESULT line, and neither the model nor
    a temporary file is left behind."""
    import subprocess
    import sys
    lib, model = _handshake_library(tmp_path)
    out = tmp_path / "full" / "model.npz"
    out.parent.mkdir()
    code = ("import resource, runpy, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
            "sys.argv = sys.argv[1:]\n"
            "runpy.run_module('interaction_learning.teaching', run_name='__main__')")
    p = subprocess.run([sys.executable, "-c", code, "teaching", "--out", str(out),
                        f"--set=handshake={lib.path('handshake')}"], capture_output=True,
                       text=True, timeout=120)
    result = [json.loads(line[7:]) for line in p.stdout.splitlines() if line.startswith("RESULT ")]
    assert p.returncode == 2 and result and not result[0]["success"], (p.stdout, p.stderr)
    assert "no model written" in result[0]["message"] and "File too large" in result[0]["message"]
    assert os.listdir(out.parent) == []


def test_teach_azure_kinect_markers_and_a_v1_session(tmp_path, ros_context):
    """Two more live inputs through the teach path over DDS: the Rocket pair as Azure Kinect
    body-tracking markers (k4abt ids, NuiSI's joints under their k4abt names): two repetitions
    found, refused because the library holds another joint set; a NuiSI v1 session
    (wave1, two irregular streams resampled at 15 Hz, no labels) as Skeleton3D: counts and
    lengths plausible, learned next to handshake, then replaced by a shorter session."""
    from geometry_msgs.msg import Point, Pose
    from rclpy.action import ActionClient
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger
    from visualization_msgs.msg import Marker, MarkerArray
    from conftest import driver_and_executor, spin_until
    from interaction_ros.topics import qos
    from interaction_ros.stamps import ns_to_stamp
    from interaction_learning import skeleton as sk
    from interaction_learning.importers.nuisi import JOINTS
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_learning.nodes.teach import TeachNode
    from interaction_msgs.action import TeachBehavior
    from interaction_msgs.msg import Skeleton3D
    lib, model = _handshake_library(tmp_path)
    t, fi, rocket = rocket_scene(shared_path("mocap", "nuisi", "v2"))
    tv, v1 = v1_scene(shared_path("mocap", "nuisi", "v1"), "wave1")
    k4 = [sk.K4ABT_JOINTS.index(sk.NUISI_TO_K4ABT[j]) for j in JOINTS]
    common = [Parameter("library_dir", value=str(lib.root)), Parameter("summary_period", value=0.5),
              Parameter("model_dir", value=str(tmp_path / "models"))]
    kinect = TeachNode(context=ros_context, namespace="/k", parameter_overrides=common + [
        Parameter("input_type", value="azure_kinect"),
        Parameter("inference_node", value="/interaction_inference")])
    skel = TeachNode(context=ros_context, parameter_overrides=common + [
        Parameter("input_topic", value="tracker/bodies")])
    inference = InteractionInferenceNode(context=ros_context, parameter_overrides=[
        Parameter("model", value=model)])
    ns0 = 1_700_000_000 * 10**9
    with driver_and_executor(ros_context, kinect, skel, inference) as (driver, ex):
        markers = driver.create_publisher(MarkerArray, "/k/body_tracking_data", qos("sensor_data"))
        bodies = driver.create_publisher(Skeleton3D, "tracker/bodies", qos("sensor_data"))
        assert spin_until(ex, lambda: markers.get_subscription_count() and bodies.get_subscription_count(), 5.0)

        def run(ns, publish, frames, node, goal):
            client = ActionClient(driver, TeachBehavior, f"{ns}teach/teach")
            end = driver.create_client(Trigger, f"{ns}teach/end_session")
            assert client.wait_for_server(timeout_sec=5.0)
            g = client.send_goal_async(goal)
            assert spin_until(ex, g.done, 5.0) and g.result().accepted
            base = node.received
            for k in range(frames):
                n = publish(k)
                spin_until(ex, lambda: node.received >= base + n * (k + 1), 0.5, step=0.005)
            fut = end.call_async(Trigger.Request())
            assert spin_until(ex, fut.done, 5.0) and fut.result().success
            res = g.result().get_result_async()
            assert spin_until(ex, res.done, 60.0)
            return res.result().result

        def marker_frame(k):
            msg = MarkerArray()
            for body, P in (("7", rocket["7"]), ("3", rocket["3"])):
                for j, (x, y, z) in zip(k4, P[k]):
                    m = Marker(id=int(body) * 100 + j, action=Marker.ADD)
                    m.header.stamp = ns_to_stamp(ns0 + int(round(t[k] * 1e9)), type(m.header.stamp))
                    m.header.frame_id = "depth_camera_link"
                    m.pose = Pose()
                    m.pose.position = Point(x=float(x), y=float(y), z=float(z))
                    msg.markers.append(m)
            markers.publish(msg)
            return 1
        r = run("/k/", marker_frame, 560, kinect, TeachBehavior.Goal(behavior="rocket", min_repetitions=2))
        # both repetitions found from the markers; the library's handshake has NuiSI's joint
        # names, these the k4abt ones: one model needs one joint set, so nothing changes
        assert r.repetitions == 2 and np.all((np.array(r.lengths) > 5.0) & (np.array(r.lengths) < 8.0))
        assert not r.success and "joint names differ" in r.message, r.message
        assert inference.engine.path == model and lib.behaviors() == ["handshake"]

        def v1_frame(k):
            for b, P in v1.items():
                bodies.publish(_skeleton(JOINTS, P[k], ns0 + int(round(tv[k] * 1e9)), b))
            return 2
        r = run("", v1_frame, len(tv), skel, TeachBehavior.Goal(behavior="wave"))
        assert r.success, r.message
        lengths = np.array(r.lengths)
        # the importer finds 27 waves in wave1 (on the hands' height); measured here 18
        assert 12 <= r.repetitions <= 35 and np.all((lengths >= 1.5) & (lengths <= 8.0)), lengths
        assert sorted(r.behaviors) == ["handshake", "wave"] == sorted(inference.engine.behaviors)
        first = inference.engine.path
        r = run("", v1_frame, len(tv) // 2, skel, TeachBehavior.Goal(behavior="wave", replace=True))
        assert r.success and r.repetitions < 18, r.message      # replaced by the shorter session
        assert inference.engine.path != first and sorted(inference.engine.behaviors) == ["handshake", "wave"]
    assert lib.behaviors() == ["handshake", "wave"]
    assert len(os.listdir(lib.path("wave"))) == 1              # one session: the new one


def test_session_stream_holds_joints_like_the_live_hold():
    """SessionBuffer.stream (vectorised over the session) gives the frames and held positions
    body_tracking.JointHold gives frame by frame: low-confidence and NaN joints held, frames
    with under half the joints confident left out, nothing before the first complete frame."""
    from interaction_learning import teaching as tc
    from interaction_learning.body_tracking import JointHold
    from interaction_learning.ingest import FrameRejected
    rng = np.random.default_rng(3)
    T, J = 200, 10
    P = rng.normal(size=(T, J, 3))
    C = (rng.random((T, J)) > 0.3).astype(float)
    P[rng.random((T, J)) < 0.05] = np.nan
    C[:4] = 0.0
    C[4] = 1.0
    C[50:53, :7] = 0.0                                  # three frames mostly untracked
    names = [f"j{k}" for k in range(J)]
    buf = tc.SessionBuffer()
    for k in range(T):
        buf.add("1", 10**9 + k * 10**8, names, P[k], C[k])
    s = buf.stream("1")
    hold, want, stamps = JointHold(0.5, names), [], []
    for k in range(T):
        try:
            want.append(hold.update(P[k], C[k])[0])
            stamps.append(10**9 + k * 10**8)
        except FrameRejected:
            pass
    np.testing.assert_array_equal(s.stamps_ns, stamps)
    np.testing.assert_array_equal(s.positions, np.stack(want))


def test_ros2_service_call_drives_a_session(tmp_path, ros2_env):
    """The installed teach node driven with the real `ros2 service call` (skips without the
    ros2 tools): ~/start answers that it records, a second ~/start is refused while it runs,
    ~/end_session ends it (nobody tracked: nothing changed), ~/forget of an unknown name says so."""
    from ros_helpers import Proc
    env = ros2_env
    proc = Proc("teach", "--ros-args", "-p", f"library_dir:={tmp_path / 'lib'}",
                "-p", f"model_dir:={tmp_path / 'models'}", "-r", "__ns:=/teach_cli", env=env)
    try:
        calls = (("/teach_cli/teach/start", "interaction_msgs/srv/StartTeaching", "{behavior: wave}",
                  "recording 'wave'"),
                 ("/teach_cli/teach/start", "interaction_msgs/srv/StartTeaching", "{behavior: wave}",
                  "a session or a forget request is running"),
                 ("/teach_cli/teach/end_session", "std_srvs/srv/Trigger", "{}", "session ended"),
                 ("/teach_cli/teach/forget", "interaction_msgs/srv/ForgetBehavior",
                  "{behavior: nothing}", "no taught behaviour 'nothing'"))
        for service, kind, request, words in calls:
            for _ in range(10):
                code, out = ros2(env, "service", "call", service, kind, request)
                busy = "response" in out and "request is running" in out[out.index("response"):]
                if "response" in out and (not busy or service.endswith("start")):
                    break
                time.sleep(0.5)        # the ended session is still being segmented
            assert code == 0 and words in out, out
    finally:
        log = proc.stop()
    assert "nothing changed: nobody was tracked during the session" in log, log
