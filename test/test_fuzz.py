"""Seeded fuzzing (issue 13): malformed JointState, AgentPosture and InteractionResponse
messages through the real nodes (skeleton_ingest -> interaction_inference -> retarget, one
executor), and broken bags, BVH files and model files through their readers. The nodes stay
alive and keep answering; nothing non-finite or over NAO's limits reaches nao/joint_commands;
the readers raise only their own clear error type. About 30 s in all."""
import copy
import json
import shutil
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data

from conftest import MARTIAL_ARTS, driver_and_executor, publish_time, sample_model_files, spin_until
from interaction_learning import skeleton as sk
from nao_retarget import nao_model as nm

BAG = MARTIAL_ARTS / "kick_left_low_03"
LOWER, UPPER, VEL = nm.limits()


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return sample_model_files(tmp_path_factory.mktemp("fuzz_model"), ("punch_right_high", "kick_left_low"), 1,
                              pm_im=dict(n_states=5, n_iter=3))["pm_im"]


_NASTY = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e15, 180.0, -720.0, 0.0, 1e-300])


def _values(rng, n):
    v = rng.normal(0, 0.5, n)
    k = rng.integers(0, 4)
    if k:
        idx = rng.integers(0, max(n, 1), size=rng.integers(1, 4)) if n else []
        for i in idx:
            v[i] = rng.choice(_NASTY)
    return v.tolist()


def _names(rng, good):
    k = rng.integers(0, 7)
    names = list(good)
    if k == 0:
        rng.shuffle(names)
    elif k == 1:
        names[rng.integers(len(names))] = "NoSuchJoint.x"
    elif k == 2:
        names = names[: rng.integers(0, len(names))]
    elif k == 3:
        names = names + names[:3]                       # duplicates
    elif k == 4:
        names = [""] * len(names)
    return names


def _stamp(rng, base_ns, k):
    kind = rng.integers(0, 6)
    ns = base_ns + k * 33_333_333
    if kind == 0:
        ns += int(rng.integers(-10, 10)) * 10 ** 9       # jumps both ways
    elif kind == 1:
        ns = 0
    elif kind == 2:
        ns = int(rng.integers(0, 2 ** 31 - 1)) * 10 ** 9
    return ns // 10 ** 9, ns % 10 ** 9


