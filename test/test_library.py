"""Behaviour libraries and model files."""
import os
import zipfile

import numpy as np
import pytest

from interaction_learning.library import BehaviorSelector, InteractionLibrary, select_n_states
from interaction_learning.model_io import ModelFileError, load_library, save_library
from interaction_learning.synthetic import demos

NAMES = [f"j{i}" for i in range(6)]


@pytest.fixture(scope="module")
def train_test():
    return demos(4, 5, seed=21, T=60), demos(4, 2, seed=22, T=60)


def _accuracy(lib, test):
    correct = frames = 0
    for k, trials in enumerate(test.values()):
        for A, B in trials:
            r = lib.predict(B)
            w = lib.warmup_frames()
            active = np.linalg.norm(B[w:], axis=1) > 1.0
            correct += int(np.sum(r["selected"][active] == k))
            frames += int(active.sum())
    return correct / frames


@pytest.mark.parametrize("algorithm,params", [("ppca", dict(tau=5)), ("pmim", dict(n_states=12))])
def test_selection_picks_right_behavior_on_held_out(train_test, algorithm, params):
    train, test = train_test
    lib = InteractionLibrary(algorithm, random_state=0, **params).fit(train)
    assert _accuracy(lib, test) > 0.9


def test_online_equals_batch_predict(train_test):
    train, test = train_test
    lib = InteractionLibrary("pmim", n_states=10).fit(train)
    B = test["b1"][0][1]
    batch = lib.predict(B)
    online = lib.online()
    for t, b in enumerate(B):
        r = online.step(b)
        np.testing.assert_allclose(r.mean, batch["mean"][t])
        assert r.selected == batch["selected"][t]


def test_hysteresis_prevents_flip_flop():
    s = BehaviorSelector(hysteresis=1.0)
    picks = [s.update(np.array(x)) for x in ([0.0, -5.0], [0.0, 0.5], [0.0, 0.9], [0.0, 1.5], [0.2, 1.0])]
    assert picks == [0, 0, 0, 1, 1]


def test_fixed_behavior_and_shared_model(train_test):
    train, test = train_test
    lib = InteractionLibrary("ppca", tau=4, shared_model=True).fit(train)
    assert lib.behaviors_ == ["all"]
    r = lib.predict(test["b2"][0][1])
    assert set(r["selected"]) == {0}
    lib2 = InteractionLibrary("pmim", n_states=6).fit(train)
    r2 = lib2.predict(test["b2"][0][1], behavior="b0")
    assert set(r2["selected"]) == {0}
    with pytest.raises(ValueError, match="unknown behaviour"):
        lib2.online(behavior="nope")


def test_cross_validation_prefers_reasonable_state_count(train_test):
    train, _ = train_test
    best, scores = select_n_states(train["b0"], [2, 8, 40], n_folds=3)
    assert best == 8 or scores[8] > scores[2]
    assert set(scores) == {2, 8, 40}


@pytest.mark.parametrize("algorithm", ["ppca", "pmim"])
def test_model_file_round_trip(tmp_path, train_test, algorithm):
    train, test = train_test
    lib = InteractionLibrary(algorithm, tau=4, n_states=6).fit(train)
    path = tmp_path / "lib.npz"
    meta = save_library(path, lib, NAMES, NAMES, 10.0, {"bags": ["x"], "seed": 0})
    lib2, meta2 = load_library(path)
    assert meta2 == meta
    assert meta2["format_version"] == 1 and meta2["behaviors"] == lib.behaviors_
    B = test["b3"][0][1]
    np.testing.assert_array_equal(lib.predict(B)["mean"], lib2.predict(B)["mean"])
    with np.load(path, allow_pickle=False) as npz:  # loads without pickle
        assert all(npz[k].dtype != object for k in npz.files)


def test_model_file_errors_name_file_and_problem(tmp_path, train_test):
    train, _ = train_test
    lib = InteractionLibrary("pmim", n_states=5).fit(train)
    good = tmp_path / "good.npz"
    save_library(good, lib, NAMES, NAMES, 10.0)
    raw = good.read_bytes()

    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ModelFileError, match="trunc.npz.*truncated or corrupt"):
        load_library(trunc)

    def rewrite(name, mutate):
        with np.load(good, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        mutate(arrays)
        p = tmp_path / name
        np.savez(p, **arrays)
        return p

    import json
    def bump_version(a):
        meta = json.loads(bytes(a["meta"]).decode())
        meta["format_version"] = 99
        a["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with pytest.raises(ModelFileError, match="version.py.*99|version 99"):
        load_library(rewrite("version.npz", bump_version))
    with pytest.raises(ModelFileError, match="missing array 'b1/transmat'"):
        load_library(rewrite("missing.npz", lambda a: a.pop("b1/transmat")))
    with pytest.raises(ModelFileError, match="shape"):
        load_library(rewrite("shape.npz", lambda a: a.__setitem__("b0/means_b", np.zeros((5, 3)))))
    with pytest.raises(ModelFileError, match="no such model file"):
        load_library(tmp_path / "absent.npz")


def test_failed_save_leaves_old_file_intact(tmp_path, train_test, monkeypatch):
    train, _ = train_test
    lib = InteractionLibrary("pmim", n_states=5).fit(train)
    path = tmp_path / "m.npz"
    save_library(path, lib, NAMES, NAMES, 10.0)
    before = path.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")
    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError, match="disk full"):
        save_library(path, lib, NAMES, NAMES, 10.0)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["m.npz"]  # no temp file left behind
