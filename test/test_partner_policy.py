"""Whom the robot answers: the ROS4HRI joint table, the partner policy's hysteresis over real
recorded partners in the detector stand-in's scenes (passer-by, bystander, partner change, id
changes, bad input), without ROS."""
import math

import numpy as np
import pytest

from conftest import shared_path
from interaction_learning import ros4hri
from interaction_learning.hri_scene import Scene, Track, body_pose
from interaction_learning.partner_policy import (HELD, ID_CHANGE, NEAREST, NOBODY, PartnerPolicy,
                                                 robot_frame_points)


def _nuisi_track(interaction="wave1", k=2):
    from interaction_learning.importers import nuisi
    trial = nuisi.load_v1_pair(shared_path("mocap", "nuisi", "v1"), interaction)[k]
    return Track(trial.partner, tuple(trial.partner_joints), trial.times - trial.times[0])


def _run(scene, policy, n=None):
    """The scene's frames through the policy at the stream's times: [(t, decision, bodies)]."""
    out = []
    for k in range(scene.n_frames if n is None else n):
        bodies = scene.frame(k)
        d = policy.update(k * scene.period, {b.id: b.origin for b in bodies})
        out.append((k * scene.period, d, bodies))
    return out


def test_ros4hri_joint_table():
    from interaction_learning.importers import kth, nuisi
    nuisi_links = ros4hri.links_for([j for j in nuisi.JOINTS if j != "torso"])
    assert nuisi_links == ("head", "torso", "body", "l_shoulder", "l_elbow", "l_wrist",
                           "r_shoulder", "r_elbow", "r_wrist")
    with pytest.raises(ValueError, match=r"no frame for the model's partner joints \['torso'\]"):
        ros4hri.links_for(nuisi.JOINTS)
    kth_ok = [s for s in kth.SEGMENTS if s not in ("ab", "chest", "LShoulder", "RShoulder")]
    assert ros4hri.links_for(kth_ok)[-3:] == ("r_shoulder", "r_elbow", "r_wrist")
    assert ros4hri.links_for(["HAND_LEFT", "WRIST_LEFT", "PELVIS"]) == ("l_wrist", "l_wrist", "body")
    assert ros4hri.links_for(["head", "l_wrist"]) == ("head", "l_wrist")
    assert ros4hri.frame_of("body", "abcde") == "body_abcde"
    assert ros4hri.frame_of("l_wrist", "abcde") == "l_wrist_abcde"
    ids, problems = ros4hri.parse_ids(["abcde", "abcde", "", "a/b", "x" * 100] + list("fghijklmnopq"), 10)
    assert ids == ["abcde"] + list("fghijklmn") and len(problems) == 5
    assert any("listed twice" in p for p in problems) and any("only the first 10" in p for p in problems)
    # the human_description proportions: 1.65 m, size unit 0.22 m
    L = ros4hri.segment_lengths()
    assert L["upperarm_length"] == pytest.approx(0.352) and L["forearm_length"] == pytest.approx(0.22)
    legs = ros4hri.standing_legs()
    assert legs["l_ankle"][2] == pytest.approx(-0.22 * 3.5) and legs["r_hip"][1] < 0


def test_arm_angles_point_the_arm():
    # the arm straight forward: pitch 90 deg; bent up at the elbow: elbow 90 deg
    y, p, r, e = ros4hri.arm_joint_angles([0, 0.2, 0], [0.3, 0.2, 0], [0.3, 0.2, 0.25], "l")
    assert p == pytest.approx(math.pi / 2) and e == pytest.approx(math.pi / 2)
    y, p, r, e = ros4hri.arm_joint_angles([0, 0.2, 0], [0, 0.2, -0.3], [0, 0.2, -0.5], "r")
    assert (p, e) == pytest.approx((0.0, 0.0))
    assert ros4hri.arm_joint_angles([0, 0, 0], [0, 0, 0], [1, 0, 0], "l") == (0.0, 0.0, 0.0, 0.0)