def test_fuzzed_messages_through_the_real_nodes(ros_context, model):
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    from interaction_msgs.msg import AgentPosture, InteractionResponse
    from nao_retarget.nodes.retarget import RetargetNode
    from ros_helpers import bag_messages
    from sensor_msgs.msg import JointState
    rng = np.random.default_rng(20261214)
    ingest = SkeletonIngestNode(context=ros_context, parameter_overrides=[Parameter("model", value=str(model))])
    inference = InteractionInferenceNode(context=ros_context, parameter_overrides=[Parameter("model", value=str(model))])
    retarget = RetargetNode(context=ros_context, parameter_overrides=[Parameter("timeout", value=0.5)])
    with driver_and_executor(ros_context, ingest, inference, retarget, name="fuzzer") as (drv, ex):
        cmds, sent_at, responses = [], [], []

        def on_cmd(m, info):
            sent_at.append(publish_time(info))
            cmds.append(m)
        drv.create_subscription(JointState, "/nao/joint_commands", on_cmd, 1000)
        drv.create_subscription(InteractionResponse, "/interaction/response", responses.append, 1000)
        p_js = drv.create_publisher(JointState, "/human/joint_states", qos_profile_sensor_data)
        p_ap = drv.create_publisher(AgentPosture, "/interaction/observed", 100)
        p_ir = drv.create_publisher(InteractionResponse, "/interaction/response", 100)
        assert spin_until(ex, lambda: p_js.get_subscription_count() and p_ap.get_subscription_count()
                          and p_ir.get_subscription_count() >= 2, 10.0)
        good = [m for _, m in bag_messages(BAG)]
        kinect = list(good[0].name)
        base = int(good[0].header.stamp.sec) * 10 ** 9 + int(good[0].header.stamp.nanosec)
        t_end = time.monotonic() + 12.0
        k = sent = 0
        while time.monotonic() < t_end:
            what = rng.integers(0, 4)
            if what == 0:                                   # a valid frame now and then
                m = copy.deepcopy(good[k % len(good)])
                p_js.publish(m)
            elif what == 1:
                names = _names(rng, kinect)
                n = len(names) if rng.random() < 0.7 else int(rng.integers(0, 3000))
                m = JointState(name=names, position=_values(rng, n))
                m.header.stamp.sec, m.header.stamp.nanosec = _stamp(rng, base, k)
                p_js.publish(m)
            elif what == 2:
                names = _names(rng, sk.ANGLE_NAMES)
                n = len(names) if rng.random() < 0.7 else int(rng.integers(0, 200))
                m = AgentPosture(agent_id="fuzz", role=int(rng.integers(0, 256)),
                                 tracking_state=int(rng.integers(0, 256)), joint_names=names,
                                 angles=_values(rng, n))
                m.header.stamp.sec, m.header.stamp.nanosec = _stamp(rng, base, k)
                p_ap.publish(m)
            else:
                names = _names(rng, sk.ANGLE_NAMES)
                n = len(names) if rng.random() < 0.7 else int(rng.integers(0, 200))
                m = InteractionResponse(algorithm="fuzz", behavior="x", joint_names=names,
                                        positions=_values(rng, n), variances=_values(rng, n))
                m.header.stamp.sec, m.header.stamp.nanosec = _stamp(rng, base, k)
                p_ir.publish(m)
            k += 1
            sent += 1
            for _ in range(2):
                ex.spin_once(timeout_sec=0.0)
        # Alive: a clean stream afterwards is answered (responses and NAO commands).
        n_resp, n_cmd = len(responses), len(cmds)
        t0 = time.monotonic()
        # 75 frames (2.5 s): the fuzz's last sensor (frame_id 'mocap') stays followed until it has
        # been silent for max_gap (0.5 s), so the first ~15 clean frames are ignored by design.
        # Fresh stamps after the fuzz, on the wall clock's pace (a stamp taken from time.time() at
        # each frame plus j periods ran ahead at twice real time, into ingest's max_future drop).
        base_ns = int(1e9 * (time.time() + 0.05))
        for j, m in enumerate(good[:75]):
            m = copy.deepcopy(m)
            ns = base_ns + j * 33_333_333
            m.header.stamp.sec, m.header.stamp.nanosec = ns // 10 ** 9, ns % 10 ** 9
            spin_until(ex, lambda: time.monotonic() >= t0 + j / 30.0, 1.0, step=0.002)
            p_js.publish(m)
        assert spin_until(ex, lambda: len(responses) >= n_resp + 10 and len(cmds) >= n_cmd + 10, 10.0), \
            (len(responses) - n_resp, len(cmds) - n_cmd)
        assert sent > 300 and ingest.received > 50 and inference.dropped > 10 and retarget.dropped > 10
        # Nothing non-finite or over NAO's limits ever reached nao/joint_commands.
        Q = np.array([c.position for c in cmds])
        assert all(list(c.name) == nm.JOINT_NAMES for c in cmds)
        assert np.all(np.isfinite(Q)) and np.all(Q >= LOWER) and np.all(Q <= UPPER)
        gaps = np.diff(np.array(sent_at))[:, None] + 0.05
        assert np.all(np.abs(np.diff(Q, axis=0)) <= VEL * gaps)


def _mutations(rng, blob: bytes, n):
    for _ in range(n):
        b = bytearray(blob)
        kind = rng.integers(0, 4)
        if kind == 0:
            b = b[: int(rng.integers(0, len(b)))]
        elif kind == 1:
            for i in rng.integers(0, len(b), size=rng.integers(1, 20)):
                b[i] = int(rng.integers(0, 256))
        elif kind == 2:
            i = int(rng.integers(0, len(b)))
            b = b[:i] + b[i + int(rng.integers(1, 200)):]
        else:
            i = int(rng.integers(0, len(b)))
            b = b[:i] + bytes(rng.integers(0, 256, size=int(rng.integers(1, 100))).astype(np.uint8)) + b[i:]
        yield bytes(b)


