"""The ceiling study (studies.strangers_ceiling): the monotone alignment is exact and optimal,
the offset share is a share, and on a slice of a development set its mean posture is the
protocol's figure and the oracles are ordered as they must be."""
import itertools

import numpy as np
import pytest
from conftest import shared_path


def test_alignment_recovers_a_time_warped_copy_exactly():
    from studies.strangers_ceiling import monotone_align
    rng = np.random.default_rng(0)
    M, L, D = 40, 55, 6
    x = np.cumsum(rng.normal(size=(M, D)), axis=0)           # a template with distinct frames
    w = np.sort(rng.integers(3, M - 2, size=L))               # monotone, free ends, repeats, jumps
    y = x[w]
    cost = np.sum((y[:, None] - x[None]) ** 2, axis=2)
    idx = monotone_align(cost)
    assert np.all(np.diff(idx) >= 0)
    np.testing.assert_array_equal(idx, w)
    assert np.sqrt(np.mean(np.sum((x[idx] - y) ** 2, axis=1))) == 0.0


def test_alignment_is_the_best_monotone_map():
    """Against every non-decreasing map of a small random cost."""
    from studies.strangers_ceiling import monotone_align
    rng = np.random.default_rng(1)
    for _ in range(20):
        cost = rng.random((5, 4))
        idx = monotone_align(cost)
        assert np.all(np.diff(idx) >= 0)
        brute = min(sum(cost[t, i] for t, i in enumerate(m))
                    for m in itertools.combinations_with_replacement(range(4), 5))
        assert cost[np.arange(5), idx].sum() == pytest.approx(brute, abs=1e-12)
    with pytest.raises(ValueError, match="non-empty"):
        monotone_align(np.zeros((0, 3)))


def test_phase_oracle_through_the_answer_map_and_the_offset_share():
    """A test person whose active part is the template time-warped, in their own metres (a
    per-frame size and rest): the phase oracle answers it exactly; the offset oracles take the
    residual's mean out; a constant offset is all offset (share 1), a zero-mean residual has
    share 0."""
    from interaction_learning.features import AMap
    from studies.strangers_ceiling import offset_sums, trial_answers
    rng = np.random.default_rng(2)
    T, J, sl = 30, 4, slice(5, 25)
    L = sl.stop - sl.start
    template = np.cumsum(rng.normal(0, 0.05, (L, 3 * J)), axis=0)
    back = AMap(rng.uniform(0.8, 1.2, (T, 1)), rng.normal(0, 0.3, (T, 3 * J)))
    w = np.sort(rng.integers(0, L, size=L))
    An = np.zeros((T, 3 * J))
    An[sl] = template[w]
    A = back(An)
    mean_f = np.zeros((T, 3 * J))
    ans = trial_answers(A, sl, mean_f, template, back)
    np.testing.assert_allclose(ans["course+dtw"][sl], A[sl], atol=1e-12)
    np.testing.assert_allclose(ans["course+dtw+offset"][sl], A[sl], atol=1e-12)
    shifted = A + np.tile([0.1, -0.05, 0.02], J)
    ans = trial_answers(shifted, sl, mean_f, template, back)
    for o in ("mean", "course+dtw"):       # the offset oracle: the residual's mean taken out
        r, r_off = shifted[sl] - ans[o][sl], shifted[sl] - ans[o + "+offset"][sl]
        np.testing.assert_allclose(r_off.mean(axis=0), 0.0, atol=1e-12)
        np.testing.assert_allclose(r_off, r - r.mean(axis=0), atol=1e-12)
    sq, off = offset_sums(shifted, A, sl)
    np.testing.assert_allclose(off, sq)
    zero_mean = A.copy()
    zero_mean[sl] += rng.normal(0, 0.05, (L, 3 * J))
    zero_mean[sl] -= (zero_mean[sl] - A[sl]).mean(axis=0)
    sq, off = offset_sums(zero_mean, A, sl)
    assert np.all(sq > 0) and np.allclose(off, 0.0, atol=1e-9)


