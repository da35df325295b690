"""Importers of real two-person recordings, position features, position bags, import CLI, train."""
import json
import os
import subprocess

import numpy as np
import pytest

from conftest import INSTALL, driver_and_executor, shared_path
from interaction_learning.bagio import read_demonstration_bag, write_trial_bag
from interaction_learning.dataset import load_training_set
from interaction_learning.features import body_frame, position_features
from interaction_learning.importers import PairRecording, interchange, kth, nuisi

EXE = INSTALL / "interaction_learning" / "lib" / "interaction_learning"


def run(exe, *args, timeout=300):
    return subprocess.run([str(EXE / exe), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _local(trial, who="partner"):
    """(T, J, 3) body-frame positions of one person."""
    A, B = trial.features()
    f = B if who == "partner" else A
    return f.reshape(len(f), -1, 3)


# -- features --------------------------------------------------------------------------------
def test_features_invariant_to_world_pose_and_per_frame_equals_batch():
    rng = np.random.default_rng(0)
    names = ("waist", "neck", "head", "left_shoulder", "right_shoulder", "right_hand")
    base = np.array([[0, 0, 1.0], [0, 0, 1.5], [0, 0, 1.7], [0, 0.2, 1.45], [0, -0.2, 1.45],
                     [0.3, -0.25, 1.2]])
    P = base + 0.02 * rng.standard_normal((20, 6, 3))
    f, frame = position_features(P, names)
    # the body frame: origin at the waist, x forward (left x up), y towards the left shoulder
    np.testing.assert_allclose(f[0, :3], 0.0, atol=1e-12)
    loc = f.reshape(20, 6, 3)
    assert np.all(loc[0, 3, 1] > 0.15) and loc[0, 5, 0] > 0.2   # left is +y, hand in front
    # turning and moving the whole scene does not change the features
    a = 1.1
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    f2, _ = position_features(P @ Rz.T + [3.0, -2.0, 0.1], names)
    np.testing.assert_allclose(f2, f, atol=1e-12)
    # online: the frame fixed at the first frame, applied frame by frame
    online = np.stack([frame.apply(P[t]) for t in range(20)])
    np.testing.assert_array_equal(online, f)
    np.testing.assert_allclose(frame.inverse(f), P, atol=1e-12)


def test_features_x_points_towards_the_partner_in_a_shared_frame():
    names = ("hip", "neck")
    me = np.array([[[0.0, 0.0, 1.0], [0.0, 0.0, 1.5]]])
    partner = me + [[2.0, 2.0, 0.0]]
    frame = body_frame(me[0], names, partner[0])
    np.testing.assert_allclose(frame.rotation[0], [2 ** -0.5, 2 ** -0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(frame.apply(partner[0])[0:3], [np.sqrt(8), 0, 0], atol=1e-12)
    with pytest.raises(ValueError, match="NaN"):
        body_frame(np.full((2, 3), np.nan), names)


# -- NuiSI v1 --------------------------------------------------------------------------------
@pytest.mark.parametrize("name,lo,hi", [("fistbump1", 10, 20), ("handshake2", 15, 25),
                                        ("highfive1", 25, 32), ("wave1", 22, 30)])
def test_nuisi_v1_repetitions(name, lo, hi):
    folder = shared_path("mocap", "nuisi", "v1")
    trials = nuisi.load_v1_pair(folder, name, rate=10.0)
    assert lo <= len(trials) <= hi
    groups = [t.group for t in trials]
    assert len(set(groups)) == len(groups) and groups[0] == f"{name}-r00"
    for t in trials:
        assert t.partner.shape == t.controlled.shape == (t.n_frames, 10, 3)
        assert t.partner_joints == nuisi.JOINTS and t.behavior == name.rstrip("0123456789")
        np.testing.assert_allclose(np.diff(t.times), 0.1, atol=1e-6)   # epoch-scale stamps
        s, e = t.active
        assert 0 <= s < e <= t.n_frames and e - s >= 5          # >= 0.5 s of interaction
        assert t.n_frames - (e - s) <= 31                       # at most 1.5 s rest either side
        # the right hand rises during the active part (the interaction) for both people
        for who in ("partner", "controlled"):
            hand = _local(t, who)[:, nuisi.JOINTS.index("right_hand"), 2]
            assert hand[s:e].max() > hand[:max(s, 1)].min() + 0.15
    # z up, left is +y: head above the waist, left shoulder on the left, in every trial
    loc = np.concatenate([_local(t) for t in trials])
    assert np.all(loc[:, nuisi.JOINTS.index("head"), 2] > 0.4)
    assert np.mean(loc[:, nuisi.JOINTS.index("left_shoulder"), 1] > 0.05) > 0.95
    # consecutive trials do not overlap in time
    for a, b in zip(trials, trials[1:]):
        assert a.times[-1] < b.times[0]


def test_nuisi_v1_partner_flag_and_untracked_hand():
    folder = shared_path("mocap", "nuisi", "v1")
    one = nuisi.load_v1_pair(folder, "wave1")
    two = nuisi.load_v1_pair(folder, "wave1", partner_agent=2)
    assert len(one) == len(two)
    np.testing.assert_array_equal(one[3].partner, two[3].controlled)
    assert one[0].source["files"]["partner"].endswith("wave1_agent1.npz")
    # agent 2's left hand is untracked in 97 % of wave1: it falls back on the elbow
    assert one[0].source["filled"]["controlled"]["left_hand"].startswith("fallback")
    c = one[0].controlled
    np.testing.assert_array_equal(c[:, nuisi.JOINTS.index("left_hand")],
                                  c[:, nuisi.JOINTS.index("left_elbow")])
    with pytest.raises(ValueError, match="partner_agent"):
        nuisi.load_v1_pair(folder, "wave1", partner_agent=3)


# -- NuiSI v2 --------------------------------------------------------------------------------
def test_nuisi_v2_rocket_repetitions_share_the_v1_joint_set():
    trials = nuisi.load_v2(shared_path("mocap", "nuisi", "v2"))
    assert len(trials) == 12 and {t.behavior for t in trials} == {"rocket"}
    for (f0, f1), t in zip(nuisi.V2_REPETITIONS, trials):
        assert t.partner_joints == nuisi.JOINTS == t.controlled_joints
        assert t.source["frames"] == [f0, f1]
        # the repetition's frame range at 29.4 Hz median -> about (f1 - f0) / 29.4 s at 10 Hz
        assert abs(t.n_frames - (f1 - f0) / 29.4 * 10) < 12
        assert np.all(np.isfinite(t.partner)) and np.all(np.isfinite(t.controlled))
        loc = _local(t)
        assert np.all(loc[:, nuisi.JOINTS.index("head"), 2] > 0.4)
        assert np.median(loc[:, nuisi.JOINTS.index("left_shoulder"), 1]) > 0.05
        # the fists go up in contact: the right hand rises by 20 cm or more within the trial
        hand = loc[:, nuisi.JOINTS.index("right_hand"), 2]
        assert np.ptp(hand[t.active[0]:t.active[1]]) > 0.2


def test_nuisi_v2_text_errors_name_the_line(tmp_path):
    bad = tmp_path / "Rocket_p1.txt"
    bad.write_text("0,100,0\n1,133,2,1,0.75,0,0,0,1,2,3\n")
    with pytest.raises(nuisi.RecordingError, match=r"Rocket_p1.txt:2: n_joints = 2 needs 19"):
        nuisi.read_v2_text(bad)


# -- KTH --------------------------------------------------------------------------------------
def test_kth_handover_giver_to_taker():
    folder = shared_path("mocap", "kth_handover", "handover_sample")
    (t,) = kth.load(folder)
    assert t.partner_joints == kth.SEGMENTS and t.shared_frame
    assert t.n_frames == 67                                 # 801 frames at 120 Hz -> 6.67 s
    assert t.partner[0, 0, 0] == pytest.approx(-0.58, abs=0.05)   # the giver at x = -0.55
    assert t.controlled[0, 0, 0] == pytest.approx(0.6, abs=0.1)   # the taker at x = +0.6
    s, e = t.active
    assert 5 < s < e < t.n_frames
    # in the giver's body frame x points at the taker: the giving hand reaches forward
    hand = _local(t)[:, kth.SEGMENTS.index("RHand"), 0]
    assert hand[s:e].max() > hand[0] + 0.15
    taker = _local(t, "controlled")
    # the taker's x points back at the giver: the giver's hip is in front of the taker
    _, frame = position_features(t.controlled, kth.SEGMENTS, t.partner)
    assert frame.apply(t.partner[0])[0] > 1.0
    assert taker.shape == (67, 13, 3)


# -- interchange .npz -------------------------------------------------------------------------
def _good_arrays(T=30, J=3):
    rng = np.random.default_rng(1)
    return dict(t=np.arange(T) / 30.0, partner_positions=rng.normal(size=(T, J, 3)) + [0, 0, 1],
                controlled_positions=rng.normal(size=(T, J, 3)) + [2, 0, 1],
                partner_joints=np.array(["pelvis", "left_shoulder", "right_shoulder"]),
                controlled_joints=np.array(["pelvis", "left_shoulder", "right_shoulder"]),
                behavior=np.array("wave"), group=np.array("pair3"), active=np.array([6, 24]))


def test_interchange_load_resamples_and_maps_active(tmp_path):
    np.savez(tmp_path / "a.npz", **_good_arrays())
    (t,) = interchange.load(tmp_path / "a.npz", rate=10.0)
    assert t.n_frames == 10 and t.group == "pair3" and t.behavior == "wave"
    assert t.active == (2, 8)                      # frames 6..23 at 30 Hz = 0.2 .. 0.767 s
    (o,) = interchange.load(tmp_path / "a.npz", behavior="bump", group="g")
    assert (o.behavior, o.group) == ("bump", "g")
    interchange.save(tmp_path / "b.npz", t)
    (u,) = interchange.load(tmp_path / "b.npz")
    np.testing.assert_allclose(u.partner, t.partner)
    assert u.active == t.active


@pytest.mark.parametrize("change,message", [
    (lambda a: a.pop("controlled_positions"), "array 'controlled_positions' is missing"),
    (lambda a: a.update(t=a["t"][::-1].copy()), "array 't' must be finite and strictly"),
    (lambda a: a.update(partner_positions=a["partner_positions"][:, :2]), "array 'partner_positions' must be"),
    (lambda a: a.update(controlled_joints=np.array([1, 2, 3])), "array 'controlled_joints' must be str"),
    (lambda a: a.update(partner_joints=np.array(["a", "a", "b"])), "array 'partner_joints' must hold unique"),
    (lambda a: a.update(behavior=np.array(["wave"])), "array 'behavior' must be 0-d"),
    (lambda a: a.update(active=np.array([20, 10])), "array 'active' must be int"),
    (lambda a: a.update(active=np.array([0.0, 10.0])), "array 'active' must be int"),
    (lambda a: a.update(partner_positions=np.where(np.arange(3)[None, :, None] == 1, np.nan,
                                                   a["partner_positions"])), "has NaN or inf"),
    (lambda a: a.update(group=np.array([{"x": 1}], dtype=object)), "array 'group' cannot be read without pickle"),
])
def test_interchange_errors_name_the_array(tmp_path, change, message):
    a = _good_arrays()
    change(a)
    np.savez(tmp_path / "bad.npz", **a)
    with pytest.raises(interchange.InterchangeError) as err:
        interchange.read(tmp_path / "bad.npz")
    assert message in str(err.value) and "bad.npz" in str(err.value)
    assert "\n" not in str(err.value)


def test_interchange_not_an_npz(tmp_path):
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    with pytest.raises(interchange.InterchangeError, match="not a readable .npz"):
        interchange.read(tmp_path / "x.npz")


# -- bags -------------------------------------------------------------------------------------
def test_position_bag_round_trip(tmp_path):
    (t,) = kth.load(shared_path("mocap", "kth_handover", "handover_sample"))
    out = write_trial_bag(tmp_path / "kth", t)
    d = read_demonstration_bag(out)
    assert d.has_positions and not d.has_angles
    assert d.group == "handover_sample" and d.info["active"] == list(t.active)
    assert d.info["features"] == ["positions"] and d.info["shared_frame"] is True
    assert d.opponent_skeleton.names == kth.SEGMENTS
    np.testing.assert_allclose(d.opponent_skeleton.positions, t.partner)
    grid, A, B = d.aligned_features(10.0, "positions")
    A0, B0 = t.features()
    np.testing.assert_allclose(A, A0, atol=1e-6)
    np.testing.assert_allclose(B, B0, atol=1e-6)
    assert d.active_frames(grid) == t.active
    with pytest.raises(ValueError, match="no joint-angle streams"):
        d.aligned_features(10.0, "angles")


def test_dataset_positions_metadata(tmp_path):
    trials = nuisi.load_v2(shared_path("mocap", "nuisi", "v2"))[:3]
    for t in trials:
        write_trial_bag(tmp_path / t.group, t)
    data = load_training_set([tmp_path], features="positions")
    assert data.features == "positions" and data.joint_names_b == nuisi.JOINTS
    assert [m.group for m in data.meta["rocket"]] == ["rocket-r00", "rocket-r01", "rocket-r02"]
    for (A, B), m, t in zip(data.demos["rocket"], data.meta["rocket"], trials):
        assert A.shape == (t.n_frames, 30) and m.active == t.active and m.n_frames == t.n_frames
    with pytest.raises(Exception, match="no joint-angle streams"):
        load_training_set([tmp_path], features="angles")


# -- CLI: import, then train on positions ----------------------------------------------------
def test_import_cli_and_train_on_positions(tmp_path):
    src = shared_path("mocap", "nuisi", "v2", "Rocket_p1.txt")
    r = run("import_skeletons", src, "--format", "nuisi-v2", "--out", tmp_path / "v2")
    assert r.returncode == 0, r.stderr
    assert "[import] 12/12" in r.stdout
    man = json.loads((tmp_path / "v2" / "manifest.json").read_text())
    assert len(man["bags"]) == 12 and man["bags"][0]["group"] == "rocket-r00"
    r = run("import_skeletons", shared_path("mocap", "kth_handover", "handover_sample"),
            "--format", "kth", "--out", tmp_path / "kth", "--behavior", "give", "--group", "s1")
    assert r.returncode == 0, r.stderr
    assert read_demonstration_bag(tmp_path / "kth").info["group"] == "s1"
    r = run("import_skeletons", src, "--format", "nuisi-v2", "--out", tmp_path / "v2")
    assert r.returncode == 2 and "exists" in r.stderr
    r = run("import_skeletons", src, "--format", "nuisi-v2", "--joint-names", "k4abt",
            "--out", tmp_path / "v2k")
    assert r.returncode == 0, r.stderr
    assert read_demonstration_bag(tmp_path / "v2k" / "rocket-r00").opponent_skeleton.names[:4] == (
        "HEAD", "NECK", "SPINE_CHEST", "PELVIS")
    r = run("train", tmp_path / "v2", "--features", "positions", "--states", "6",
            "--iterations", "5", "--out", tmp_path / "m.npz")
    assert r.returncode == 0, r.stderr
    from interaction_learning.model_io import read_metadata
    meta = read_metadata(tmp_path / "m.npz")
    assert meta["features"] == "positions" and meta["joint_names_b"] == list(nuisi.JOINTS)
    # an angle model cannot be trained from position-only bags: a clear error, no file
    r = run("train", tmp_path / "v2", "--out", tmp_path / "a.npz")
    assert r.returncode == 2 and "no joint-angle streams" in r.stderr
    assert not (tmp_path / "a.npz").exists()


def test_import_cli_bad_interchange_is_one_line(tmp_path):
    a = _good_arrays()
    a.pop("behavior")
    np.savez(tmp_path / "x.npz", **a)
    r = run("import_skeletons", tmp_path / "x.npz", "--format", "npz", "--out", tmp_path / "o")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "array 'behavior' is missing" in r.stderr
    assert not (tmp_path / "o").exists()


def test_import_cli_bvh_pair_positions_and_angles(tmp_path):
    a, b = shared_path("mocap", "cmu", "18_01.bvh"), shared_path("mocap", "cmu", "19_01.bvh")
    r = run("import_skeletons", a, b, "--format", "bvh", "--behavior", "handshake",
            "--skip-frames", "1", "--out", tmp_path / "cmu")
    assert r.returncode == 0, r.stderr
    d = read_demonstration_bag(tmp_path / "cmu")
    assert d.has_angles and d.has_positions and d.info["features"] == ["angles", "positions"]
    # CMU units (5.64 cm) -> metres, z up: the hips about 1 m above the floor
    hips = d.opponent_skeleton.positions[:, 0]
    assert 0.8 < np.median(hips[:, 2]) < 1.2
    # the two walk towards each other: the partner's body-frame x points at subject 19
    _, A, B = d.aligned_features(10.0, "positions")
    assert A.shape == B.shape == (26, 54)


def test_bag_replay_plays_an_imported_position_bag(ros_context, installed_env, tmp_path):
    """bag_replay publishes the Skeleton3D streams of an imported bag as recorded."""
    from conftest import spin_until
    from interaction_msgs.msg import Skeleton3D
    from ros_helpers import Proc
    (t,) = kth.load(shared_path("mocap", "kth_handover", "handover_sample"))
    write_trial_bag(tmp_path / "kth", t)
    with driver_and_executor(ros_context, name="listener") as (node, ex):
        got = []
        # The bag offers the skeleton stream as recorded: sensor-data QoS (best effort).
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        node.create_subscription(Skeleton3D, "/human/skeleton", got.append,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
        replay = Proc("bag_replay", tmp_path / "kth", "--topics", "/human/skeleton", "--rate", "4",
                      "--wait-for-subscribers", "10", env=installed_env)
        try:
            assert spin_until(ex, lambda: len(got) >= t.n_frames, 30.0), (len(got), replay.stop())
        finally:
            out = replay.stop()
    assert len(got) == t.n_frames, out
    assert tuple(got[0].joint_names) == kth.SEGMENTS and got[0].header.frame_id == "world"
    P = np.array([[(p.x, p.y, p.z) for p in m.positions] for m in got])
    np.testing.assert_allclose(P, t.partner, atol=1e-12)
