"""Behaviour libraries and model files."""
import os
import zipfile

import numpy as np
import pytest

from interaction_learning.library import BehaviorSelector, InteractionLibrary
from interaction_learning.model_io import ModelFileError, load_library, save_library
from interaction_learning.models.pm_im import select_n_states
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
            assert len(r["selected"]) == len(B)     # an answer for every frame
            active = np.linalg.norm(B, axis=1) > 1.0
            correct += int(np.sum(r["selected"][active] == k))
            frames += int(active.sum())
    return correct / frames


@pytest.mark.parametrize("algorithm,params", [("ppca_im", dict(tau=5)), ("pm_im", dict(n_states=12))])
def test_selection_picks_right_behavior_on_held_out(train_test, algorithm, params):
    train, test = train_test
    lib = InteractionLibrary(algorithm, random_state=0, **params).fit(train)
    assert _accuracy(lib, test) > 0.9


@pytest.mark.parametrize("algorithm,params", [("ppca_im", dict(tau=5)), ("pm_im", dict(n_states=10))])
def test_online_equals_batch_predict(train_test, algorithm, params):
    train, test = train_test
    lib = InteractionLibrary(algorithm, **params).fit(train)
    B = test["b1"][0][1]
    batch = lib.predict(B)
    assert batch["mean"].shape == (len(B), lib.n_features_a_)
    online = lib.online()
    for t, b in enumerate(B):
        r = online.step(b)
        np.testing.assert_allclose(r.mean, batch["mean"][t])
        np.testing.assert_allclose(r.variance, batch["variance"][t])
        np.testing.assert_allclose(r.log_likelihoods, batch["log_likelihoods"][t])
        assert r.selected == batch["selected"][t]


def test_ppca_stepper_primes_history_and_matches_the_embedding(train_test):
    """From frame tau on the online answer is the paper's (embedding of real history); before,
    the embedding repeats the first frame."""
    from interaction_learning.models.ppca_im import TemporalEmbedding
    train, test = train_test
    tau = 5
    lib = InteractionLibrary("ppca_im", tau=tau, n_components=3).fit(train)
    B = test["b0"][0][1]
    r = lib.predict(B, behavior="b0")
    est = lib.model.estimators_[0]
    np.testing.assert_allclose(r["mean"][tau:], est.predict(B), atol=1e-10)
    primed = np.vstack([np.repeat(B[:1], tau, axis=0), B])
    np.testing.assert_allclose(r["mean"][:tau], est.conditional_.predict(
        TemporalEmbedding(tau).transform(primed))[0][:tau], atol=1e-10)


def test_unknown_algorithm_and_parameter_are_errors():
    with pytest.raises(ValueError, match="unknown algorithm 'nope'.*ppca_im"):
        InteractionLibrary("nope")
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['n_states'\]"):
        InteractionLibrary("ppca_im", n_states=3)
    with pytest.raises(ValueError, match="tau must be >= 0"):
        InteractionLibrary("ppca_im", tau=-1).fit(demos(1, 2, seed=1, T=20))


def test_hysteresis_prevents_flip_flop():
    s = BehaviorSelector(hysteresis=1.0)
    picks = [s.update(np.array(x)) for x in ([0.0, -5.0], [0.0, 0.5], [0.0, 0.9], [0.0, 1.5], [0.2, 1.0])]
    assert picks == [0, 0, 0, 1, 1]


def test_fixed_behavior_and_shared_model(train_test):
    train, test = train_test
    lib = InteractionLibrary("ppca_im", tau=4, shared_model=True).fit(train)
    assert lib.behaviors_ == ["all"]
    r = lib.predict(test["b2"][0][1])
    assert set(r["selected"]) == {0}
    lib2 = InteractionLibrary("pm_im", n_states=6).fit(train)
    r2 = lib2.predict(test["b2"][0][1], behavior="b0")
    assert set(r2["selected"]) == {0}
    with pytest.raises(ValueError, match="unknown behaviour"):
        lib2.online(behavior="nope")


def test_cross_validation_prefers_reasonable_state_count(train_test):
    train, _ = train_test
    best, scores = select_n_states(train["b0"], [2, 8, 40], n_folds=3)
    assert best == 8 or scores[8] > scores[2]
    assert set(scores) == {2, 8, 40}


@pytest.mark.parametrize("algorithm,params", [("ppca_im", dict(tau=4)), ("pm_im", dict(n_states=[4, 6]))])
def test_model_file_round_trip(tmp_path, train_test, algorithm, params):
    train, test = train_test
    lib = InteractionLibrary(algorithm, window=7, hysteresis=1.5, **params).fit(train)
    path = tmp_path / "lib.npz"
    meta = save_library(path, lib, NAMES, NAMES, 10.0, {"bags": ["x"], "seed": 0})
    lib2, meta2 = load_library(path)
    assert meta2 == meta
    assert meta2["format_version"] == 2 and meta2["behaviors"] == lib.behaviors_
    assert meta2["algorithm"] == algorithm and meta2["features"] == "angles"
    assert meta2["params"] == lib.model.get_params() and meta2["selection"] == {"window": 7, "hysteresis": 1.5}
    assert lib2.window == 7 and lib2.hysteresis == 1.5 and type(lib2.model) is type(lib.model)
    B = test["b3"][0][1]
    for k in ("mean", "variance", "log_likelihoods", "selected"):
        np.testing.assert_array_equal(lib.predict(B)[k], lib2.predict(B)[k])
    with np.load(path, allow_pickle=False) as npz:  # loads without pickle
        assert all(npz[k].dtype != object for k in npz.files)


def test_model_file_errors_name_file_and_problem(tmp_path, train_test):
    train, _ = train_test
    lib = InteractionLibrary("pm_im", n_states=5).fit(train)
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
    with pytest.raises(ModelFileError, match="missing array 'pm_im/b1/transmat'"):
        load_library(rewrite("missing.npz", lambda a: a.pop("pm_im/b1/transmat")))
    with pytest.raises(ModelFileError, match="'pm_im/b0/means_b' has shape"):
        load_library(rewrite("shape.npz", lambda a: a.__setitem__("pm_im/b0/means_b", np.zeros((5, 3)))))
    with pytest.raises(ModelFileError, match="'pm_im/b0/covars_a' has NaN"):
        def nan(a):
            a["pm_im/b0/covars_a"] = a["pm_im/b0/covars_a"].copy()
            a["pm_im/b0/covars_a"][0, 0, 0] = np.nan
        load_library(rewrite("nan.npz", nan))

    def set_meta(key, value):
        def mutate(a):
            meta = json.loads(bytes(a["meta"]).decode())
            meta[key] = value
            a["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        return mutate
    with pytest.raises(ModelFileError, match="algo.npz: unknown algorithm 'hmm_quantum'"):
        load_library(rewrite("algo.npz", set_meta("algorithm", "hmm_quantum")))
    with pytest.raises(ModelFileError, match="unknown features 'smell'"):
        load_library(rewrite("feat.npz", set_meta("features", "smell")))
    with pytest.raises(ModelFileError, match="'sample_rate' must be a (positive )?number"):
        load_library(rewrite("rate.npz", set_meta("sample_rate", -10)))
    with pytest.raises(ModelFileError, match="no such model file"):
        load_library(tmp_path / "absent.npz")


def test_failed_save_leaves_old_file_intact(tmp_path, train_test, monkeypatch):
    train, _ = train_test
    lib = InteractionLibrary("pm_im", n_states=5).fit(train)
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