def test_mean_posture_is_the_protocols_on_a_slice_of_swap():
    """On a slice of the NuiSI swap set (three repetitions per interaction and role), the
    study's mean posture equals the protocol's run of ``mean`` (its run_one, default
    configuration) overall and per interaction; every oracle gains over it in the order it
    must (each adds information to the one before), and the offset shares are shares."""
    shared = shared_path("mocap", "nuisi")
    from studies import strangers_ceiling as sc
    from studies import strangers_protocol as sp
    trials, group_by = sp.load_set("swap", str(shared.parent.parent), 0, lambda s: None)
    seen, keep = {}, []
    for t in trials:
        key = (t.group, t.behavior)
        seen[key] = seen.get(key, 0) + 1
        if seen[key] <= 3:
            keep.append(t)
    assert len(keep) == 30
    names = sp.joint_names(keep)
    res = sc.ceiling(keep, group_by, names, say=lambda s: None)
    proto = sp.run_one("swap", keep, group_by, sc.default_config(sp), ["mean"], lambda s: None)
    assert res["methods"]["mean"]["rmse_cm"] == pytest.approx(proto["methods"]["mean"]["rmse_cm"],
                                                              rel=1e-12)
    for b in res["behaviors"]:
        assert res["per_behavior"]["mean"][b]["rmse_cm"] == pytest.approx(
            proto["per_behavior"]["mean"][b]["rmse_cm"], rel=1e-12)
    np.testing.assert_allclose(res["methods"]["mean"]["joint_rmse_cm"],
                               proto["methods"]["mean"]["joint_rmse_cm"], rtol=1e-12)
    r = {o: res["methods"][o]["rmse_cm"] for o in sc.ORACLES}
    assert r["course+dtw+offset"] < r["course+dtw"] <= r["course+dtw2"] <= r["course"]
    assert r["mean+offset"] < r["mean"]
    shares = res["offset_share"]["joints"]
    assert all(0.0 <= s <= 1.0 for s in shares)
    g = sc.joint_groups(names[0])
    assert len(g["hands"]) == 2 and len(g["elbows"]) == 2
    sums = res["offset_share"]["sums"]
    assert 0.0 < sc.share_of(sums, g["hands"]) < 1.0
    # the share is what the offset oracle removes from the mean posture's squared error
    sq, off = np.asarray(sums)
    n = sum((t.active_slice().stop - t.active_slice().start) * len(names[0]) for t in keep)
    assert r["mean+offset"] ** 2 == pytest.approx((sq.sum() - off.sum()) / n, rel=1e-9)


def test_bounded_alignment_is_the_best_map_with_bounded_steps():
    from studies.strangers_ceiling import monotone_align
    rng = np.random.default_rng(3)
    for step in (0, 1, 2):
        for _ in range(10):
            cost = rng.random((5, 6))
            idx = monotone_align(cost, step)
            assert np.all((np.diff(idx) >= 0) & (np.diff(idx) <= step))
            brute = min(sum(cost[t, i] for t, i in enumerate(m))
                        for m in itertools.product(range(6), repeat=5)
                        if all(0 <= b - a <= step for a, b in zip(m, m[1:])))
            assert cost[np.arange(5), idx].sum() == pytest.approx(brute, abs=1e-12)
    with pytest.raises(ValueError, match="max_step"):
        monotone_align(np.zeros((2, 2)), -1)


def test_told_equals_the_protocols_model_when_there_is_one_interaction():
    """With one interaction, recognition cannot be wrong: the model told the interaction (fitted
    as evaluated, idle joints held, mapped back) must score what the protocol scores for it."""
    shared = shared_path("mocap", "nuisi")
    from studies import strangers_ceiling as sc
    from studies import strangers_protocol as sp
    trials, group_by = sp.load_set("swap", str(shared.parent.parent), 0, lambda s: None)
    keep = [t for g in ("partner=1", "partner=2")
            for t in [t for t in trials if t.behavior == "handshake" and t.group == g][:6]]
    assert len(keep) == 12
    names = sp.joint_names(keep)
    res = sc.ceiling(keep, group_by, names, say=lambda s: None, told=["pm_im"])
    proto = sp.run_one("swap", keep, group_by, sc.default_config(sp), ["pm_im"], lambda s: None)
    assert res["methods"]["pm_im/told"]["rmse_cm"] == pytest.approx(
        proto["methods"]["pm_im"]["rmse_cm"], rel=1e-9)


def test_the_command_names_missing_data(tmp_path, capsys):
    from studies.strangers_ceiling import main
    assert main(["--shared", str(tmp_path)]) == 2
    assert f"{tmp_path}/mocap is absent" in capsys.readouterr().err


def test_the_protocol_exports_the_pseudo_pairs_as_the_judged_files(tmp_path):
    """strangers_protocol --export: one interchange file per pseudo-pair trial, in one world
    frame, with its pair as group and its active part, which import_skeletons --format npz
    reads back to the trial the protocol scores."""
    shared = shared_path("mocap", "nuisi")
    from studies import strangers_protocol as sp
    from interaction_learning.importers import interchange
    assert sp.main(["--shared", str(shared.parent.parent), "--sets", "pairs",
                    "--export", str(tmp_path)]) == 0
    files = sorted((tmp_path / "pairs").glob("*.npz"))
    assert len(files) == 100
    trials, _ = sp.load_set("pairs", str(shared.parent.parent), 0, lambda s: None)
    by_name = {t.name.replace("@", "_"): t for t in trials}
    rec, = interchange.load(files[0])
    t = by_name[files[0].stem]
    assert rec.shared_frame and rec.group == t.group and tuple(rec.active) == tuple(t.active)
    assert rec.partner.shape[1] == 8 and rec.behavior == t.behavior
