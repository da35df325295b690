"""NuiSI registered into one shared frame (issue 20's development proxy with real hand contact):
the yaw-only Kabsch, the round trip of a known transform, the registered recordings' contact /
facing / distance figures, the swap-split interchange files and the import CLI."""
import dataclasses
import json
import subprocess

import numpy as np
import pytest

from conftest import INSTALL, shared_path
from interaction_learning.bagio import read_demonstration_bag
from interaction_learning.importers import RecordingError, interchange, nuisi
from interaction_learning.importers import nuisi_register as nr

EXE = INSTALL / "interaction_learning" / "lib" / "interaction_learning"
RH = nuisi.JOINTS.index("right_hand")


def _recording(name):
    if name == "rocket":
        return nuisi.load_v2(shared_path("mocap", "nuisi", "v2"))
    return nuisi.load_v1_pair(shared_path("mocap", "nuisi", "v1"), name)


def test_yaw_kabsch_recovers_a_rotation_about_z_exactly():
    rng = np.random.default_rng(0)
    Q = rng.normal(size=(20, 3))
    for yaw in (0.3, -2.0, np.pi):
        t = np.array([0.5, -1.0, 0.2])
        y, tt = nr.yaw_kabsch(Q @ nr.yaw_matrix(yaw).T + t, Q)
        assert abs(np.angle(np.exp(1j * (y - yaw)))) < 1e-12
        np.testing.assert_allclose(tt, t, atol=1e-12)


@pytest.mark.parametrize("name", ["handshake2", "rocket"])
def test_registration_round_trip_of_a_known_partner_move(name):
    """Person 2 moved by a known yaw + translation in their own frame: the fit undoes it (the
    registered positions are the same; measured: 1e-15 m on all four recordings, any yaw)."""
    trials = _recording(name)
    ref, regs = nr.register_trials(trials)
    (r0,) = regs.values()
    for yaw_deg, t in ((40, (0.3, -0.5, 0.1)), (-120, (1.0, 2.0, -0.2))):
        R = nr.yaw_matrix(np.radians(yaw_deg))
        moved = [dataclasses.replace(x, controlled=x.controlled @ R.T + np.array(t)) for x in trials]
        out, regs = nr.register_trials(moved)
        (r,) = regs.values()
        assert abs(np.degrees(np.angle(np.exp(1j * (r.yaw - r0.yaw + np.radians(yaw_deg)))))) < 1e-6
        for a, b in zip(out, ref):
            np.testing.assert_allclose(a.controlled, b.controlled, atol=1e-9)
            np.testing.assert_array_equal(a.partner, b.partner)     # person 1 stays put
            assert a.shared_frame and a.source["shared_frame"] == "registered"


@pytest.mark.parametrize("name", nr.INTERACTIONS)
def test_registered_hands_meet_and_torsos_face_each_other(name):
    """What the fit does not constrain: the torsos 0.5-1.5 m apart, standing on one floor, facing
    each other at rest (before each repetition), the contact-points-only yaw within 3 of its
    bootstrap sd of the fitted (facing) yaw (measured 0.4-2.6 sd, 10-25 deg); the hands within
    10 cm at the contact moment of nearly every repetition."""
    trials, regs = nr.register_trials(_recording(name))
    (r,) = regs.values()
    assert r.used.mean() >= 0.9
    d = r.as_dict()
    assert d["residual_cm_median"] < 5.0, r.summary()
    assert np.mean(r.residual_cm < 10.0) >= 0.9
    assert np.median(r.facing_deg) > 170.0 and d["facing_rest_deg_median"] > 160.0, r.summary()
    assert np.all((r.torso_distance_m > 0.5) & (r.torso_distance_m < 1.5)), r.summary()
    gap = abs(np.degrees(np.angle(np.exp(1j * np.radians(d["yaw_contact_deg"] - d["yaw_deg"])))))
    assert gap < max(3.0 * d["yaw_contact_sd_deg"], 15.0), r.summary()
    # z = 0 is the floor estimated under person 1; person 2's own estimate agrees (measured 4-7 cm)
    assert abs(d["floor_gap_cm"]) < 10.0, r.summary()
    waist = nuisi.JOINTS.index("waist")
    for t in trials:
        for p in (t.partner, t.controlled):
            assert 0.7 < np.median(p[:, waist, 2]) < 1.1
    closest = [np.linalg.norm(t.partner[slice(*t.active), RH] - t.controlled[slice(*t.active), RH],
                              axis=1).min() for t in trials]
    assert np.mean(np.array(closest) < 0.10) >= 0.9


def test_a_frame_transferred_from_the_other_recordings_still_meets_the_hands():
    """NuiSI v1's recordings share their sensors: each contact recording registered with the
    frame of the other two (leave-one-recording-out, so its own contact moments are not used)
    still puts the hands within 10 cm at the closest frame of nearly every repetition (measured
    median gap 5.3-5.8 cm), one floor (3-6 cm), facing at rest (167-173 deg); the wave, which
    has no contact, gets the frame of all three (torsos 1.04 m apart, facing 174 deg at rest)."""
    root = shared_path("mocap", "nuisi")
    trials, regs = nr.load_registered(root, nr.INTERACTIONS[:3] + ("wave1",), registration="others")
    for name in nr.INTERACTIONS[:3]:
        d = regs[name].as_dict()
        assert d["yaw_from"] == "transfer" and f"v1:{name}" not in d["from"] and len(d["from"]) == 2
        assert d["residual_cm_median"] < 8.0 and np.mean(regs[name].residual_cm < 10.0) >= 0.9, d
        assert abs(d["floor_gap_cm"]) < 10 and d["facing_rest_deg_median"] > 160, d
    w = regs["wave1"].as_dict()
    assert w["yaw_from"] == "transfer" and len(w["from"]) == 3 and w["residual_cm_median"] is None
    assert 0.5 < w["torso_distance_m_median"] < 1.5 and w["facing_rest_deg_median"] > 160, w
    assert abs(w["floor_gap_cm"]) < 10
    assert {t.behavior for t in trials} == {"fistbump", "handshake", "highfive", "wave"}
    assert all(t.shared_frame for t in trials)
    json.dumps(w)       # None, not NaN, where nothing was measured: valid JSON


