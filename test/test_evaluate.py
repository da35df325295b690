"""evaluate: the harness (splits, active-only metrics, recognition, decision time, failures) and
the CLI on sample bags and on the real CMU handshake with default flags."""
import json
import subprocess

import numpy as np
import pytest

from conftest import INSTALL, REPO, shared_path
from interaction_learning.evaluation import (Trial, evaluate, make_splits, method_names,
                                             recognition, trial_errors)

EXE = INSTALL / "interaction_learning" / "lib" / "interaction_learning"


def _trials(rng, n=3, T=30, kinds=("up", "down")):
    """Two behaviours of 2 joints (positions, metres); A mirrors B with a lag."""
    out = []
    for k, kind in enumerate(kinds):
        for i in range(n):
            z = np.linspace(0, 1, T)
            s = (1 if kind == "up" else -1) * np.sin(np.pi * z)
            B = np.stack([s, 0 * z, z, 0 * z, s, 0.5 * z], 1) * 0.3 + rng.normal(0, 0.003, (T, 6))
            A = np.vstack([B[:1], B[:-1]]) * 0.8
            out.append(Trial(kind, A, B, f"{kind}{i}", f"g{i}", (5, T - 5)))
    return out


def test_splits_leave_one_trial_or_group_out():
    tr = _trials(np.random.default_rng(0))
    loto = make_splits(tr)
    assert len(loto) == 6 and all(len(te) == 1 and i not in trn for _, te, trn in loto for i in te)
    logo = make_splits(tr, "group")
    assert [f for f, _, _ in logo] == ["g0", "g1", "g2"]
    assert logo[0][1] == [0, 3] and logo[0][2] == [1, 2, 4, 5]


def test_metrics_only_inside_active_and_in_cm():
    T = 10
    A = np.zeros((T, 6))
    pred = A.copy()
    pred[:2] = 5.0                    # outside active: ignored
    pred[2:8, 0] = 0.03               # joint 0 off by 3 cm, joint 1 exact
    e = trial_errors(pred, Trial("x", A, A, active=(2, 8)), "positions")
    assert e["n_cm"] == 12 and np.sqrt(e["sq_cm"] / e["n_cm"]) == pytest.approx(3 / np.sqrt(2))
    assert e["n_frames"] == 6 and np.allclose(e["sq_cm_joint"], [6 * 9.0, 0.0])


def test_per_joint_rmse_pools_to_the_total():
    res = evaluate(_trials(np.random.default_rng(3)), ["mean", "ridge"], group_by="group")
    for m in ("mean", "ridge"):
        s = res["methods"][m]
        jr = np.asarray(s["joint_rmse_cm"])
        assert jr.shape == (2,) and np.all(jr > 0)
        assert np.sqrt(np.mean(jr ** 2)) == pytest.approx(s["rmse_cm"], rel=1e-12)
        per_b = [res["per_behavior"][m][b]["joint_rmse_cm"] for b in ("down", "up")]
        assert all(len(v) == 2 for v in per_b)


def test_recognition_and_decision_time():
    names = ["a", "b"]
    r = recognition([1, 1, 0, 1, 0, 0, 0, 1], names, "a", slice(1, 7), rate=10.0)
    assert (r["correct"], r["frames"]) == (4, 6)
    assert r["decision_s"] == pytest.approx(0.3) and r["decided"]     # stays right from frame 4
    never = recognition([0, 0, 1], names, "a", slice(0, 3), rate=10.0)
    assert never["decision_s"] == pytest.approx(0.3) and not never["decided"]  # the active length
    right = recognition([0, 0, 0], names, "a", slice(0, 3), rate=10.0)
    assert right["decision_s"] == 0.0


def test_evaluate_baselines_on_identical_splits_and_reports_bad_trials():
    rng = np.random.default_rng(1)
    tr = _trials(rng)
    tr.append(Trial("up", np.zeros((1, 6)), np.zeros((1, 6)), "tiny"))
    tr.append(Trial("up", np.full((9, 6), np.nan), np.zeros((9, 6)), "nan"))
    lines = []
    res = evaluate(tr, ["mean", "ridge", "promp"], features="positions", group_by="group",
                   progress=lines.append, params={"ridge": {"tau": 2}})
    assert any("skipping trial 'tiny'" in s for s in lines)
    assert any("skipping trial 'nan'" in s for s in lines)
    assert [f["fold"] for f in res["folds"]] == ["g0", "g1", "g2"]
    m = res["methods"]
    assert m["ridge"]["rmse_cm"] < 2.0 < m["mean"]["rmse_cm"]
    assert m["mean"]["recognition"] is None and m["mean"]["decision_s"] is None
    assert 0.9 <= m["promp"]["recognition"] <= 1.0
    assert set(res["per_behavior"]["promp"]) == {"up", "down"}
    assert all(f["methods"]["ridge"]["trials"] == 2 for f in res["folds"])


