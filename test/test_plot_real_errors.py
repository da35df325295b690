"""studies.plot_real_errors: the free-arm floors, the phase oracle, and the figure from an
evaluate_real JSON on the real NuiSI recordings (skipped without ../shared)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, SHARED, shared_path

STUDY = [sys.executable, "-m", "studies.plot_real_errors"]


def _module():
    from studies import plot_real_errors
    return plot_real_errors


def test_floor_is_the_joint_sets_share_of_the_total():
    pre = _module()
    r = np.array([3.0, 4.0, 0.0, 0.0])
    assert pre.floor_rmse(r, [0, 1]) == pytest.approx(np.sqrt(25 / 4))
    assert pre.floor_rmse(r, range(4)) == pytest.approx(np.sqrt(np.mean(r ** 2)))


def test_phase_oracle_leaves_the_repetition_out():
    pre = _module()
    t = np.linspace(0, 1, 11)
    base = np.stack([np.sin(np.pi * t), 0 * t, t], 1)[:, None, :]          # (T, 1, 3) m
    same = {"x": [base.copy(), base.copy(), base.copy()]}
    np.testing.assert_allclose(pre.phase_oracle(same), [0.0], atol=1e-9)
    # two repetitions, one shifted up 10 cm: each is predicted by the other, 10 cm off
    up = base + np.array([0, 0, 0.1])
    np.testing.assert_allclose(pre.phase_oracle({"x": [base, up]}), [10.0], rtol=1e-9)
    # a different length is compared at the same normalised time
    long = np.stack([np.sin(np.pi * np.linspace(0, 1, 31)), 0 * np.linspace(0, 1, 31),
                     np.linspace(0, 1, 31)], 1)[:, None, :]
    assert pre.phase_oracle({"x": [base, long]})[0] < 1.0        # interpolation only (1 m swing)
    with pytest.raises(ValueError, match="at least two"):
        pre.phase_oracle({"x": [base]})


def test_figure_and_bounds_on_nuisi(tmp_path):
    shared_path("mocap", "nuisi", "v1")
    joints = ["head", "neck", "torso", "waist", "left_shoulder", "left_elbow", "left_hand",
              "right_shoulder", "right_elbow", "right_hand"]
    jr = {"gmr": [3, 3, 3, 3, 4, 12, 24, 4, 8, 14], "hmm_ppca_im": [3, 3, 3, 3, 4, 13, 22, 4, 7, 13]}
    res = {"joints": joints, "methods": {
        m: {"rmse_cm": float(np.sqrt(np.mean(np.square(v)))), "joint_rmse_cm": v}
        for m, v in jr.items()}}
    (tmp_path / "r.json").write_text(json.dumps(res))
    out = tmp_path / "f.png"
    p = subprocess.run([*STUDY, "--json", str(tmp_path / "r.json"),
                        "--shared", str(SHARED), "--out", str(out)],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size < 150_000
    best_free = np.sqrt((4 ** 2 + 12 ** 2 + 22 ** 2) / 10)      # per joint, the best method
    assert f"best free arm of any method {best_free:.2f} cm" in p.stdout
    assert "target: 0.85 x gmr" in p.stdout
    # the phase oracle on the real data: the free arm alone is most of the target
    oracle = float(p.stdout.split("phase oracle's free arm ")[1].split()[0])
    assert 5.0 < oracle < 10.0


def test_bad_json_is_one_line(tmp_path):
    (tmp_path / "r.json").write_text(json.dumps({"methods": {"gmr": {"rmse_cm": 1.0}}}))
    p = subprocess.run([*STUDY, "--json", str(tmp_path / "r.json"),
                        "--shared", str(tmp_path), "--out", str(tmp_path / "f.png")],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert p.stderr.startswith("plot_real_errors: error:") and len(p.stderr.splitlines()) == 1
