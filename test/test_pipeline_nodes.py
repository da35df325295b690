"""The online pipeline as ROS 2 nodes: in-process graph, fault cases, separate processes."""
import contextlib
import copy
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data

from conftest import MARTIAL_ARTS, driver_and_executor, sample_model_files, spin_until
from interaction_learning.bagio import read_demonstration_bag
from interaction_learning import skeleton as sk
from interaction_msgs.msg import AgentPosture, BehaviorLikelihoods, InteractionResponse
from interaction_msgs.srv import LoadModel
from ros_helpers import Proc, bag_messages
from sensor_msgs.msg import JointState

BEHAVIORS = ["punch_right_high", "punch_left_low", "kick_left_low", "hook_right"]
HELD_OUT = MARTIAL_ARTS / "kick_left_low_03"


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    paths = sample_model_files(tmp_path_factory.mktemp("models"), BEHAVIORS, 3,
                               pm_im=dict(n_states=15), ppca_im=dict(tau=10, n_components=7))
    # PM-IM with its states as stages in time order (banded transitions): the same engine
    paths["pm_im left_right"] = sample_model_files(
        tmp_path_factory.mktemp("models_lr"), BEHAVIORS, 3,
        pm_im=dict(n_states=15, init="time", topology="left_right"))["pm_im"]
    return paths


class Graph:
    """skeleton_ingest + interaction_inference + a test node, one executor, private context."""

    def __init__(self, ctx, model, ingest_params=(), inference_params=()):
        from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
        from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
        self.ingest = SkeletonIngestNode(context=ctx, parameter_overrides=list(ingest_params))
        self.inference = InteractionInferenceNode(
            context=ctx, parameter_overrides=[Parameter("model", value=str(model)), *inference_params])
        self._nodes = contextlib.ExitStack()
        self.node, self.executor = self._nodes.enter_context(
            driver_and_executor(ctx, self.ingest, self.inference, name="test_driver"))
        self.observed, self.responses, self.behaviors = [], [], []
        self.node.create_subscription(AgentPosture, "/interaction/observed", self.observed.append, 100)
        self.node.create_subscription(InteractionResponse, "/interaction/response", self.responses.append, 100)
        self.node.create_subscription(BehaviorLikelihoods, "/interaction/behaviors", self.behaviors.append, 100)
        self.pub = self.node.create_publisher(JointState, "/human/joint_states", qos_profile_sensor_data)
        assert spin_until(self.executor, lambda: self.pub.get_subscription_count() > 0
                          and self.inference.pub_response.get_subscription_count() > 0, 5.0)

    def feed(self, msgs):
        for m in msgs:
            n = self.ingest.received
            self.pub.publish(m)
            spin_until(self.executor, lambda: self.ingest.received > n, 1.0, step=0.001)
            for _ in range(3):
                self.executor.spin_once(timeout_sec=0.0)

    def settle(self, predicate, timeout=5.0):
        return spin_until(self.executor, predicate, timeout)

    def close(self):
        self._nodes.close()


def _ground_truth():
    """The bag's info and the demonstrator's recorded canonical angles by stamp (ns),
    continuous over the stream with the fixed branch, as the ingestion makes them."""
    d = read_demonstration_bag(HELD_OUT)
    return d, dict(zip(d.demonstrator_stamps_ns.tolist(), d.demonstrator))


def _during_attack(behaviors):
    """Selected behaviours once the attack is under way (0.6 .. 1.3 s after its onset)."""
    d = read_demonstration_bag(HELD_OUT)
    t0, onset = d.opponent_times[0], d.info["attack_onset"]
    return [b.selected_behavior for b in behaviors
            if onset + 0.6 < b.header.stamp.sec + 1e-9 * b.header.stamp.nanosec - t0 < onset + 1.3]