def test_scene_places_the_recorded_partner_facing_the_robot():
    track = _nuisi_track()
    scene = Scene(track, partner_distance=1.3)
    [b] = scene.frame(0)
    assert b.role == "partner" and len(b.id) == 5 and b.id.isalpha() and b.id.islower()
    np.testing.assert_allclose(b.origin[:2], [1.3, 0.0], atol=1e-12)
    assert b.rotation[:, 0] @ [-1.0, 0.0, 0.0] > 0.999          # faces the robot
    # the link frames read back in the reference frame are the recorded joints, rigidly moved
    P = scene.partner_positions(5)
    i = track.names.index("right_hand")
    np.testing.assert_allclose(scene.frame(5)[0].joints["r_wrist"], P[i], atol=1e-12)
    d0 = np.linalg.norm(track.positions[5][i] - track.positions[5][track.names.index("waist")])
    assert np.linalg.norm(P[i] - P[track.names.index("waist")]) == pytest.approx(d0)
    o, R = body_pose(scene.frame(5)[0].joints)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def _scenario(seed):
    """A random passer-by / bystander scene over a real partner (seeded)."""
    rng = np.random.default_rng(seed)
    track = _nuisi_track(("wave1", "highfive1", "handshake2")[seed % 3], int(rng.integers(0, 5)))
    return Scene(track, partner_distance=float(rng.uniform(1.8, 2.2)), passer_at=float(rng.uniform(0.0, 1.5)),
                 passer_distance=1.5, passer_speed=float(rng.uniform(0.8, 1.6)),
                 bystander_offset=1.0 if seed % 2 == 0 else -1.0, loops=3, seed=seed)


@pytest.mark.parametrize("hold_time", [0.5, 0.0])
def test_passer_by_and_bystander_never_take_over_in_20_runs(hold_time):
    switches = occluded = 0
    for seed in range(20):
        scene = _scenario(seed)
        policy = PartnerPolicy(hold_time=hold_time)
        run = _run(scene, policy)
        partner = scene.partner_id(0)
        followed = [d.body for t, d, _ in run if d.body is not None]
        assert followed and followed[0] == partner, (seed, followed[:3])
        switches += sum(1 for a, b in zip(followed, followed[1:]) if a != b)
        occluded += sum(1 for _, _, bodies in run if partner not in {b.id for b in bodies})
        assert all(d.reason in (NEAREST, HELD) for _, d, _ in run if d.body), seed
        # the passer-by came nearer than the partner while crossing
        assert any(d.candidates[:1] == [scene.passer_id] for _, d, _ in run if d.candidates), seed
    assert switches == 0
    assert occluded > 0          # the passer-by hid the partner in some frames: kept through it


def test_partner_leaves_and_a_new_partner_is_followed_within_1_s():
    track = _nuisi_track()
    for leave, arrive in ((2.0, 4.0), (2.0, 2.0), (2.0, 2.3)):
        scene = Scene(track, partner_distance=1.2, leave_at=leave, new_partner_at=arrive, loops=3)
        policy = PartnerPolicy()
        run = _run(scene, policy)
        gone = [t for t, d, _ in run if t >= leave and d.body is None]
        new = [t for t, d, _ in run if d.body == scene.new_partner_id]
        changes = [(t, d) for t, d, _ in run if d.changed]
        assert new and new[0] - arrive <= 1.0 + 1e-9, (leave, arrive, new[:1])
        assert all(d.body != scene.new_partner_id for t, d, _ in run if t < arrive)
        # the partner is kept keep_time, then released (nobody until the new one has won
        # hold_time) or replaced at once: each is a change (the filters restart)
        bodies = [d.body for _, d in changes]
        assert bodies in ([scene.partner_id(0), None, scene.new_partner_id],
                          [scene.partner_id(0), scene.new_partner_id]), bodies
        if arrive - leave > 0.6:
            assert None in bodies
        if arrive - leave > 0.6:
            assert gone and gone[0] - leave <= policy.keep_time + scene.period + 1e-9


