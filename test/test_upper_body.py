"""Skeletons as users have them: exactly the 8 upper-body points (spine_chest, head, right/left
shoulder, elbow, hand; no pelvis, no neck, heights relative to the sensor) through
import_skeletons --format npz, evaluate and train with the default position features; and
joints with other names renamed at import (--joint-map FILE, --rename SRC=DST) with errors
naming the file and line."""
import json

import numpy as np
import pytest

UPPER_BODY = ("spine_chest", "head", "right_shoulder", "left_shoulder", "right_elbow",
              "left_elbow", "right_hand", "left_hand")
# The same joints as a tracker might call them.
TRACKER = ("Chest", "Head", "RSho", "LSho", "RElb", "LElb", "RWri", "LWri")
RATE = 31.0
REST = np.array([[0.0, 0.0, 0.30], [0.0, 0.0, 0.60], [0.0, -0.20, 0.40], [0.0, 0.20, 0.40],
                 [0.05, -0.25, 0.15], [0.05, 0.25, 0.15], [0.15, -0.25, -0.05],
                 [0.15, 0.25, -0.05]])          # facing +x, z relative to a sensor at 1 m height


def _person(T, scale, lift, rng):
    """(T, 8, 3): the rest pose scaled, its right hand (and half its elbow) moved by ``lift``."""
    P = np.repeat(REST[None] * scale, T, axis=0)
    P[:, 6] += lift
    P[:, 4] += 0.5 * lift
    return P + rng.normal(0, 0.004, P.shape)


def _recordings(folder, names=UPPER_BODY, seed=0):
    """Three pairs (different sizes) x two behaviours x two trials, one world frame, 31 Hz:
    the partner's right hand goes forward ("bump") or up ("wave"), the follower's answers."""
    from interaction_learning.importers import PairRecording as Rec, interchange
    rng = np.random.default_rng(seed)
    turn = np.diag([-1.0, -1.0, 1.0])                      # the partner faces -x, 1.1 m away
    paths = []
    for pair, (sp, sc) in {"pairA": (1.0, 1.0), "pairB": (0.85, 1.15), "pairC": (1.15, 0.9)}.items():
        for beh, axis in (("bump", 0), ("wave", 2)):
            for k in range(2):
                T = 60 + 5 * k
                s = np.zeros((T, 3))
                s[15:, axis] = 0.3 * np.sin(np.linspace(0, np.pi, T - 15)) ** 2
                P = _person(T, sp, s, rng) @ turn.T + [1.1, 0.0, 0.0]
                C = _person(T, sc, np.roll(s, 4, axis=0), rng)
                rec = Rec(partner=P, controlled=C, partner_joints=names, controlled_joints=names,
                          behavior=beh, group=pair, active=(12, T), times=np.arange(T) / RATE,
                          rate=RATE, shared_frame=True)
                paths.append(interchange.save(folder / f"{pair}_{beh}{k}.npz", rec))
    return sorted(paths)


def _import(paths, out, *extra):
    from interaction_learning.cli import import_skeletons
    return import_skeletons.main([*map(str, paths), "--format", "npz", "--out", str(out),
                                  "--quiet", *map(str, extra)])


def test_eight_upper_body_points_work_end_to_end(tmp_path):
    from interaction_learning.bagio import find_bags, read_demonstration_bag
    from interaction_learning.cli import evaluate, train
    from interaction_learning.model_io import load_library, read_metadata
    (tmp_path / "npz").mkdir()
    assert _import(_recordings(tmp_path / "npz"), tmp_path / "bags") == 0
    d = read_demonstration_bag(find_bags([tmp_path / "bags"])[0])
    assert d.demonstrator_skeleton.names == d.opponent_skeleton.names == UPPER_BODY
    assert d.info["shared_frame"] is True
    path = tmp_path / "e.json"
    # the judged path with the default person-invariant features (rest-relative, size-normalised)
    assert evaluate.main([str(tmp_path / "bags"), "--features", "positions", "--group-by",
                          "group", "--methods", "pm_im", "ridge", "mean", "--states", "6",
                          "--tau", "5", "--json", str(path), "--quiet"]) == 0
    out = json.loads(path.read_text())
    assert len(out["folds"]) == 3
    for m in ("pm_im", "ridge", "mean"):
        s = out["methods"][m]
        assert np.isfinite(s["rmse_cm"]) and list(s["joint_rmse_cm"]) == list(UPPER_BODY)
    # the partner drives the answer: the project's model and ridge beat the mean posture on the
    # moving right hand, of pairs they never saw
    for m in ("pm_im", "ridge"):
        assert out["methods"][m]["gain_over_mean"]["all"]["joint_rmse_cm"]["right_hand"] > 2.0
    assert out["methods"]["pm_im"]["recognition"] > 0.6
    # train with the defaults: the model file records the 8 joints and the features it used
    assert train.main([str(tmp_path / "bags"), "--features", "positions", "--algorithm", "pm_im",
                       "--states", "6", "--out", str(tmp_path / "m.npz"), "--quiet"]) == 0
    meta = read_metadata(tmp_path / "m.npz")
    assert tuple(meta["joint_names_a"]) == tuple(meta["joint_names_b"]) == UPPER_BODY
    fo = meta["feature_options"]
    from interaction_learning.features import DEFAULT_POSITION_OPTIONS
    assert all(fo[k] for k, on in DEFAULT_POSITION_OPTIONS.items() if on)
    assert fo["size_normalised"] and 0.5 < fo["size_a"] < 1.5
    lib, _ = load_library(tmp_path / "m.npz")
    assert sorted(lib.behaviors_) == ["bump", "wave"]