def test_a_failing_method_is_reported_not_raised():
    tr = _trials(np.random.default_rng(2))
    lines = []
    res = evaluate(tr, ["mean", "gmr"], features="positions", progress=lines.append,
                   params={"gmr": {"n_components": 0}})
    assert len(res["errors"]) == 6 and "gmr failed" in " ".join(lines)
    assert res["methods"]["gmr"]["rmse_cm"] is None and res["methods"]["mean"]["trials"] == 6


def test_project_models_are_known_methods():
    names = method_names()
    for n in ("ppca_im", "pm_im", "nn", "ridge", "gmr", "mean", "promp"):
        assert n in names


def test_evaluate_on_sample_bags(tmp_path, installed_env):
    out = subprocess.run([str(EXE / "evaluate"), REPO / "bags" / "high_five", REPO / "bags" / "handover",
                          "--states", "8", "--tau", "10", "--json", tmp_path / "e.json",
                          "--csv", tmp_path / "e.csv", "--quiet"],
                         capture_output=True, text=True, timeout=600, env=installed_env)
    assert out.returncode == 0, out.stderr
    assert "Leave-one-trial-out over 6 trials of 2 behaviours" in out.stdout
    res = json.loads((tmp_path / "e.json").read_text())
    assert set(res) == {"methods", "folds"}
    m = res["methods"]
    assert {"ppca_im", "pm_im", "nn", "ridge", "gmr", "mean", "promp"} <= set(m)
    for name, s in m.items():
        assert {"rmse_cm", "recognition", "decision_s", "rmse_rad", "wrist_cm"} <= set(s)
        assert np.isfinite(s["rmse_cm"])
    for name in ("ppca_im", "pm_im"):
        # Measured with the absolute 1e-2 rad^2 PM-IM floor: pm_im 95.5 %, 0.035 rad; ppca_im
        # 92 %, 0.047 rad. A drop here is a model regression, not noise.
        assert m[name]["recognition"] > 0.85 and m[name]["rmse_rad"] < 0.06, (name, m[name])
    assert m["promp"]["recognition"] > 0.8
    assert m["mean"]["rmse_cm"] > max(m["pm_im"]["rmse_cm"], m["promp"]["rmse_cm"])
    assert len(res["folds"]) == 6
    rows = (tmp_path / "e.csv").read_text().splitlines()
    assert len(rows) == 1 + len(m) * 3                      # all + 2 behaviours per method


def test_evaluate_real_cmu_handshake_with_default_flags(tmp_path, installed_env):
    a = shared_path("mocap", "cmu", "18_01.bvh")
    b = shared_path("mocap", "cmu", "19_01.bvh")
    subprocess.run([str(EXE / "bvh_to_bag"), a, b, "--behavior", "shake_hands", "--out", tmp_path / "cmu",
                    "--skip-frames", "1"], check=True, capture_output=True, env=installed_env)
    out = subprocess.run([str(EXE / "evaluate"), tmp_path / "cmu", "--json", tmp_path / "e.json"],
                         capture_output=True, text=True, timeout=600, env=installed_env)
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr + out.stdout
    assert "cut into 2 segments" in out.stdout
    assert "using" in out.stdout                              # states / tau capped, and said so
    m = json.loads((tmp_path / "e.json").read_text())["methods"]
    assert {"ppca_im", "pm_im", "promp", "ridge"} <= set(m)
    assert all(np.isfinite(v["rmse_rad"]) for v in m.values())


def test_evaluate_cli_errors(tmp_path, installed_env):
    out = subprocess.run([str(EXE / "evaluate"), REPO / "bags" / "handover", "--methods", "nope"],
                         capture_output=True, text=True, timeout=60, env=installed_env)
    assert out.returncode == 2 and "unknown method(s) ['nope']" in out.stderr
    out = subprocess.run([str(EXE / "evaluate"), tmp_path / "absent"],
                         capture_output=True, text=True, timeout=60, env=installed_env)
    assert out.returncode == 2 and "evaluate: error:" in out.stderr and "Traceback" not in out.stderr