def test_id_changes_swaps_and_flicker_keep_the_same_person():
    track = _nuisi_track()
    scene = Scene(track, partner_distance=1.2, id_changes=(1.5, 3.0), bystander_offset=1.0, loops=2)
    run = _run(scene, PartnerPolicy())
    renamed = [d for _, d, _ in run if d.renamed]
    assert [d.reason for d in renamed] == [ID_CHANGE, ID_CHANGE]
    assert not any(d.changed for _, d, _ in run[10:])       # no restart after the first follow
    assert run[-1][1].body == scene.partner_id(run[-1][0])
    # the partner's and the bystander's ids swap: the policy stays with the person (position)
    scene = Scene(track, partner_distance=1.2, swap_at=2.0, bystander_offset=1.0, loops=2)
    run = _run(scene, PartnerPolicy())
    for t, d, bodies in run[6:]:
        partner = next(b for b in bodies if b.role == "partner")
        assert d.body == partner.id, (t, d)
    # an id that flickers every frame: followed under both names, never a restart
    scene = Scene(track, partner_distance=1.2, flicker=True, loops=2)
    run = _run(scene, PartnerPolicy())
    assert sum(d.changed for _, d, _ in run) == 1           # the first follow only
    assert all(d.body in (scene.partner_id(0), scene.partner_id(scene.period)) for _, d, _ in run[6:])


def test_bad_input_ten_bodies_far_body_nan():
    track = _nuisi_track()
    scene = Scene(track, partner_distance=1.2, extra_bodies=10, far_body=20.0, loops=1)
    policy = PartnerPolicy(max_bodies=10)
    run = _run(scene, policy)
    assert len(run[0][2]) == 12
    followed = {d.body for _, d, _ in run if d.body}
    assert followed == {run[-1][1].body} and len(followed) == 1
    far = next(b.id for b in run[0][2] if b.role == "far")
    assert far not in {c for _, d, _ in run for c in d.candidates}
    # the nearest of the twelve is followed (at most one of the random extras can be nearer)
    d0 = run[-1][1]
    assert d0.candidates[0] == d0.body
    # NaN / None positions: not eligible, never followed, no exception
    p = PartnerPolicy(hold_time=0.0)
    d = p.update(0.0, {"a": [np.nan, 0, 0], "b": None, "c": [1.0, 0.0, 0.0]})
    assert d.body == "c" and "no finite position" in p.ignored["a"]
    d = p.update(0.1, {"c": [np.inf, 0, 0]})
    assert d.body == "c" and d.reason == HELD
    d = p.update(1.0, {})
    assert d.body is None and d.reason == NOBODY and d.changed and "left" in d.detail
    # behind the robot or outside the field of view
    p = PartnerPolicy(hold_time=0.0, field_of_view=math.radians(90))
    assert p.update(0.0, {"a": [-1.0, 0, 0], "b": [1.0, 1.5, 0]}).body is None
    assert "field of view" in p.ignored["b"]
    with pytest.raises(ValueError, match="mode"):
        PartnerPolicy("loudest")
    with pytest.raises(ValueError, match="field_of_view"):
        PartnerPolicy(field_of_view=0.0)


def test_engaged_mode_and_robot_frame():
    p = PartnerPolicy("engaged", hold_time=0.0)
    bodies = {"a": [1.0, 0.0, 0.0], "b": [1.5, 0.2, 0.0]}
    d = p.update(0.0, bodies, persons={"a": "p1", "b": "p2"}, engagement={"p1": 1, "p2": 3})
    assert d.body == "b" and d.person == "p2"
    # the camera frame -> the robot's: a robot at (2, 0) facing -x sees (0, 0) 2 m ahead
    np.testing.assert_allclose(robot_frame_points([0.0, 0.0, 0.5], (2.0, 0.0, 0.0), math.pi),
                               [2.0, 0.0, 0.5], atol=1e-12)
