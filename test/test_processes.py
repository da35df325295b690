"""Real processes: every node and tool stops within 0.5 s of SIGINT / SIGTERM with exit code 0
and no traceback, even when started with those signals ignored; bag_replay --loop keeps time running forward; bag_record and the bag writer
record the offered QoS."""
import os
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml
from rclpy.qos import qos_profile_sensor_data

from conftest import INSTALL, MARTIAL_ARTS, REPO, driver_and_executor, sample_model_files, spin_until
from interaction_learning import skeleton as sk
from ros_helpers import bag_messages, started_with

BAG = MARTIAL_ARTS / "kick_left_low_03"
STOP_BUDGET_S = 0.5


def exe(pkg, name):
    return str(INSTALL / pkg / "lib" / pkg / name)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    path = sample_model_files(tmp_path_factory.mktemp("model"), ("punch_right_high", "kick_left_low"), 1,
                              pm_im=dict(n_states=6))["pm_im"]
    assert oct(path.stat().st_mode & 0o777) == oct(0o666 & ~_umask())     # 0644, not mkstemp's 0600
    return path


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


def _start(cmd, env):
    """``cmd`` in its own session, started with SIGINT and SIGTERM *ignored* (as a background job
    of a script starts it): the stop tests pass only if each node and tool installs the handlers
    it relies on, and never depend on the dispositions this test run inherited."""
    return subprocess.Popen(started_with(cmd), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def _wait_for_nodes(names, timeout=60.0, subscribed=None):
    """True once every node of ``names`` is in the graph and, for ``subscribed``
    ({node: topics}), each of those nodes subscribes to all its topics."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)

    def subscriptions(node, name):
        from rclpy.node import NodeNameNonExistentError
        try:
            return {t for t, _ in node.get_subscriber_names_and_types_by_node(name, "/")}
        except NodeNameNonExistentError:       # not discovered yet
            return set()
    try:
        with driver_and_executor(ctx, name="process_probe") as (node, ex):
            return spin_until(ex, lambda: set(names) <= set(node.get_node_names()) and all(
                set(topics) <= subscriptions(node, n) for n, topics in (subscribed or {}).items()),
                timeout, step=0.1)
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_every_node_and_tool_stops_fast_and_clean(sig, model, installed_env, tmp_path):
    env = dict(installed_env, PYTHONUNBUFFERED="1")
    procs = {
        "skeleton_ingest": [exe("interaction_learning", "skeleton_ingest")],
        "interaction_inference": [exe("interaction_learning", "interaction_inference"), "--ros-args",
                                  "-p", f"model:={model}"],
        "interaction_markers": [exe("interaction_learning", "interaction_markers")],
        "retarget": [exe("nao_retarget", "retarget")],
        "nao_sim": [exe("nao_sim_bridge", "nao_sim"), "--ros-args", "-p", "floating:=false"],
        "bag_replay": [exe("interaction_learning", "bag_replay"), str(BAG), "--loop", "--clock",
                       "--topics", "/human/joint_states"],
        "bag_record": [exe("interaction_learning", "bag_record"), "/human/joint_states",
                       "/interaction/observed", "--out", str(tmp_path / "rec")],
    }
    running = {k: _start(cmd, env) for k, cmd in procs.items()}
    try:
        # bag_record subscribes once it has discovered a publisher of each topic (on a busy
        # machine that can take seconds after the nodes appear): wait for it, then record.
        assert _wait_for_nodes(procs, subscribed={"bag_record": ["/human/joint_states", "/interaction/observed"]}), \
            {k: p.poll() for k, p in running.items()}
        time.sleep(2.0)                       # data flowing through the graph, the recorder writing
        times = {}
        for name, p in running.items():
            assert p.poll() is None, f"{name} exited early: {p.stdout.read()[-2000:]}"
            t0 = time.monotonic()
            os.killpg(p.pid, sig)
            p.wait(timeout=10)
            times[name] = time.monotonic() - t0
        outputs = {k: p.stdout.read() for k, p in running.items()}
    finally:
        for p in running.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    for name, p in running.items():
        assert p.returncode == 0, f"{name}: exit code {p.returncode}\n{outputs[name][-2000:]}"
        assert "Traceback" not in outputs[name], f"{name}:\n{outputs[name][-3000:]}"
        assert "context is not valid" not in outputs[name] and "context is invalid" not in outputs[name]
    slow = {k: round(v, 3) for k, v in times.items() if v > STOP_BUDGET_S}
    assert not slow, f"slower than {STOP_BUDGET_S} s to stop (machine under load?): {slow}; all {times}"
    meta = yaml.safe_load((tmp_path / "rec" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts.get("/human/joint_states", 0) > 0, (counts, outputs["bag_record"][-3000:])     # the bag was closed properly


def test_bag_replay_loop_keeps_time_running_forward(installed_env, ros_context):
    """Two loops of a bag: header stamps and /clock keep increasing across the loop start, by
    about one frame period, so the ingest sees one continuous stream (no stamp rejections, no
    tracking loss)."""
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    from interaction_msgs.msg import AgentPosture
    n_bag = len(bag_messages(BAG))
    ingest = SkeletonIngestNode(context=ros_context)
    with driver_and_executor(ros_context, ingest, name="loop_probe") as (node, ex):
        frames, clocks, postures = [], [], []
        node.create_subscription(JointState, "/human/joint_states", frames.append, 500)   # reliable: no loss
        node.create_subscription(Clock, "/clock", clocks.append, 100)
        node.create_subscription(AgentPosture, "/interaction/observed", postures.append, 100)
        p = _start([exe("interaction_learning", "bag_replay"), str(BAG), "--loop", "--clock", "--rate", "2",
                    "--topics", "/human/joint_states", "--wait-for-subscribers", "20",
                    "--reliability", "reliable"], installed_env)   # the bag offers sensor data (best effort)
        try:
            assert spin_until(ex, lambda: len(frames) > n_bag + 15, 30.0), (len(frames), n_bag)
        finally:
            os.killpg(p.pid, signal.SIGINT)
            out = p.communicate(timeout=10)[0]
    assert p.returncode == 0 and "Traceback" not in out, out
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in frames])
    steps = np.diff(stamps)
    assert np.all(steps > 0), "stamps ran backwards at a loop start"
    period = np.median(steps)
    assert steps.max() < 1.5 * period, f"a gap of {steps.max() / 1e9:.3f} s at the loop start"
    clock = np.array([c.clock.sec * 10**9 + c.clock.nanosec for c in clocks])
    assert np.all(np.diff(clock) >= 0) and len(clock) > 10
    assert sum(ingest.dropped.values()) == 0, dict(ingest.dropped)
    assert not [q for q in postures if q.tracking_state == AgentPosture.TRACKING_NOT_TRACKED]


def test_bag_record_stores_offered_qos(installed_env, ros_context, tmp_path):
    """A sensor-data JointState publisher: the recorder subscribes best effort (else it would
    get nothing) and metadata.yaml says BEST_EFFORT, so a replay offers it again."""
    from sensor_msgs.msg import JointState
    with driver_and_executor(ros_context, name="qos_probe") as (node, ex):
        pub = node.create_publisher(JointState, "/qos_probe/joint_states", qos_profile_sensor_data)
        out = tmp_path / "rec"
        p = _start([exe("interaction_learning", "bag_record"), "/qos_probe/joint_states", "--out", str(out)],
                   installed_env)
        try:
            assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 30.0)
            for k in range(20):
                pub.publish(JointState(name=["a"], position=[float(k)]))
                spin_until(ex, lambda: False, 0.02)
        finally:
            os.killpg(p.pid, signal.SIGTERM)
            log = p.communicate(timeout=10)[0]
    assert p.returncode == 0, log
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (topic,) = meta["topics_with_message_count"]
    assert topic["message_count"] > 0
    qos = topic["topic_metadata"]["offered_qos_profiles"]
    text = qos if isinstance(qos, str) else yaml.safe_dump(qos)
    assert "best_effort" in text.lower() or "reliability: 2" in text.lower(), text


def _mcap_qos(bag, topic):
    """The offered_qos_profiles text of ``topic``'s channel in the bag's MCAP file."""
    from mcap.reader import make_reader
    (path,) = list(bag.glob("*.mcap"))
    with open(path, "rb") as f:
        channels = [c for c in make_reader(f).get_summary().channels.values() if c.topic == topic]
    assert len(channels) == 1, channels
    return channels[0].metadata.get("offered_qos_profiles", "")


@pytest.mark.slow
def test_bag_record_keeps_discovering(installed_env, ros_context, tmp_path):
    """As `ros2 bag record`: a topic of the list, and with --all any topic, whose publisher
    appears only after bag_record started is recorded from then on, with the QoS offered
    (best effort here, so a reliable guess would have received nothing), in metadata.yaml and
    the MCAP channel."""
    from sensor_msgs.msg import JointState
    topic = "/late_probe/joint_states"
    listed, every = tmp_path / "listed", tmp_path / "all"
    procs = [_start([exe("interaction_learning", "bag_record"), topic, "--out", str(listed),
                     "--discovery-timeout", "0.5"], installed_env),
             _start([exe("interaction_learning", "bag_record"), "--all", "--out", str(every)], installed_env)]
    try:
        assert _wait_for_nodes(["bag_record"]), [p.poll() for p in procs]
        time.sleep(1.0)                  # past the discovery timeout: the topic is new to both
        assert all(p.poll() is None for p in procs)
        with driver_and_executor(ros_context, name="late_probe") as (node, ex):
            pub = node.create_publisher(JointState, topic, qos_profile_sensor_data)
            assert spin_until(ex, lambda: pub.get_subscription_count() >= 2, 30.0), pub.get_subscription_count()
            spin_until(ex, lambda: False, 0.3)
            for k in range(20):
                pub.publish(JointState(name=["a"], position=[float(k)]))
                spin_until(ex, lambda: False, 0.02)
            spin_until(ex, lambda: False, 0.3)
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGINT)
        logs = [p.communicate(timeout=10)[0] for p in procs]
    assert "appeared within 0.5 s; recording them if they appear" in logs[0], logs[0]
    for p, bag, log in zip(procs, (listed, every), logs):
        assert p.returncode == 0, log
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        (entry,) = [t for t in meta["topics_with_message_count"] if t["topic_metadata"]["name"] == topic]
        assert entry["message_count"] >= 15, (bag, entry, log)
        positions = [m.position[0] for _, m in bag_messages(bag, topic)]
        assert positions == sorted(positions) and positions[-1] == 19.0, positions
        qos = entry["topic_metadata"]["offered_qos_profiles"]
        text = qos if isinstance(qos, str) else yaml.safe_dump(qos)
        mcap = _mcap_qos(bag, topic)
        for t in (text, mcap):
            assert "best_effort" in t.lower() or "reliability: 2" in t.lower(), t


def test_written_bags_offer_sensor_data_qos(tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.interfaces import QosReliability
    from interaction_learning.bagio import write_demonstration_bag
    a = np.zeros((5, len(sk.ANGLE_NAMES)))
    bag = write_demonstration_bag(tmp_path / "demo", "wave", 10.0, a, a)
    with Reader(bag) as r:
        rel = {c.topic: [q.reliability for q in c.ext.offered_qos_profiles] for c in r.connections}
    assert rel["/human/joint_states"] == [QosReliability.BEST_EFFORT]
    assert rel["/demonstrator/joint_states"] == [QosReliability.BEST_EFFORT]


def test_committed_sample_bags_offer_sensor_data_qos():
    """Every sample bag under bags/ records sensor-data QoS for its skeleton streams (so
    `ros2 bag play` and bag_replay offer them best effort, as a tracker's driver does)."""
    from rosbags.rosbag2 import Reader
    from rosbags.interfaces import QosReliability
    bags = sorted(p.parent for p in (REPO / "bags").glob("*/*/metadata.yaml"))
    assert len(bags) >= 80
    wrong = []
    for bag in bags:
        with Reader(bag) as r:
            for c in r.connections:
                if c.msgtype == "sensor_msgs/msg/JointState":
                    rel = [q.reliability for q in c.ext.offered_qos_profiles]
                    if rel != [QosReliability.BEST_EFFORT]:
                        wrong.append((bag.name, c.topic, rel))
    assert not wrong, wrong[:5]


def test_bag_replay_reliability_override():
    """--reliability reliable|best_effort overrides a volatile topic's recorded reliability;
    latched topics stay reliable transient local."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from rosbags.rosbag2 import Reader
    from interaction_learning.nodes.bag_replay import _qos_from_offered
    with Reader(BAG) as r:
        conns = {c.topic: c for c in r.connections}
    js = conns["/human/joint_states"]
    latched = [c for c in conns.values() if c.ext.offered_qos_profiles
               and "TRANSIENT_LOCAL" in str(c.ext.offered_qos_profiles[0].durability).upper()]
    assert latched, "the sample bag has no latched topic"
    assert _qos_from_offered(js).reliability == ReliabilityPolicy.BEST_EFFORT
    assert _qos_from_offered(js, "reliable").reliability == ReliabilityPolicy.RELIABLE
    assert _qos_from_offered(js, "best_effort").reliability == ReliabilityPolicy.BEST_EFFORT
    for how in ("recorded", "reliable", "best_effort"):
        q = _qos_from_offered(latched[0], how)
        assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL and q.reliability == ReliabilityPolicy.RELIABLE