def test_registration_refuses_the_wave_and_other_formats():
    wave = nuisi.load_v1_pair(shared_path("mocap", "nuisi", "v1"), "wave1")
    with pytest.raises(RecordingError, match=r"v1:wave1: behaviour 'wave' has no contact"):
        nr.register_trials(wave)
    other = [dataclasses.replace(wave[0], source={"format": "kth"})]
    with pytest.raises(RecordingError, match="not a NuiSI trial"):
        nr.register_trials(other)


def test_swap_npz_are_shared_frame_role_groups(tmp_path):
    trials, regs = nr.swap_trials(shared_path("mocap", "nuisi"), ["fistbump1"])
    assert sorted({t.group for t in trials}) == ["partner=1", "partner=2"]
    one = {t.source["repetition_group"]: t for t in trials if t.group == "partner=1"}
    two = {t.source["repetition_group"]: t for t in trials if t.group == "partner=2"}
    assert one.keys() == two.keys()
    for k in one:     # the same shared frame whichever person is observed
        np.testing.assert_allclose(one[k].partner, two[k].controlled, atol=1e-12)
    paths = nr.write_swap_npz(tmp_path, trials)
    a = interchange.read(paths[0])
    assert a["shared_frame"] is True and a["group"] in ("partner=1", "partner=2")
    assert paths[0].endswith("fistbump1-r00@partner=1.npz")


def run(*args):
    return subprocess.run([str(EXE / "import_skeletons"), *map(str, args)], capture_output=True,
                          text=True, timeout=120)


def test_import_cli_register_shared_frame(tmp_path):
    src = shared_path("mocap", "nuisi", "v1", "fistbump1_agent1.npz")
    wave = shared_path("mocap", "nuisi", "v1", "wave1_agent2.npz")
    r = run(src, wave, "--format", "nuisi-v1", "--register-shared-frame", "--out", tmp_path / "fb")
    assert r.returncode == 0, r.stderr
    assert "[import] registered v1:fistbump1: yaw" in r.stdout
    assert "[import] registered v1:wave1: yaw" in r.stdout and "from transfer of v1:fistbump1" in r.stdout
    w = read_demonstration_bag(tmp_path / "fb" / "wave1-r00")
    assert w.info["shared_frame"] is True and w.info["source"]["registration"]["yaw_from"] == "transfer"
    d = read_demonstration_bag(tmp_path / "fb" / "fistbump1-r00")
    reg = d.info["source"]["registration"]
    assert d.info["shared_frame"] is True and d.info["source"]["shared_frame"] == "registered"
    assert reg["yaw_from"] == "facing" and reg["residual_cm_median"] < 5.0
    assert 0.5 < reg["torso_distance_m_median"] < 1.5 and abs(reg["floor_gap_cm"]) < 10
    _, A, B = d.aligned_positions(10.0)
    hands = np.linalg.norm(A[:, RH] - B[:, RH], axis=1)
    assert hands.min() < 0.05
    # one-line errors: a format it does not apply to, a recording without contact
    for argv, msg in (((src, "--format", "npz"), "--register-shared-frame is for the NuiSI formats"),
                      ((shared_path("mocap", "nuisi", "v1", "wave1_agent1.npz"), "--format",
                        "nuisi-v1"), "v1:wave1: behaviour 'wave' has no contact to register on and no "
                                     "recording with contact from the same sensors")):
        r = run(*argv, "--register-shared-frame", "--out", tmp_path / "x")
        assert r.returncode == 2 and msg in r.stderr
        assert r.stderr.strip().count("\n") == 0, r.stderr
    assert not (tmp_path / "x").exists()
    man = json.loads((tmp_path / "fb" / "manifest.json").read_text())
    assert len(man["bags"]) == 12 + 27


def test_contact_real_script_runs_the_swap_split_on_registered_bags(tmp_path):
    """The script's pipeline (swap .npz -> import_skeletons --format npz -> evaluate --contact)
    on the fist bump: 136 contact frames in 24 test trials; the contact model reaches where the
    plain model does not (measured pm_im 3 % -> 93 %)."""
    from studies import contact_real as mod
    shared = shared_path("mocap", "nuisi").parents[1]
    out = tmp_path / "r.json"
    assert mod.main(["--shared", str(shared), "--interactions", "fistbump1", "--methods", "pm_im",
                     "--json", str(out), "--quiet", "--work", str(tmp_path / "w")]) == 0
    res = json.loads(out.read_text())
    assert res["registration"]["fistbump1"]["yaw_from"] == "facing"
    plain, contact = (res["results"]["fistbump1"][v]["pm_im"] for v in ("plain", "contact"))
    assert plain["contact"]["frames"] == contact["contact"]["frames"] == 136
    assert plain["contact"]["episodes"] == 24
    assert contact["contact"]["reach_rate"] > 0.6 and plain["contact"]["reach_rate"] < 0.3
    assert len(list((tmp_path / "w" / "bags" / "fistbump1").glob("partner=*"))) == 24
