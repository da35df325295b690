"""The main job, shortened (three behaviours, three replays incl. a kneeling defence on the
free-standing NAO): every stage produces output."""
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO


@pytest.mark.slow
def test_main_job_quick(tmp_path, installed_env):
    out = subprocess.run([sys.executable, str(REPO / "scripts" / "main_job.py"), "--quick",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=600,
                         env=installed_env)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert "report:" in out.stdout
    s = json.loads((tmp_path / "report" / "summary.json").read_text())
    # Every stage produced output.
    for r in s["trials"]:
        assert r["observations"] == 50 and r["responses"] == 50, r
        assert r["rmse_rad"] < 0.06, r
        assert r["recognition"] == 1.0, r
    assert s["commands"] > 80 and s["joint_states"] > 100
    # The NAO's wrist lag behind the demonstrator (issue 22; without lead and lookahead: 160-280 ms measured)
    # and the delay budget delay_monitor published.
    # With the default lead (0.15 s) and lookahead (0.08 s) the wrist may also lead a little.
    assert s["lead_s"] == 0.15 and s["lookahead"] == "0.08", (s["lead_s"], s["lookahead"])
    assert all(-300 < r["wrist_lag_ms"] < 500 and r["wrist_lag_corr"] > 0.8 for r in s["trials"]), s["trials"]
    assert 0 < s["delay_budget"]["tracking_lag_s"] < 0.6 and -300 < s["wrist_lag_ms_median"] < 500
    p50_resp, p99_resp = s["latency_observation_to_response_ms_p50_p99"]
    p50_cmd, _ = s["latency_observation_to_nao_command_ms_p50_p99"]
    assert 0 < p50_resp < 50 and 0 < p50_cmd < 100
    # The free-standing NAO (floating base on the floor) replayed a kneeling defence too and stood.
    assert any(r["behavior"] == "kick_left_low" for r in s["trials"])
    for r in s["trials"]:
        assert r["floating"] is True and r["fell"] is False, r
        assert r["min_support_margin_cm"] > 0.5 and r["foot_slip_cm"] < 2.0, r
        assert 0 <= r["hand_error_cm"] < 6.0, r
    assert s["balance_replay"] and not any(r["fell"] for r in s["balance_replay"])
    assert len(s["balance_tradeoff"]) >= 2
    # Generalisation: PPCA-IM follows the unseen centre punch better than PM-IM (paper Fig. 7).
    gen = s["generalisation_wrist_height_rms_cm"]
    assert gen["PPCA-IM"] < gen["PM-IM"] and gen["PPCA-IM"] < 8.0
    # The figures exist and are real images.
    from PIL import Image
    figs = [s["figures"][k] for k in ("latent", "runtime", "generalisation", "likelihoods", "balance_tradeoff")]
    figs += s["figures"]["snapshots"]
    assert len(figs) == 8
    # the contact model through the ROS graph (issue 20): the KTH giver in front of nao_sim
    if not s["contact_graph"].startswith("skipped"):
        figs.append(s["figures"]["contact_graph"])
        assert "contact frames: NAO hand within 3 cm" in s["contact_graph"] and "fell False" in s["contact_graph"]
    for f in figs:
        img = np.asarray(Image.open(f).convert("L"), dtype=float)
        assert img.shape[0] > 200 and img.shape[1] > 300 and img.std() > 10, f
    html = (tmp_path / "report" / "index.html").read_text()
    assert all(f.split("/")[-1] in html for f in figs)
    # The recording is a standard bag with the pipeline's topics.
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / "pipeline_bag") as r:
        topics = {c.topic for c in r.connections}
    assert {"/interaction/response", "/nao/joint_commands", "/nao/joint_states", "/nao/odom"} <= topics
