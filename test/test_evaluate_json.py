"""evaluate --json: the per-joint RMSE and, per interaction and per joint, each method's gain
over the mean posture, next to the keys it always had."""
import json

import numpy as np
import pytest

from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs

RATE = 10.0


def _bags(folder):
    """Six trials of two behaviours by three pairs, both people in one world frame."""
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.importers import PairRecording as Rec
    for k, (A, B) in enumerate(contact_pairs((0.75, 0.9, 1.05, 1.2, 0.82, 0.97))):
        beh = "lift" if k % 2 else "meet"
        if k % 2:
            A = A.copy()
            A[:, 3, 2] += 0.15 * np.sin(np.linspace(0, np.pi, len(A)))
        write_trial_bag(folder / f"t{k}", Rec(B, A, CONTACT_JOINTS, CONTACT_JOINTS, beh,
                                              f"pair{k // 2}", (3, len(A)),
                                              np.arange(len(A)) / RATE, RATE))


def _mean_posture_by_hand(folder):
    """The mean posture's per-joint RMSE (cm), leave-one-pair-out, overall and per behaviour,
    from the bags' body-frame features: {"all" | behaviour: (J,)}."""
    from interaction_learning.bagio import find_bags, read_demonstration_bag
    trials = []
    for bag in find_bags([folder]):
        d = read_demonstration_bag(bag)
        t, A, _ = d.aligned_features(RATE, "positions")
        s, e = d.active_frames(t)
        trials.append((d.behavior, d.info["group"], A, slice(s, e)))
    sq, n = {}, {}
    for group in sorted({g for _, g, _, _ in trials}):
        mean = np.concatenate([A for _, g, A, _ in trials if g != group]).mean(axis=0)
        for beh, g, A, act in trials:
            if g != group:
                continue
            d2 = (((A[act] - mean) * 100.0).reshape(len(A[act]), -1, 3) ** 2).sum(axis=2)
            for key in ("all", beh):
                sq[key] = sq.get(key, 0.0) + d2.sum(axis=0)
                n[key] = n.get(key, 0) + len(d2)
    return {k: np.sqrt(sq[k] / n[k]) for k in sq}


def test_json_has_per_joint_rmse_and_gains_over_the_mean_posture(tmp_path):
    from interaction_learning.cli import evaluate as cli
    _bags(tmp_path / "b")
    path = tmp_path / "e.json"
    assert cli.main([str(tmp_path / "b"), "--features", "positions", "--group-by", "group",
                     "--methods", "ridge", "mean", "--tau", "3", "--no-rest-relative",
                     "--no-size-normalised", "--json", str(path), "--quiet"]) == 0
    out = json.loads(path.read_text())
    # the shape it always had: the new figures live inside each method's entry
    assert set(out) == {"methods", "folds"}
    assert set(out["methods"]) == {"ridge", "mean"} and len(out["folds"]) == 3
    joints = list(CONTACT_JOINTS)
    for s in out["methods"].values():
        assert {"rmse_cm", "recognition", "decision_s", "joint_rmse_cm", "per_behavior"} <= set(s)
        # per joint, by name; their squares pool to the total
        assert list(s["joint_rmse_cm"]) == joints
        assert np.mean(np.square(list(s["joint_rmse_cm"].values()))) == pytest.approx(s["rmse_cm"] ** 2)
    # the values: the mean posture's per-joint RMSE recomputed from the bags by hand
    want = _mean_posture_by_hand(tmp_path / "b")
    mean = out["methods"]["mean"]
    np.testing.assert_allclose([mean["joint_rmse_cm"][j] for j in joints], want["all"], rtol=1e-9)
    assert set(mean["per_behavior"]) == {"lift", "meet"}
    for beh in ("lift", "meet"):
        np.testing.assert_allclose([mean["per_behavior"][beh]["joint_rmse_cm"][j] for j in joints],
                                   want[beh], rtol=1e-9)
    # the gains: the mean posture's RMSE minus the method's, overall / per behaviour / per joint
    assert "gain_over_mean" not in mean
    ridge = out["methods"]["ridge"]
    gains = ridge["gain_over_mean"]
    assert set(gains) == {"all", "lift", "meet"}
    for key in ("all", "lift", "meet"):
        s = ridge if key == "all" else ridge["per_behavior"][key]
        ref = mean if key == "all" else mean["per_behavior"][key]
        g = gains[key]
        assert g["rmse_cm"] == pytest.approx(ref["rmse_cm"] - s["rmse_cm"])
        assert g["ratio"] == pytest.approx(s["rmse_cm"] / ref["rmse_cm"])
        assert list(g["joint_rmse_cm"]) == joints
        for j in joints:
            assert g["joint_rmse_cm"][j] == pytest.approx(ref["joint_rmse_cm"][j] - s["joint_rmse_cm"][j])
    # the moving hand is where ridge, which sees the partner, gains over the mean posture
    assert gains["all"]["joint_rmse_cm"]["right_hand"] > 1.0


def test_no_gains_without_the_mean_posture(tmp_path):
    from interaction_learning.cli import evaluate as cli
    _bags(tmp_path / "b")
    path = tmp_path / "e.json"
    assert cli.main([str(tmp_path / "b"), "--features", "positions", "--group-by", "group",
                     "--methods", "ridge", "--tau", "3", "--json", str(path), "--quiet"]) == 0
    out = json.loads(path.read_text())
    assert "gain_over_mean" not in out["methods"]["ridge"]
    assert len(out["methods"]["ridge"]["joint_rmse_cm"]) == 4