@pytest.mark.parametrize("algo", ["pm_im", "ppca_im", "pm_im left_right"])
def test_in_process_graph_answers_every_frame(ros_context, models, algo):
    g = Graph(ros_context, models[algo])
    try:
        msgs = [m for _, m in bag_messages(HELD_OUT)]
        g.feed(msgs)
        expected = len(msgs[::3])      # every frame answered, from the first
        assert g.settle(lambda: len(g.responses) >= expected)
        assert len(g.observed) == len(msgs[::3])
        assert len(g.responses) == expected == len(g.behaviors)
        # Stamps: each response answers an observation, in order.
        obs_stamps = [(o.header.stamp.sec, o.header.stamp.nanosec) for o in g.observed]
        assert [(r.header.stamp.sec, r.header.stamp.nanosec) for r in g.responses] == obs_stamps
        d, truth = _ground_truth()
        during = _during_attack(g.behaviors)
        assert len(during) >= 5 and all(s == "kick_left_low" for s in during), during
        # Response error against the demonstrator's recorded angles: below 0.06 rad RMS.
        err = [np.asarray(r.positions) - truth[r.header.stamp.sec * 10 ** 9 + r.header.stamp.nanosec]
               for r in g.responses]
        rmse = float(np.sqrt(np.mean(np.square(err))))
        assert rmse < 0.06, rmse
        r = g.responses[-1]
        assert r.algorithm == algo.split()[0] and list(r.joint_names) == list(sk.ANGLE_NAMES)
        assert len(r.variances) == 54 and min(r.variances) >= 0
        assert g.behaviors[-1].behaviors == BEHAVIORS and len(g.behaviors[-1].log_likelihoods) == 4
    finally:
        g.close()


