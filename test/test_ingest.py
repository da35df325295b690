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
