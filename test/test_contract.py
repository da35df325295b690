"""The run-time contract: topic names, stamps, name->index, and the model file as the contract
between training and run time (rate and joint set)."""
import numpy as np
import pytest

from interaction_ros.topics import BEHAVIORS, HUMAN_JOINT_STATES, NAO_JOINT_COMMANDS, NAO_JOINT_STATES, OBSERVED, RESPONSE, bag_topic, qos
from interaction_ros.stamps import NS_PER_S, duration_msg, ns_to_stamp, seconds_to_ns, seconds_to_stamp, stamp_to_ns
from interaction_learning.contract import ContractError, MODEL_RATE_HZ, NameIndex
from interaction_learning import skeleton as sk
from interaction_learning.library import InteractionLibrary
from interaction_learning.model_io import save_library
from interaction_learning.synthetic import demos


def test_topics_are_relative_and_bags_absolute():
    from interaction_learning import bagio
    for name in (HUMAN_JOINT_STATES, OBSERVED, RESPONSE, BEHAVIORS, NAO_JOINT_COMMANDS,
                 NAO_JOINT_STATES):
        assert not name.startswith("/") and bag_topic(name) == "/" + name
    assert bagio.OPPONENT_TOPIC == "/human/joint_states" == bag_topic(HUMAN_JOINT_STATES)


def test_stamps_round_trip_exactly():
    class T:
        def __init__(self, sec, nanosec):
            self.sec, self.nanosec = sec, nanosec
    for ns in (0, 1, 999_999_999, 1_750_000_000_123_456_789):
        t = ns_to_stamp(ns, T)
        assert 0 <= t.nanosec < NS_PER_S and stamp_to_ns(t) == ns
    t = seconds_to_stamp(1_750_000_000.1, T)     # precise at epoch scale
    assert t.sec == 1_750_000_000 and abs(t.nanosec - 100_000_000) < 300
    t = seconds_to_stamp(2.9999999999, T)         # rounds up into the next second
    assert (t.sec, t.nanosec) == (3, 0)
    assert duration_msg(0.25).nanosec == 250_000_000 and duration_msg(-1).sec == 0


def test_name_index_maps_by_name_and_caches():
    idx = NameIndex(["b", "a"], what="posture")
    names = ["a", "x", "b"]
    first = idx.index(names)
    assert first.tolist() == [2, 0] and idx.index(names) is first and idx.index(list(names)) is first
    assert idx.index(["b", "a"]).tolist() == [0, 1]
    with pytest.raises(ValueError, match="posture lacks 1 of the 2 joints needed.*'a'"):
        idx.index(["b"])


def test_qos_kinds():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    assert qos("sensor_data").reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos("reliable").reliability == ReliabilityPolicy.RELIABLE
    assert qos("latched").durability == DurabilityPolicy.TRANSIENT_LOCAL
    with pytest.raises(ValueError, match="qos must be one of"):
        qos("fast")


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    train = demos(2, 3, seed=1, T=40, da=54, db=54)
    lib = InteractionLibrary("pm_im", n_states=4, n_iter=3).fit(train)
    path = tmp_path_factory.mktemp("m") / "m.npz"
    save_library(path, lib, sk.ANGLE_NAMES, sk.ANGLE_NAMES, 15.0)
    other = path.parent / "other_joints.npz"
    save_library(other, lib, sk.ANGLE_NAMES, [f"x{i}" for i in range(54)], 15.0)
    return path, other


def test_ingestion_rate_and_joint_set_come_from_the_model(model_file):
    from interaction_learning.ingest import rate_from_model
    path, other = model_file
    assert rate_from_model(path) == 15.0 and rate_from_model(path, 15.0) == 15.0
    assert rate_from_model(None) == MODEL_RATE_HZ and rate_from_model(None, 30.0) == 30.0
    with pytest.raises(ContractError, match="rate 10 Hz disagrees with the model .*m.npz, trained at 15 Hz"):
        rate_from_model(path, 10.0)
    with pytest.raises(ContractError, match="other_joints.npz: the model expects the partner as angles of "
                                               "54 joints \\(first: \\['x0'"):
        rate_from_model(other)


def test_engine_checks_posture_period_and_joints_against_the_model(model_file):
    from interaction_learning.inference import InteractionEngine
    path, _ = model_file
    eng = InteractionEngine.load(path)
    period = seconds_to_ns(1 / 15.0)
    t = 10 * NS_PER_S
    assert eng.check_period(t) is None and eng.check_period(t + period) is None
    assert eng.check_period(t + 2 * period + period // 10) is None      # jitter
    msg = eng.check_period(t + 3 * period + period // 10 + period // 2)  # 10 Hz instead of 15
    assert msg and "100.0 ms apart" in msg and "trained at 15 Hz" in msg and str(path) in msg
    assert eng.check_period(t + 100 * period) is None                   # a gap is not a rate
    eng.reset()
    assert eng.check_period(t) is None
    with pytest.raises(ValueError, match="posture lacks 54 of the 54 joints.*trained on 54 partner joints"):
        eng.step([f"y{i}" for i in range(54)], np.zeros(54))
    r = eng.step(list(sk.ANGLE_NAMES), np.zeros(54))
    assert r.mean.shape == (54,)


def test_skeleton_ingest_node_takes_the_model_rate(ros_context, model_file):
    from rclpy.parameter import Parameter
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    path, other = model_file
    node = SkeletonIngestNode(context=ros_context, parameter_overrides=[Parameter("model", value=str(path))])
    try:
        assert node.ingestor.rate == 15.0
    finally:
        node.destroy_node()
    for params, msg in (([Parameter("model", value=str(path)), Parameter("rate", value=10.0)], "disagrees"),
                        ([Parameter("model", value=str(other))], "canonical angles")):
        with pytest.raises(ValueError, match=msg):
            SkeletonIngestNode(context=ros_context, parameter_overrides=params)
