"""BVH import, canonical joints and mappings, the demonstration generator, bags, train."""
import hashlib
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from conftest import INSTALL, REPO, shared_path
from interaction_learning import skeleton as sk
from interaction_learning.bagio import (BagError, read_demonstration_bag,
                                        write_demonstration_bag)
from interaction_learning.bvh import BVHError, parse_bvh, read_bvh, write_bvh
from interaction_learning.demonstrations import TASKS, generate_trial

EXE = INSTALL / "interaction_learning" / "lib" / "interaction_learning"
BAGS = REPO / "bags"


def run(exe, *args, env=None, timeout=300):
    return subprocess.run([str(EXE / exe), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)


# -- BVH ----------------------------------------------------------------------------------------
def test_bvh_round_trip_same_angles(tmp_path):
    rng = np.random.default_rng(0)
    angles = rng.uniform(-1.2, 1.2, size=(25, 54))
    bvh = sk.canonical_bvh(angles, 30.0)
    write_bvh(tmp_path / "x.bvh", bvh)
    back = read_bvh(tmp_path / "x.bvh")
    assert back.rate == pytest.approx(30.0, rel=1e-6)
    np.testing.assert_allclose(sk.canonical_angles_from_bvh(back), angles, atol=1e-6)
    # The canonical FK and the BVH FK agree.
    p_bvh, _ = back.forward_kinematics()
    p_can, _ = sk.forward_kinematics(angles)
    np.testing.assert_allclose(p_bvh, p_can, atol=1e-4)


def test_any_channel_order_and_position_channels():
    text = """HIERARCHY
ROOT root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
  JOINT slider
  {
    OFFSET 0 1 0
    CHANNELS 4 Yposition Yrotation Xrotation Zrotation
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.033333
1 2 3 0 0 90 0 0 0 0
0 0 0 0 0 0 5 90 0 0
"""
    b = parse_bvh(text, "inline.bvh")
    assert [j.channels[0] for j in b.joints] == ["Xposition", "Yposition"]
    p, R = b.forward_kinematics()
    # frame 0: root at (1,2,3) rotated 90 deg about Z; the child offset (0,1,0) -> (-1,0,0)
    np.testing.assert_allclose(p[0, 1], [0, 2, 3], atol=1e-9)
    # frame 1: child slid by 5 along y from its offset and yawed 90 deg: end site (1,0,0) -> (0,0,-1)
    ends = b.end_site_positions(p, R)
    np.testing.assert_allclose(ends["slider"][1], [0, 6, -1], atol=1e-9)


@pytest.mark.parametrize("text,where", [
    ("HIERARCHY\nROOT a\n{\n OFFSET 0 0 x\n", "inline.bvh:4"),
    ("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 1 Wrotation\n}\n", "inline.bvh:5"),
    ("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 3\nFrame Time: 0.1\n1\n2\n", "inline.bvh:11"),
    ("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\nnope\n", "inline.bvh:10"),
    ("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n", "inline.bvh:4"),
])
def test_malformed_bvh_names_file_and_line(text, where):
    with pytest.raises(BVHError, match=where.replace(".", r"\.")):
        parse_bvh(text, "inline.bvh")


def test_cmu_pair_parses_with_rigid_bones_and_aligned_clocks():
    a = read_bvh(shared_path("mocap", "cmu", "18_01.bvh"))
    b = read_bvh(shared_path("mocap", "cmu", "19_01.bvh"))
    for rec in (a, b):
        assert rec.n_frames == 304 and rec.rate == pytest.approx(120.0, rel=1e-3)
        assert len(rec.joints) == 31
        p, _ = rec.forward_kinematics()
        for j, joint in enumerate(rec.joints):
            if joint.parent >= 0:
                L = np.linalg.norm(p[:, j] - p[:, joint.parent], axis=1)
                assert np.ptp(L) < 1e-6 * max(1.0, L.mean()), joint.name
        ang = sk.canonical_angles_from_bvh(rec)[1:]
        # 120 Hz human motion: unwrapped angles never jump (no 2 pi and no gimbal flips).
        assert np.abs(np.diff(ang, axis=0)).max() < 0.3
    assert a.frame_time == b.frame_time and a.n_frames == b.n_frames
    # "walk, shake hands": the two people approach each other to hand-shaking distance.
    pa, _ = a.forward_kinematics()
    pb, _ = b.forward_kinematics()
    d = np.linalg.norm(pa[1:, 0, [0, 2]] - pb[1:, 0, [0, 2]], axis=1) * 5.64   # units -> cm
    assert d.min() < 100 < d.max()


# -- canonical joints and mappings --------------------------------------------------------------
def test_mapping_tables_cover_all_joints_and_are_one_to_one():
    for table in (sk.CMU_BVH, sk.KINECT_V2, sk.KINECT_V1):
        assert set(table) == set(sk.JOINTS)
        assert len(set(table.values())) == len(sk.JOINTS)
    assert len(sk.ANGLE_NAMES) == 54
    names = sk.kinect_angle_names(2)
    perm = np.random.default_rng(0).permutation(54)
    shuffled = [names[i] for i in perm]
    idx = sk.mapping_for_names(shuffled)
    np.testing.assert_array_equal(np.asarray(shuffled)[idx], names)
    np.testing.assert_array_equal(sk.mapping_for_names(sk.kinect_angle_names(1)), np.arange(54))
    with pytest.raises(ValueError, match="ElbowLeft"):
        sk.mapping_for_names([n for n in names if not n.startswith("ElbowLeft")])


def test_canonical_angle_signs():
    """Raising the right arm forward (RightArm.x < 0) puts the hand in front and up."""
    a = np.zeros((1, 54))
    _, ends0 = sk.forward_kinematics(a)
    a[0, sk.ANGLE_NAMES.index("RightArm.x")] = -np.pi / 2
    _, ends = sk.forward_kinematics(a)
    assert ends["RightHand"][0, 2] > ends0["RightHand"][0, 2] + 40    # forward (+Z)
    assert ends["RightHand"][0, 1] > ends0["RightHand"][0, 1] + 40    # up
    a[0, sk.ANGLE_NAMES.index("LeftUpLeg.x")] = -np.pi / 2
    _, ends = sk.forward_kinematics(a)
    assert ends["LeftFoot"][0, 2] > 40


def test_continuous_angles_fixed_branch():
    x = np.array([[np.pi - 0.01], [-np.pi + 0.01], [-np.pi + 0.05]])
    y = sk.continuous_angles(x)
    assert np.all(np.abs(np.diff(y[:, 0])) < 0.1)
    # -pi + 0.01 is below the branch start -3/4 pi: it is represented as pi + 0.01.
    np.testing.assert_allclose(sk.continuous_angles(-x)[0], [np.pi + 0.01], atol=1e-12)


# -- generator ----------------------------------------------------------------------------------
def test_generator_defence_follows_attack_height():
    """The blocking hand rises with the punch (the defence depends on the attack)."""
    peaks = []
    for h in (0.0, 0.5, 1.0):
        tr = generate_trial("punch_right_high", np.random.default_rng(1), height=h)
        _, ends = sk.forward_kinematics(tr.demonstrator, root_positions=tr.demonstrator_root)
        _, opp = sk.forward_kinematics(tr.opponent, root_positions=tr.opponent_root)
        # The fist when the punch is fully extended; the block 0.2 s later (in place).
        k = int(np.argmax(opp["RightHand"][:, 2]))
        peaks.append((opp["RightHand"][k, 1], ends["LeftHand"][k + int(0.2 * tr.rate), 1]))
    fist, block = np.array(peaks).T
    assert np.all(np.diff(fist) > 5) and np.all(np.diff(block) > 5), peaks


def test_generator_is_seeded_and_varies_between_trials():
    a = generate_trial("kick_left_low", np.random.default_rng(3))
    b = generate_trial("kick_left_low", np.random.default_rng(3))
    c = generate_trial("kick_left_low", np.random.default_rng(4))
    np.testing.assert_array_equal(a.opponent, b.opponent)
    assert np.abs(a.opponent - c.opponent).max() > 0.05
    assert a.onset != c.onset
    assert set(TASKS) == {"boxing", "martial_arts", "high_five", "handover"}
    assert len(TASKS["martial_arts"]) == 12


# -- bags ---------------------------------------------------------------------------------------
def test_bag_round_trip_messages_and_stamps(tmp_path):
    from rosbags.rosbag2 import Reader
    from interaction_learning.bagio import typestore
    tr = generate_trial("high_five", np.random.default_rng(0), duration=2.0)
    out = write_demonstration_bag(tmp_path / "hf", "high_five", tr.rate, tr.opponent, tr.demonstrator,
                                  start_time=100.0)
    assert sorted(os.listdir(out)) == ["hf.mcap", "metadata.yaml"]
    d = read_demonstration_bag(out)
    assert d.behavior == "high_five"
    np.testing.assert_array_equal(d.opponent, tr.opponent)
    np.testing.assert_array_equal(d.demonstrator, tr.demonstrator)
    np.testing.assert_allclose(d.opponent_times, 100.0 + np.arange(60) / 30.0, atol=1e-9)
    np.testing.assert_array_equal(d.opponent_stamps_ns, np.round((100.0 + np.arange(60) / 30.0) * 1e9))
    ts = typestore()
    with Reader(out) as r:
        topics = {c.topic: c.msgtype for c in r.connections}
        assert topics == {"/human/joint_states": "sensor_msgs/msg/JointState",
                          "/demonstrator/joint_states": "sensor_msgs/msg/JointState",
                          "/demonstration/info": "std_msgs/msg/String"}
        for conn, t, raw in r.messages():
            if conn.topic == "/human/joint_states":
                m = ts.deserialize_cdr(raw, conn.msgtype)
                assert t == m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                assert list(m.name) == sk.kinect_angle_names(2)
    meta = (tmp_path / "hf" / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in meta and "version: 9" in meta


def test_bvh_to_bag_command(tmp_path, installed_env):
    tr = generate_trial("handover", np.random.default_rng(5))
    write_bvh(tmp_path / "o.bvh", sk.canonical_bvh(tr.opponent, 30.0))
    write_bvh(tmp_path / "d.bvh", sk.canonical_bvh(tr.demonstrator, 30.0))
    out = run("bvh_to_bag", tmp_path / "o.bvh", tmp_path / "d.bvh", "--behavior", "handover",
              "--out", tmp_path / "bag", env=installed_env)
    assert out.returncode == 0, out.stderr
    d = read_demonstration_bag(tmp_path / "bag")
    assert d.behavior == "handover" and d.info["rate"] == pytest.approx(30.0)
    np.testing.assert_allclose(d.opponent, tr.opponent, atol=1e-6)
    bad = run("bvh_to_bag", tmp_path / "missing.bvh", tmp_path / "d.bvh", "--behavior", "x",
              "--out", tmp_path / "bag2", env=installed_env)
    assert bad.returncode == 2 and "missing.bvh" in bad.stderr
    assert not (tmp_path / "bag2").exists()


def test_sample_bags_present_small_and_with_manifest():
    man = json.loads((BAGS / "manifest.json").read_text())
    behaviors = {b["behavior"] for b in man["bags"]}
    assert {b for v in TASKS.values() for b in v} == behaviors
    for entry in man["bags"]:
        folder = BAGS / entry["path"]
        size = sum(f.stat().st_size for f in folder.iterdir())
        assert size < 300_000, folder
    held = [b for b in man["bags"] if b["split"] == "held_out"]
    assert len(held) == len({(b["task"], b["behavior"]) for b in man["bags"]})


def test_sample_bags_regenerate_reproducibly(tmp_path, installed_env):
    for k in range(2):
        out = run("make_sample_bags", "--out", tmp_path / f"b{k}", "--tasks", "high_five",
                  "--trials", "2", env=installed_env)
        assert out.returncode == 0, out.stderr
    digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()  # noqa: E731
    a = sorted((tmp_path / "b0").rglob("*.mcap"))
    b = sorted((tmp_path / "b1").rglob("*.mcap"))
    assert [digest(x) for x in a] == [digest(x) for x in b] and len(a) == 2
    # Same seed and stream as the committed sample bags: the same data.
    ref = read_demonstration_bag(BAGS / "high_five" / "high_five_00")
    new = read_demonstration_bag(tmp_path / "b0" / "high_five" / "high_five_00")
    np.testing.assert_array_equal(ref.opponent, new.opponent)


# -- train --------------------------------------------------------------------------------------
@pytest.mark.parametrize("algorithm,flags", [("ppca_im", ["--tau", "10"]), ("pm_im", ["--states", "15"])])
def test_train_on_sample_bags_gives_loadable_library(tmp_path, installed_env, algorithm, flags):
    from interaction_learning.model_io import load_library
    out = run("train", BAGS / "high_five", BAGS / "handover", "--out", tmp_path / "m.npz",
              "--algorithm", algorithm, *flags, env=installed_env)
    assert out.returncode == 0, out.stderr
    assert "summary" in out.stdout and "left out 2 held-out" in out.stdout
    lib, meta = load_library(tmp_path / "m.npz")
    assert sorted(lib.behaviors_) == ["handover", "high_five"]
    assert meta["provenance"]["trials"] == {"handover": 3, "high_five": 3}
    assert meta["joint_names_b"] == list(sk.ANGLE_NAMES) and meta["sample_rate"] == 10.0
    assert not any("_03" in b for bags in meta["provenance"]["bags"].values() for b in bags)
    assert meta["algorithm"] == algorithm and meta["params"][flags[0][2:].replace("states", "n_states")] \
        == int(flags[1])


def test_train_options_come_from_the_registry(tmp_path, installed_env):
    """Every algorithm's parameters are flags of train, with the class's one default; an option
    the chosen algorithm lacks is an error that says whose option it is."""
    from interaction_learning.models import algorithm_names, get_algorithm
    out = run("train", "--help", env=installed_env)
    assert out.returncode == 0
    help_text = " ".join(out.stdout.split())
    for name in algorithm_names():
        assert name in help_text
        for p in get_algorithm(name).PARAMS:
            assert p.cli_flag in help_text, p
    assert "default 30 [pm_im]" in help_text and "default 20 [ppca_im" in help_text
    out = run("train", BAGS / "high_five", "--out", tmp_path / "m.npz", "--algorithm", "ppca_im",
              "--states", "15", env=installed_env)
    assert out.returncode == 2 and "--states is not an option of ppca_im (it is one of pm_im" in out.stderr
    assert not (tmp_path / "m.npz").exists()
    out = run("train", BAGS / "high_five", "--out", tmp_path / "m.npz", "--algorithm", "ppca_im",
              "--seed", "x", env=installed_env)
    assert out.returncode == 2 and "random_state must be a whole number, got 'x'" in out.stderr, out.stderr


def _copy_bag(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_train_bad_inputs_name_the_bag_and_write_nothing(tmp_path, installed_env):
    good = BAGS / "high_five" / "high_five_00"
    model = tmp_path / "m.npz"
    # Truncated bag.
    trunc = _copy_bag(good, tmp_path / "trunc")
    mcap = next(trunc.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    # Missing topic.
    tr = generate_trial("high_five", np.random.default_rng(0), duration=2.0)
    write_demonstration_bag(tmp_path / "nan", "high_five", 30.0, np.where(
        np.arange(60)[:, None] == 10, np.nan, tr.opponent), tr.demonstrator)
    cases = [
        (trunc, "trunc: cannot read the bag"),
        (tmp_path / "nan", "position has NaN"),
        (tmp_path / "nothing", "not a bag folder"),
    ]
    for bag, message in cases:
        out = run("train", bag, "--out", model, env=installed_env)
        assert out.returncode == 2, out.stdout
        assert message in out.stderr and str(bag.name) in out.stderr, out.stderr
        assert not model.exists()
    # A trial whose skeleton lacks a joint (mismatched joint set).
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from interaction_learning.bagio import typestore
    ts = typestore()
    with Writer(tmp_path / "missing_joint", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        JS, H, T = (ts.types[n] for n in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                          "builtin_interfaces/msg/Time"))
        conns = [w.add_connection(t, "sensor_msgs/msg/JointState", typestore=ts)
                 for t in ("/human/joint_states", "/demonstrator/joint_states")]
        for k in range(30):
            m = JS(header=H(stamp=T(sec=100 + k // 30, nanosec=(k % 30) * 33_333_333), frame_id=""),
                   name=sk.kinect_angle_names(2)[:-3], position=np.zeros(51),
                   velocity=np.zeros(0), effort=np.zeros(0))
            for c in conns:
                w.write(c, 100 * 10 ** 9 + k * 33_333_333, ts.serialize_cdr(m, "sensor_msgs/msg/JointState"))
    out = run("train", "--behavior", f"x={tmp_path / 'missing_joint'}", "--out", model, env=installed_env)
    assert out.returncode == 2 and "missing_joint" in out.stderr and "FootRight" in out.stderr, out.stderr
    assert not model.exists()
    out = run("train", good, "--out", model, "--opponent-topic", "/nobody", env=installed_env)
    assert out.returncode == 2 and "topic /nobody is missing" in out.stderr
    assert not model.exists()


def test_train_on_real_cmu_pair(tmp_path, installed_env):
    """bvh_to_bag + train on the real two-person recording (walk, shake hands)."""
    a = shared_path("mocap", "cmu", "18_01.bvh")
    b = shared_path("mocap", "cmu", "19_01.bvh")
    out = run("bvh_to_bag", a, b, "--behavior", "shake_hands", "--out", tmp_path / "cmu",
              "--skip-frames", "1", env=installed_env)
    assert out.returncode == 0, out.stderr
    d = read_demonstration_bag(tmp_path / "cmu")
    assert d.opponent.shape == (303, 54) and d.info["source_rates"]["opponent"] == pytest.approx(120, rel=1e-3)
    for algo, flags in (("ppca_im", ["--tau", "5"]), ("pm_im", ["--states", "8"])):
        out = run("train", tmp_path / "cmu", "--out", tmp_path / f"{algo}.npz", "--algorithm", algo,
                  *flags, env=installed_env)
        assert out.returncode == 0, out.stderr
    from interaction_learning.model_io import load_library
    lib, _ = load_library(tmp_path / "pm_im.npz")
    _, A, B = d.aligned(10.0)
    pred = lib.predict(B)["mean"]
    # Fitting a single trial, the response reproduces the demonstrator better than its mean.
    assert np.sqrt(np.mean((pred - A) ** 2)) < np.sqrt(np.mean((A - A.mean(0)) ** 2))