def test_other_joint_names_are_named_at_import(tmp_path):
    """A tracker's names, renamed by a mapping file plus --rename, give the same bags (names,
    positions, position features) as a recording with the usual names."""
    from interaction_learning.bagio import find_bags, read_demonstration_bag
    (tmp_path / "usual").mkdir()
    (tmp_path / "tracker").mkdir()
    usual = _recordings(tmp_path / "usual")[:2]
    tracker = _recordings(tmp_path / "tracker", names=TRACKER)[:2]
    jm = tmp_path / "joints.yaml"
    jm.write_text("# tracker -> project names\n"
                  + "".join(f"{a}: {b}\n" for a, b in zip(TRACKER[:-1], UPPER_BODY[:-1])))
    assert _import(usual, tmp_path / "b_usual") == 0
    assert _import(tracker, tmp_path / "b_tracker", "--joint-map", jm, "--rename",
                   "LWri=left_hand") == 0
    a = [read_demonstration_bag(b) for b in find_bags([tmp_path / "b_usual"])]
    b = [read_demonstration_bag(b) for b in find_bags([tmp_path / "b_tracker"])]
    for x, y in zip(a, b):
        assert y.demonstrator_skeleton.names == y.opponent_skeleton.names == UPPER_BODY
        for (_, A1, B1), (_, A2, B2) in [(x.aligned_features(10.0, "positions"),
                                          y.aligned_features(10.0, "positions"))]:
            np.testing.assert_array_equal(A1, A2)
            np.testing.assert_array_equal(B1, B2)
        assert y.info["source"]["joint_map"]["RSho"] == "right_shoulder"
    # a JSON map works the same way
    js = tmp_path / "joints.json"
    js.write_text(json.dumps(dict(zip(TRACKER, UPPER_BODY)), indent=1))
    assert _import(tracker, tmp_path / "b_json", "--joint-map", js) == 0
    assert read_demonstration_bag(find_bags([tmp_path / "b_json"])[0]).opponent_skeleton.names == UPPER_BODY


@pytest.mark.parametrize("text, extra, message", [
    ("RSho: right_shoulder\nRSHO: right_shoulder_x\n", [],
     "joints.yaml:2: joint 'RSHO' is in none of the recordings; their joints: Chest, Head, LElb"),
    ("RSho: right_shoulder\nLSho: left_shoulder\nRSho: r\n", [],
     "joints.yaml:3: joint 'RSho' is renamed twice (first at {jm}:1)"),
    ("RSho: right_shoulder\nLSho: right_shoulder\n", [],
     "joints.yaml:2: 'LSho' -> 'right_shoulder' gives the partner two joints named 'right_shoulder'"),
    ("RSho: Head\n", [], "joints.yaml:1: 'RSho' -> 'Head' gives the partner two joints named 'Head'"),
    ("RSho: [a, b]\n", [], "joints.yaml:1: expected 'SOURCE: NEW_NAME'"),
    ("RSho: right_shoulder\n  bad: indent: x\n", [], "joints.yaml:2: not a YAML/JSON joint map"),
    ("- RSho\n", [], "joints.yaml:1: a joint map is a mapping"),
    ("RSho: right_shoulder\n", ["--rename", "RSho=r"],
     "--rename 'RSho=r' (argument 1): joint 'RSho' is renamed twice (first at {jm}:1)"),
    ("RSho: right_shoulder\n", ["--rename", "LSho"], "--rename 'LSho' (argument 1): expected SRC=DST"),
])
def test_bad_joint_maps_name_the_file_and_line(tmp_path, capsys, text, extra, message):
    (tmp_path / "npz").mkdir()
    paths = _recordings(tmp_path / "npz", names=TRACKER)[:1]
    jm = tmp_path / "joints.yaml"
    jm.write_text(text)
    assert _import(paths, tmp_path / "bags", "--joint-map", jm, *extra) == 2
    err = capsys.readouterr().err
    assert message.format(jm=jm) in err, err
    assert err.count("\n") == 1 and not (tmp_path / "bags").exists()


def test_a_missing_joint_map_file_is_named(tmp_path, capsys):
    (tmp_path / "npz").mkdir()
    paths = _recordings(tmp_path / "npz", names=TRACKER)[:1]
    assert _import(paths, tmp_path / "bags", "--joint-map", tmp_path / "nope.yaml") == 2
    assert f"{tmp_path / 'nope.yaml'}: cannot read the joint map" in capsys.readouterr().err
