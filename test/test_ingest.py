"""SkeletonIngestor (no ROS): mapping, units, resampling, bad frames."""
import numpy as np
import pytest

from interaction_learning import skeleton as sk
from interaction_learning.ingest import FrameRejected, SkeletonIngestor

NAMES = sk.kinect_angle_names(2)
T0 = 1_750_000_000 * 10 ** 9


def frames(n, rate=30.0):
    rng = np.random.default_rng(0)
    vals = np.cumsum(rng.normal(0, 0.01, size=(n, 54)), axis=0)
    stamps = T0 + np.round(np.arange(n) * 1e9 / rate).astype(np.int64)
    return vals, stamps


def test_resamples_30hz_to_10hz_on_input_stamps():
    ing = SkeletonIngestor(rate=10.0)
    vals, stamps = frames(31)
    out = []
    for v, s in zip(vals, stamps):
        out += ing.push(NAMES, v, int(s))
    assert [t for t, _ in out] == list(stamps[::3])
    np.testing.assert_allclose(np.array([a for _, a in out]), vals[::3])


def test_interpolates_between_frames_and_converts_degrees():
    ing = SkeletonIngestor(rate=10.0, unit="deg")
    a = np.zeros(54)
    b = np.full(54, 9.0)
    assert len(ing.push(NAMES, a, T0)) == 1
    out = ing.push(NAMES, b, T0 + 150_000_000)      # 0.15 s later: grid point at 0.1 s
    assert len(out) == 1 and out[0][0] == T0 + 100_000_000
    np.testing.assert_allclose(out[0][1], np.radians(6.0))


def test_maps_shuffled_and_v1_names():
    perm = np.random.default_rng(1).permutation(54)
    vals = np.arange(54) * 0.01
    out = SkeletonIngestor().push([NAMES[i] for i in perm], vals[perm], T0)
    np.testing.assert_allclose(out[0][1], vals)
    out = SkeletonIngestor().push(sk.kinect_angle_names(1), vals, T0)
    np.testing.assert_allclose(out[0][1], vals)


@pytest.mark.parametrize("names,values,stamp_offset,reason", [
    (NAMES, np.zeros(53), 0, "length_mismatch"),
    (NAMES, np.r_[np.zeros(53), np.nan], 0, "non_finite"),
    (NAMES, np.r_[np.zeros(53), np.inf], 0, "non_finite"),
    (NAMES[:-3] + ["Tail.x", "Tail.y", "Tail.z"], np.zeros(54), 0, "joints"),
    (NAMES, np.zeros(54), -1, "stamp_order"),
    (NAMES, np.zeros(54), 10 ** 10, "stamp_future"),
    (NAMES * 30, np.zeros(54 * 30), 0, "size"),
])
def test_bad_frames_rejected_with_reason(names, values, stamp_offset, reason):
    ing = SkeletonIngestor(max_future=1.0)
    ing.push(NAMES, np.zeros(54), T0, now_ns=T0)
    with pytest.raises(FrameRejected) as err:
        ing.push(names, values, T0 + stamp_offset, now_ns=T0)
    assert err.value.reason == reason and str(err.value)
    # A good frame after a bad one still goes through.
    assert ing.push(NAMES, np.zeros(54), T0 + 100_000_000, now_ns=T0) != []


def test_no_two_pi_jumps_across_frames():
    ing = SkeletonIngestor(rate=30.0)
    a = np.zeros(54)
    a[0] = np.pi - 0.01
    b = a.copy()
    b[0] = -np.pi + 0.01
    o1 = ing.push(NAMES, a, T0)[0][1]
    o2 = ing.push(NAMES, b, T0 + 33_333_333)[0][1]
    assert abs(o2[0] - o1[0]) < 0.05


def test_reset_starts_new_grid():
    ing = SkeletonIngestor(rate=10.0)
    ing.push(NAMES, np.zeros(54), T0)
    ing.reset()
    out = ing.push(NAMES, np.zeros(54), T0 + 12_345_678)
    assert out[0][0] == T0 + 12_345_678


def test_long_stamp_gap_starts_a_new_grid_instead_of_flooding():
    ing = SkeletonIngestor(rate=10.0, max_gap=0.5)
    ing.push(NAMES, np.zeros(54), T0)
    out = ing.push(NAMES, np.ones(54), T0 + 100 * 10 ** 9)
    assert len(out) == 1 and out[0][0] == T0 + 100 * 10 ** 9
    np.testing.assert_allclose(out[0][1], 1.0)


@pytest.mark.parametrize("bag,rate", [("martial_arts/kick_left_low_03", 10.0), ("handover/handover_00", 10.0),
                                      ("high_five/high_five_01", 7.0)])
def test_a_bag_gives_the_same_model_frames_through_training_and_through_the_ingestor(bag, rate):
    """One ingestion path: the frames training sees (dataset -> Demonstration.aligned) are the
    ones skeleton_ingest publishes when the bag's partner stream is played into it (raw
    JointState names/positions/stamps, as the node receives them), stamps included; also at a
    rate that does not divide the bag's 30 Hz."""
    from conftest import REPO
    from interaction_ros.stamps import stamp_to_ns
    from interaction_learning.dataset import load_training_set
    from rosbags.rosbag2 import Reader
    from interaction_learning.bagio import OPPONENT_TOPIC, read_demonstration_bag, typestore
    path = REPO / "bags" / bag
    d = read_demonstration_bag(path)
    data = load_training_set(labelled=[(d.behavior, path)], rate=rate)
    (A_train, B_train), = data.demos[d.behavior]
    t_train, _, _ = d.aligned(rate)
    ing = SkeletonIngestor(rate=rate)
    ts = typestore()
    online = []
    with Reader(path) as r:
        conns = [c for c in r.connections if c.topic == OPPONENT_TOPIC]
        for conn, _, raw in r.messages(connections=conns):
            m = ts.deserialize_cdr(raw, conn.msgtype)
            online += ing.push(list(m.name), m.position, stamp_to_ns(m.header.stamp))
    stamps = np.array([t for t, _ in online])
    frames_online = np.array([a for _, a in online])
    # Training keeps the grid points where the demonstrator exists too: a prefix of the stream.
    n = len(B_train)
    assert n >= 0.9 * len(online) and n > 20
    # Same grid (float seconds at epoch scale resolve ~0.2 us); at 10 Hz the bag's own stamps.
    np.testing.assert_allclose(stamps[:n] - stamps[0], (np.asarray(t_train) - t_train[0]) * 1e9, atol=1e3, rtol=0)
    if rate == 10.0:
        np.testing.assert_array_equal(stamps[:n], d.opponent_stamps_ns[::3][:n])
    np.testing.assert_allclose(B_train, frames_online[:n], atol=1e-12)
