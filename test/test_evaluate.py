"""evaluate: leave-one-trial-out with baselines, on sample bags and on a real recording."""
import json
import subprocess

import numpy as np
import pytest

from conftest import INSTALL, REPO, shared_path
from interaction_learning.evaluation import NearestNeighbourIM, RidgeIM, onset_index, recognition

EXE = INSTALL / "interaction_learning" / "lib" / "interaction_learning"


def test_baselines_fit_the_embedding():
    rng = np.random.default_rng(0)
    B = np.cumsum(rng.normal(size=(80, 3)), axis=0)
    A = np.stack([B[:, 0] - np.roll(B[:, 1], 2), B[:, 2]], axis=1)
    nn = NearestNeighbourIM(tau=2).fit([(A, B)])
    np.testing.assert_allclose(nn.predict(B), A[2:])          # its own training data: exact
    ridge = RidgeIM(tau=3, alpha=1e-6).fit([(A, B)])
    assert np.sqrt(np.mean((ridge.predict(B) - A[3:]) ** 2)) < 1e-3   # A is linear in the window


def test_onset_and_recognition():
    B = np.zeros((20, 2))
    B[7:, 0] = 1.0
    assert onset_index(B, 0.2) == 7
    r = recognition([0, 0, 1, 1, 0, 0, 0], ["a", "b"], "a", onset=2, warmup=0, rate=10.0)
    assert r["accuracy"] == pytest.approx(3 / 5) and r["decision_s"] == pytest.approx(0.2)


def test_evaluate_on_sample_bags(tmp_path, installed_env):
    out = subprocess.run([str(EXE / "evaluate"), REPO / "bags" / "high_five", REPO / "bags" / "handover",
                          "--states", "8", "--tau", "10", "--json", tmp_path / "e.json",
                          "--csv", tmp_path / "e.csv", "--quiet"],
                         capture_output=True, text=True, timeout=600, env=installed_env)
    assert out.returncode == 0, out.stderr
    assert "Leave-one-trial-out over 8 trials of 2 behaviours" in out.stdout
    res = json.loads((tmp_path / "e.json").read_text())
    s = res["summary"]
    assert set(s) == {"ppca_im", "pm_im", "nn", "ridge"}
    for algo in ("ppca_im", "pm_im"):
        assert s[algo]["trials"] == 8
        assert s[algo]["rmse_rad"] < 0.06 and s[algo]["wrist_error_cm"] < 6.0
        assert s[algo]["recognition_accuracy"] > 0.9
    assert len((tmp_path / "e.csv").read_text().splitlines()) == 1 + 8 * 4


def test_evaluate_on_real_recording(tmp_path, installed_env):
    a = shared_path("mocap", "cmu", "18_01.bvh")
    b = shared_path("mocap", "cmu", "19_01.bvh")
    subprocess.run([str(EXE / "bvh_to_bag"), a, b, "--behavior", "shake_hands", "--out", tmp_path / "cmu",
                    "--skip-frames", "1"], check=True, capture_output=True, env=installed_env)
    out = subprocess.run([str(EXE / "evaluate"), tmp_path / "cmu", "--tau", "3", "--states", "4",
                          "--split", "2", "--cm-per-unit", "5.64", "--json", tmp_path / "e.json"],
                         capture_output=True, text=True, timeout=600, env=installed_env)
    assert out.returncode == 0, out.stderr
    assert "cut into 2 segments" in out.stdout
    s = json.loads((tmp_path / "e.json").read_text())["summary"]
    assert all(np.isfinite(v["rmse_rad"]) for v in s.values())