def test_fuzzed_bags_raise_only_bag_errors(tmp_path):
    from interaction_learning.bagio import BagError, read_demonstration_bag
    rng = np.random.default_rng(7)
    mcap = next(BAG.glob("*.mcap")).read_bytes()
    meta = (BAG / "metadata.yaml").read_text()
    outcomes = {"error": 0, "read": 0}
    for k, blob in enumerate(_mutations(rng, mcap, 25)):
        bag = tmp_path / f"b{k}"
        shutil.copytree(BAG, bag)
        next(bag.glob("*.mcap")).write_bytes(blob)
        if k % 5 == 0:
            (bag / "metadata.yaml").write_text(meta[: int(rng.integers(0, len(meta)))])
        try:
            d = read_demonstration_bag(bag)
            assert np.all(np.isfinite(d.opponent)) and np.all(np.isfinite(d.demonstrator))
            outcomes["read"] += 1
        except BagError as exc:
            assert str(bag) in str(exc) and "\n" not in str(exc)
            outcomes["error"] += 1
    assert outcomes["error"] > 10


def test_fuzzed_bvh_files_raise_only_bvh_errors():
    from interaction_learning.bvh import MAX_FRAME_TIME, MIN_FRAME_TIME, BVHError, parse_bvh
    rng = np.random.default_rng(11)
    text = """HIERARCHY
ROOT Hips
{
OFFSET 0 0 0
CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
JOINT Spine
{
OFFSET 0 10 0
CHANNELS 3 Zrotation Xrotation Yrotation
End Site
{
OFFSET 0 10 0
}
}
}
MOTION
Frames: 3
Frame Time: 0.0333333
1 2 3 4 5 6 7 8 9
1 2 3 4 5 6 7 8 9
1 2 3 4 5 6 7 8 9
"""
    tokens = text.split()
    junk = ["inf", "nan", "-inf", "1e309", "{", "}", "JOINT", "End", "Site", "CHANNELS", "99999999999",
            "-1", "0", "1e-300", "Xposition", "MOTION", "Frames:", "ROOT", "x" * 10000]
    errors = 0
    for _ in range(400):
        t = list(tokens)
        for _ in range(rng.integers(1, 4)):
            i = int(rng.integers(0, len(t)))
            op = rng.integers(0, 3)
            if op == 0:
                t[i] = str(rng.choice(junk))
            elif op == 1:
                del t[i]
            else:
                t.insert(i, str(rng.choice(junk)))
        try:
            bvh = parse_bvh(" ".join(t), "fuzz.bvh")
            assert np.all(np.isfinite(bvh.motion)) and MIN_FRAME_TIME <= bvh.frame_time <= MAX_FRAME_TIME
        except BVHError as exc:
            assert str(exc).startswith("fuzz.bvh")
            errors += 1
    assert errors > 200


def test_fuzzed_model_files_raise_only_model_file_errors(tmp_path, model):
    from interaction_learning.model_io import ModelFileError, load_library
    rng = np.random.default_rng(3)
    blob = model.read_bytes()
    errors = 0
    for k, b in enumerate(_mutations(rng, blob, 120)):
        path = tmp_path / f"m{k}.npz"
        path.write_bytes(b)
        try:
            load_library(path)
        except ModelFileError as exc:
            assert str(path) in str(exc)
            errors += 1
    # JSON-level mutations of the metadata: random values in random fields.
    with np.load(model, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(bytes(arrays.pop("meta")).decode())
    values = [None, -1, 0, 1e308, "x", [], {}, [1, "a"], True, 10 ** 30, float("nan")]

    def paths(d, prefix=()):
        for key, v in d.items():
            yield prefix + (key,)
            if isinstance(v, dict):
                yield from paths(v, prefix + (key,))
    keys = list(paths(meta))
    for k in range(150):
        m = json.loads(json.dumps(meta))
        p = keys[int(rng.integers(0, len(keys)))]
        d = m
        for key in p[:-1]:
            d = d[key]
        d[p[-1]] = values[int(rng.integers(0, len(values)))]
        path = tmp_path / f"j{k}.npz"
        np.savez_compressed(path, meta=np.frombuffer(json.dumps(m).encode(), dtype=np.uint8), **arrays)
        try:
            load_library(path)
        except ModelFileError as exc:
            assert str(path) in str(exc)
            errors += 1
    assert errors > 100