def test_bad_frames_dropped_and_counted_good_frames_flow(ros_context, models):
    g = Graph(ros_context, models["pm_im"])
    try:
        msgs = [m for _, m in bag_messages(HELD_OUT)][:30]
        def bad(kind, m):
            b = JointState(header=copy.deepcopy(m.header), name=list(m.name), position=list(m.position))
            if kind == "length_mismatch":
                b.position = b.position[:-1]
            elif kind == "non_finite":
                b.position[5] = float("nan")
            elif kind == "joints":
                b.name[0] = "NoSuchJoint.z"
            elif kind == "stamp_order":
                b.header.stamp.sec -= 1
            elif kind == "stamp_future":
                b.header.stamp.sec += 10 ** 8
            elif kind == "size":
                b.name = b.name * 40
                b.position = b.position * 40
            return b
        kinds = ["length_mismatch", "non_finite", "joints", "stamp_order", "stamp_future", "size"]
        stream = []
        for i, m in enumerate(msgs):
            stream.append(m)
            if i % 5 == 2:
                stream.append(bad(kinds[(i // 5) % len(kinds)], m))
        g.feed(stream)
        assert g.settle(lambda: len(g.responses) >= 10)
        assert dict(g.ingest.dropped) == {k: 1 for k in kinds}
        assert len(g.observed) == 10 and len(g.responses) == 10
        assert all(np.all(np.isfinite(o.angles)) for o in g.observed)
    finally:
        g.close()


def test_tracking_loss_resets_and_recovers(ros_context, models):
    g = Graph(ros_context, models["pm_im"], ingest_params=[Parameter("max_gap", value=0.2)])
    try:
        msgs = [m for _, m in bag_messages(HELD_OUT)]
        g.feed(msgs[:30])
        assert g.settle(lambda: len(g.responses) >= 10)
        n = len(g.responses)
        assert g.settle(lambda: any(o.tracking_state == AgentPosture.TRACKING_NOT_TRACKED
                                    for o in g.observed), 3.0)
        lost = [o for o in g.observed if o.tracking_state == AgentPosture.TRACKING_NOT_TRACKED]
        assert len(lost) == 1 and list(lost[0].angles) == []
        time.sleep(0.3)
        g.settle(lambda: False, 0.3)
        assert len(g.responses) == n          # nothing stale while not tracked
        g.feed(msgs[30:60])
        assert g.settle(lambda: len(g.responses) >= n + 10)
        assert g.observed[-1].tracking_state == AgentPosture.TRACKING_TRACKED
    finally:
        g.close()


def test_load_model_swaps_and_keeps_old_on_bad_file(ros_context, models, tmp_path):
    g = Graph(ros_context, models["pm_im"])
    try:
        client = g.node.create_client(LoadModel, "/interaction_inference/load_model")
        assert g.settle(client.service_is_ready)
        corrupt = tmp_path / "corrupt.npz"
        corrupt.write_bytes(b"PK\x03\x04 not really a zip")

        def call(path):
            fut = client.call_async(LoadModel.Request(path=str(path)))
            assert g.settle(fut.done)
            return fut.result()
        res = call(corrupt)
        assert res.success is False and "corrupt.npz" in res.message and "kept the running model" in res.message
        assert list(res.behaviors) == BEHAVIORS
        msgs = [m for _, m in bag_messages(HELD_OUT)]
        g.feed(msgs[:15])
        assert g.settle(lambda: len(g.responses) >= 5)
        assert g.responses[-1].algorithm == "pm_im"
        res = call(models["ppca_im"])
        assert res.success is True and list(res.behaviors) == BEHAVIORS
        g.feed(msgs[15:])
        # The new PPCA-IM model answers once its window is full (tau = 10 frames).
        assert g.settle(lambda: g.responses[-1].algorithm == "ppca_im")
    finally:
        g.close()


def test_diagnostics_published(ros_context, models):
    from diagnostic_msgs.msg import DiagnosticArray
    g = Graph(ros_context, models["pm_im"], inference_params=[Parameter("diagnostics_period", value=0.2)])
    try:
        diags = []
        g.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
        g.feed([m for _, m in bag_messages(HELD_OUT)][:30])
        assert g.settle(lambda: any(dict((kv.key, kv.value) for kv in d.status[0].values)["responses"] == "10"
                                    for d in diags), 3.0)
        vals = dict((kv.key, kv.value) for kv in diags[-1].status[0].values)
        assert float(vals["latency_p50_ms"]) > 0 and vals["dropped_frames"] == "0"
    finally:
        g.close()


def test_start_up_errors_are_one_clear_line(installed_env, tmp_path):
    p = Proc("interaction_inference", env=installed_env)
    p.popen.wait(timeout=30)
    out = p.stop()
    assert p.popen.returncode == 1 and "parameter 'model' is required" in out and "Traceback" not in out
    bad = tmp_path / "bad.npz"
    bad.write_text("nope")
    p = Proc("interaction_inference", "--ros-args", "-p", f"model:={bad}", env=installed_env)
    p.popen.wait(timeout=30)
    out = p.stop()
    assert p.popen.returncode == 1 and "bad.npz" in out and "Traceback" not in out
    p = Proc("skeleton_ingest", "--ros-args", "-p", "angle_unit:=grad", env=installed_env)
    p.popen.wait(timeout=30)
    out = p.stop()
    assert p.popen.returncode == 1 and "angle_unit" in out and "Traceback" not in out


def test_separate_processes_over_dds_with_bag_replay_and_record(ros_context, models, installed_env, tmp_path):
    """The nodes as OS processes (as `ros2 run` starts them); this process stands in for other
    robot software; bag_replay plays the held-out trial, bag_record records the responses."""
    from rosbags.rosbag2 import Reader
    # Reliable input QoS and a reliable replay (the bag offers sensor data): no frame may be lost on a busy machine.
    ingest = Proc("skeleton_ingest", "--ros-args", "-p", "input_qos:=reliable", env=installed_env)
    inference = Proc("interaction_inference", "--ros-args", "-p", f"model:={models['pm_im']}",
                     env=installed_env)
    record = Proc("bag_record", "/interaction/response", "/interaction/behaviors",
                  "--out", tmp_path / "rec", env=installed_env)
    with driver_and_executor(ros_context, name="robot_software") as (node, ex):
        responses, behaviors = [], []
        node.create_subscription(InteractionResponse, "/interaction/response", responses.append, 100)
        node.create_subscription(BehaviorLikelihoods, "/interaction/behaviors", behaviors.append, 100)
        try:
            # bag_record subscribes only once it has discovered the publishers: wait for its two
            # subscriptions (besides ours) too, or the replay's first frames go unrecorded.
            assert spin_until(ex, lambda: node.count_publishers("/interaction/response") > 0
                              and node.count_publishers("/interaction/observed") > 0
                              and node.count_subscribers("/interaction/response") >= 2
                              and node.count_subscribers("/interaction/behaviors") >= 2, 30.0), \
                ("bag_record did not subscribe", record.alive())
            replay = Proc("bag_replay", HELD_OUT, "--topics", "/human/joint_states", "--reliability", "reliable",
                          "--wait-for-subscribers", "10", "--delay", "1.0", env=installed_env)
            assert spin_until(ex, lambda: replay.popen.poll() is not None and len(responses) >= 50, 30.0), \
                (len(responses), replay.stop())
            assert replay.popen.returncode == 0
            assert len(responses) == 50 and len(behaviors) == 50
            assert behaviors[-1].behaviors == BEHAVIORS
            during = _during_attack(behaviors)
            assert len(during) >= 5 and set(during) == {"kick_left_low"}, during
        finally:
            out_rec = record.stop()
            inference.stop()
            ingest.stop()
    with Reader(tmp_path / "rec") as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    assert counts["/interaction/response"] == 50, out_rec
    assert counts["/interaction/behaviors"] == 50
