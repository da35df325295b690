"""Issue 23 (new partners): person-invariant features (size normalisation, rest-relative),
their model-file record and the online engine's use of them, the inner-CV estimator
(deterministic, parallel == serial) and the NuiSI cross-person split."""
from interaction_ros import blas_threads  # noqa: F401,I001  (one BLAS thread: small matrices)

import json
import os

import numpy as np
import pytest

from conftest import shared_path
from interaction_learning.evaluation import Trial, evaluate, make_splits, recognition
from interaction_learning.features import (REFERENCE_SIZE_M, FeatureTransform, measure_size,
                                           transform_demos)
from interaction_learning.importers.nuisi import JOINTS

ALL = dict(size_normalised=True, rest_relative=True, velocity=True)


def _person(rng, T=25):
    """(T, 10*3) body-frame features of a NuiSI-like skeleton that moves its right hand."""
    base = np.array([[0, 0, .75], [0, 0, .52], [0, 0, .3], [0, 0, 0], [0, .16, .5], [0, .3, .3],
                     [0, .33, .05], [0, -.16, .5], [0, -.3, .3], [0, -.33, .05]])
    P = np.repeat(base[None], T, axis=0) + rng.normal(0, .002, (T, 10, 3))
    P[:, 9, 0] += 0.3 * np.sin(np.linspace(0, np.pi, T))
    return P.reshape(T, -1)


def test_size_normalisation_is_invariant_to_scaling_a_person():
    rng = np.random.default_rng(0)
    X = _person(rng)
    e = measure_size(X[:5].reshape(5, 10, 3), JOINTS)
    assert e.scaled and len(e.used) == 5 and e.size == pytest.approx(0.80, abs=0.01)
    for opts in (dict(size_normalised=True), ALL):
        ft = FeatureTransform(**opts)
        for c in (0.8, 1.25):
            assert np.allclose(ft.transform_b(c * X, JOINTS), ft.transform_b(X, JOINTS), atol=1e-12)
            An, back = ft.transform_a(X, JOINTS)
            An_c, back_c = ft.transform_a(c * X, JOINTS)
            assert np.allclose(An_c, An, atol=1e-12)
            M = An + 0.01                         # a prediction in normalised units
            assert np.allclose(back_c(M), c * back(M))        # rescaled to the person's size
            assert np.allclose(back(An), X)
        # the streaming transform (the inference engine) gives the batch values frame by frame
        ft.reset()
        assert np.array_equal(np.stack([ft.step_b(x, JOINTS) for x in X]), ft.transform_b(X, JOINTS))


def _trials(rng, n=4, T=30):
    """Two behaviours, n trials each in n groups; people of different sizes."""
    out = []
    for k, kind in enumerate(("up", "down")):
        for i in range(n):
            B = _person(rng, T) * (0.9 + 0.05 * i)
            A = np.vstack([B[:1], B[:-1]]) * (1.1 - 0.05 * i)
            if kind == "down":
                A[:, 2::3] *= 0.9
            out.append(Trial(kind, A, B, f"{kind}{i}", f"g{i}", (5, T)))
    return out


def test_evaluate_gives_every_method_the_same_transformed_features():
    tr = _trials(np.random.default_rng(1))
    plain = evaluate(tr, ["mean", "ridge"], group_by="group")
    normal = evaluate(tr, ["mean", "ridge"], group_by="group",
                      feature_options={"size_normalised": True, "rest_relative": True},
                      joint_names=(JOINTS, JOINTS))
    for m in ("mean", "ridge"):
        assert normal["methods"][m]["rmse_cm"] < plain["methods"][m]["rmse_cm"]
    rec = recognition(np.array([0, 0, 1, 1, 1, 2]), ["up", "down"], "down", slice(1, 6), 10.0)
    assert rec["selected"] == {"up": 1, "down": 3, "none": 1} and rec["correct"] == 3
    with pytest.raises(ValueError, match="joint_names"):
        evaluate(tr, ["mean"], group_by="group", feature_options={"size_normalised": True})


@pytest.mark.slow      # 3-7 s: joblib starts its worker processes
def test_inner_cv_is_deterministic_and_parallel_equals_serial():
    from interaction_learning.tuning import InteractionModelCV, cv_folds
    tr = _trials(np.random.default_rng(2), n=3)
    demos, groups = {}, {}
    for t in tr:
        demos.setdefault(t.behavior, []).append((t.A, t.B))
        groups.setdefault(t.behavior, []).append(t.group)
    grid = {"n_components": [1, 3], "tau": [2, 5]}      # GMR: seeded EM from k-means++
    runs = [InteractionModelCV("gmr", grid=grid, n_jobs=j).fit(demos, groups) for j in (1, 2, 1)]
    assert runs[0].cv_results_ == runs[1].cv_results_ == runs[2].cv_results_
    assert runs[0].best_params_ == runs[1].best_params_
    assert runs[0].best_score_ == min(r["rmse_cm"] for r in runs[0].cv_results_)
    assert len({r["rmse_cm"] for r in runs[0].cv_results_}) == 4     # the grid points differ
    assert runs[0].n_folds_ == 3 and runs[0].library_ is None
    rec = runs[0].tuning_record()
    assert rec["chosen"] == runs[0].best_params_ and len(rec["scores_cm"]) == 4
    hmm = InteractionModelCV("hmm_ppca_im", grid={"coupling_ridge": [10.0, 1000.0]},
                             params={"n_lags": 1}, max_folds=2).fit(demos, groups)
    assert hmm.library_ is not None and hmm.cv_results_[0]["recognition"] is not None
    B = tr[0].B
    assert np.array_equal(runs[0].run(B)[0], runs[1].run(B)[0])
    # folds: each group wholly on one side; no groups -> blocks of consecutive trials
    beh = [t.behavior for t in tr]
    for train, test in cv_folds(beh, [t.group for t in tr]):
        assert not {tr[i].group for i in train} & {tr[i].group for i in test}
    assert [te for _, te in cv_folds(beh, None)] == [[0, 3], [1, 4], [2, 5]]


def _library(options):
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.models import get_algorithm
    tr = _trials(np.random.default_rng(3), n=3)
    demos = {}
    for t in tr:
        demos.setdefault(t.behavior, []).append((t.A, t.B))
    dn, recorded = transform_demos(demos, options, JOINTS, JOINTS)
    lib = InteractionLibrary(get_algorithm("hmm_ppca_im")(n_lags=1)).fit(dn)
    return lib, recorded, tr


def test_feature_options_round_trip_drive_the_engine_and_bad_ones_are_refused(tmp_path):
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.model_io import ModelFileError, load_library, save_library
    lib, recorded, tr = _library(ALL)
    assert set(recorded) == set(ALL) | {"size_a", "rest_a", "size_report", "rest_b", "rest_report"} and len(recorded["rest_a"]) == 30
    # which segments the size came from, both sides, every person scaled
    for side in ("controlled", "partner"):
        rep = recorded["size_report"][side]
        assert rep["unscaled"] == 0 and rep["people"] == 6 and rep["segments_used"]["neck_pelvis"] == 6
    path = tmp_path / "m.npz"
    meta = save_library(path, lib, JOINTS, JOINTS, 10.0, features="positions", feature_options=recorded)
    lib2, meta2 = load_library(path)
    assert meta2["feature_options"] == meta["feature_options"] == json.loads(json.dumps(recorded))
    # the engine: the partner's raw body-frame frames in, the transform applied online, the
    # answer mapped back to the recorded controlled size and rest posture
    eng = InteractionEngine.load(path)
    names = eng.value_names_b
    B = tr[0].B
    got = np.stack([eng.step(names, b).mean for b in B])
    ft = FeatureTransform(**ALL)
    want = ft.inverse_transform_a(lib.predict(ft.transform_b(B, JOINTS))["mean"], recorded["size_a"],
                                  recorded["rest_a"])
    assert np.allclose(got, want, atol=1e-9)
    assert recorded["size_a"] != pytest.approx(REFERENCE_SIZE_M, abs=1e-3)
    # refused: on save, and in a file
    with pytest.raises(ValueError, match="unknown option 'speed'"):
        save_library(tmp_path / "x.npz", lib, JOINTS, JOINTS, 10.0, features="positions",
                     feature_options=dict(recorded, speed=True))
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    m = json.loads(bytes(arrays.pop("meta")).decode())
    for bad, why in (({"size_normalised": "yes"}, "true or false"),
                     (dict(recorded, rest_a=[0.0]), "rest_a of 30"),
                     ({k: v for k, v in recorded.items() if k != "size_a"}, "needs size_a"),
                     ([1, 2], "must be an object")):
        m["feature_options"] = bad
        p = tmp_path / "bad.npz"
        np.savez_compressed(p, meta=np.frombuffer(json.dumps(m).encode(), dtype=np.uint8), **arrays)
        with pytest.raises(ModelFileError, match=why):
            load_library(p)
    assert not (tmp_path / "x.npz").exists()


def test_the_swap_split_puts_each_person_role_on_exactly_one_side():
    from interaction_learning.importers import nuisi
    root = shared_path("mocap", "nuisi")
    trials, imported = nuisi.evaluation_trials(root, "swap")
    folds = make_splits(trials, "group")
    assert [f for f, _, _ in folds] == ["partner=1", "partner=2"]
    ids = [nuisi.person_ids(t) for t in imported]
    for _, test, train in folds:
        assert sorted(test + train) == list(range(len(trials)))
        for role in (0, 1):            # partner, controlled
            assert not {ids[i][role] for i in test} & {ids[i][role] for i in train}
        assert {trials[i].behavior for i in test} == {trials[i].behavior for i in train}
    assert len(trials) == 200


@pytest.mark.slow
def test_train_cli_records_feature_options_and_the_tuned_choice(tmp_path):
    from test_importers import run
    from interaction_learning.model_io import read_metadata
    r = run("import_skeletons", shared_path("mocap", "nuisi", "v2", "Rocket_p1.txt"),
            "--format", "nuisi-v2", "--out", tmp_path / "v2")
    assert r.returncode == 0, r.stderr
    r = run("train", tmp_path / "v2", "--features", "positions", "--size-normalised",
            "--rest-relative", "--tune", "--tune-grid", "n_states=4,8", "--iterations", "5",
            "--out", tmp_path / "m.npz")
    assert r.returncode == 0, r.stderr
    meta = read_metadata(tmp_path / "m.npz")
    t = meta["provenance"]["tuning"]
    assert t["grid"] == [{"n_states": 4}, {"n_states": 8}] and t["folds"] == 3
    assert meta["params"]["n_states"] == t["chosen"]["n_states"]
    assert f"[train] tuned: {t['chosen']}" in r.stdout
    fo = meta["feature_options"]
    assert fo["size_normalised"] and fo["rest_relative"] and 0.7 < fo["size_a"] < 1.1
    # the defaults for positions: own rest + size-normalised, recorded; --no-tune
    r = run("train", tmp_path / "v2", "--features", "positions", "--iterations", "5",
            "--states", "4", "--out", tmp_path / "default.npz")
    assert r.returncode == 0, r.stderr
    meta = read_metadata(tmp_path / "default.npz")
    fo = meta["feature_options"]
    assert fo["size_normalised"] and fo["rest_own"] and "velocity" not in fo
    assert "rest_relative" not in fo and "rest_partner" not in fo
    assert len(fo["rest_a"]) == 3 * len(meta["joint_names_a"]) and 0.7 < fo["size_a"] < 1.1
    assert "tuning" not in meta["provenance"]
    r = run("train", tmp_path / "v2", "--features", "positions", "--iterations", "5",
            "--states", "4", "--no-rest-relative", "--no-size-normalised", "--no-recalibrate",
            "--out", tmp_path / "plain.npz")
    assert r.returncode == 0, r.stderr
    assert "feature_options" not in read_metadata(tmp_path / "plain.npz")
    r = run("train", tmp_path / "v2", "--size-normalised", "--out", tmp_path / "a.npz")
    assert r.returncode == 2 and "need --features positions" in r.stderr
    assert not (tmp_path / "a.npz").exists()


def _pair_files(folder, scales, rng):
    """Interchange files of pseudo-pairs in ONE world frame, face to face 1 m apart, 31 Hz:
    per pair (its name, partner scale, controlled scale) two trials of 'bump' (the partner's
    right hand pushed forward, the controlled person's answers it) and of 'wave' (raised)."""
    from interaction_learning.importers import PairRecording as Rec, interchange
    turn = np.diag([-1.0, -1.0, 1.0])
    for pair, sp, sc in scales:
        for beh, axis in (("bump", 0), ("wave", 2)):
            for k in range(2):
                T = 40 + 3 * k
                P = _person(rng, T).reshape(T, 10, 3)
                C = _person(rng, T).reshape(T, 10, 3)
                s = np.sin(np.linspace(0, np.pi, T - 10)) * (0.25 + 0.05 * k)
                P[10:, 9, axis] += s
                C[10:, 9, axis] += s
                C[:, 9, 0] -= 0.3 * np.sin(np.linspace(0, np.pi, T))      # undo _person's motion
                C = (sc * C) @ turn.T + np.array([1.0, 0.0, 0.0])
                rec = Rec(partner=sp * P, controlled=C, partner_joints=JOINTS,
                          controlled_joints=JOINTS, behavior=beh, group=pair, active=(8, T),
                          times=np.arange(T) / 31.0, rate=31.0, shared_frame=True)
                interchange.save(folder / f"{pair}_{beh}{k}.npz", rec)


THREE_PAIRS = (("pairA", 1.0, 1.0), ("pairB", 0.8, 1.2), ("pairC", 1.2, 0.85))


def pair_bags(tmp_path, pairs=THREE_PAIRS, seed=3):
    """:func:`_pair_files` imported as a user does (import_skeletons --format npz): the bag
    folder, each pair its group."""
    from test_importers import run
    (tmp_path / "npz").mkdir()
    _pair_files(tmp_path / "npz", list(pairs), np.random.default_rng(seed))
    r = run("import_skeletons", *sorted((tmp_path / "npz").glob("*.npz")), "--format", "npz",
            "--out", tmp_path / "bags", "--quiet")
    assert r.returncode == 0, r.stderr
    return tmp_path / "bags"


@pytest.mark.slow
def test_the_judged_path_uses_person_invariant_features_by_default_and_holds_pairs_out(tmp_path):
    """import_skeletons --format npz, then evaluate --features positions --group-by group with
    the DEFAULT options (how the models are judged on new pairs): the bags keep their pair as
    group (leave-one-pair-out, one fold per pair), the features are the controlled person's own
    rest + size-normalised, and on pairs of different sizes that beats the body-frame metres."""
    from test_importers import run
    from interaction_learning.bagio import read_demonstration_bag
    pair_bags(tmp_path, seed=3)
    man = json.loads((tmp_path / "bags" / "manifest.json").read_text())
    assert sorted({b["group"] for b in man["bags"]}) == ["pairA", "pairB", "pairC"]
    assert read_demonstration_bag(tmp_path / "bags" / man["bags"][0]["path"]).group == "pairA"
    out = {}
    for name, extra in (("default", []), ("off", ["--no-rest-relative", "--no-size-normalised"])):
        r = run("evaluate", tmp_path / "bags", "--features", "positions", "--group-by", "group",
                "--methods", "mean", "ridge", "--quiet", "--json", tmp_path / f"{name}.json", *extra)
        assert r.returncode == 0, r.stderr
        out[name] = json.loads((tmp_path / f"{name}.json").read_text())
        assert [sorted({os.path.basename(t).split("-")[0] for t in f["test"]}) for f in out[name]["folds"]] == [
            ["pairA"], ["pairB"], ["pairC"]]
        assert ("positions (hold_idle_m, recalibrate, rest_own, size_normalised)" in r.stdout) == (name == "default")
    for m in ("mean", "ridge"):
        assert out["default"]["methods"][m]["rmse_cm"] < 0.8 * out["off"]["methods"][m]["rmse_cm"]
    # the project's models: PM-IM's time stages, and the recalibration said off (each fold
    # trains on two pairs, it needs three groups)
    r = run("evaluate", tmp_path / "bags", "--features", "positions", "--group-by", "group",
            "--methods", "pm_im", "--states", "4", "--json", tmp_path / "pm.json")
    assert r.returncode == 0, r.stderr
    assert ("[evaluate] pm_im: answers not recalibrated (the demonstrations have 2 group(s); "
            "the calibration learns from answers to people the model never saw, which needs 3 "
            "or more)") in r.stdout
    assert r.stdout.count("answers not recalibrated") == 1          # said once, not per fold


def test_body_size_takes_the_upper_arm_roots_where_shoulder_names_a_clavicle():
    """BVH (CMU: LeftShoulder at the neck, LeftArm the shoulder proper) and KTH (LShoulder /
    LUArm): the shoulder width is measured between the upper arms' roots."""
    for names in (("Hips", "Neck", "LeftShoulder", "LeftArm", "RightShoulder", "RightArm"),
                  ("hip", "neck", "LShoulder", "LUArm", "RShoulder", "RUArm")):
        P = np.array([[0, 0, 0], [0, 0, .5], [0, .03, .5], [0, .16, .48], [0, -.03, .5],
                      [0, -.16, .48]], float)
        e = measure_size(P, names)
        assert e.scaled and e.used["shoulder_width"] == pytest.approx(REFERENCE_SIZE_M * 0.32 / 0.31)
        assert measure_size(1.2 * P, names).size == pytest.approx(1.2 * e.size)
    # the clavicles alone (6 cm apart) disagree with the trunk: not scaled, and it says so
    e = measure_size(P[[0, 1, 2, 4]], ("hip", "neck", "LShoulder", "RShoulder"))
    assert not e.scaled and "disagree" in e.reason


def test_position_feature_defaults_of_the_command_line_tools():
    """train / evaluate: the controlled person's own rest + size-normalised + idle joints held
    at the own rest for positions (what
    the development protocol keeps; the partner's rest and the partner in my frame off) unless
    --no-...; --no-rest-relative turns both rest sides off; nothing for angles unless asked
    (then an error downstream)."""
    from interaction_learning.cli import evaluate as ev, train as tr
    from interaction_learning.cli.feature_flags import feature_options_from
    from interaction_learning.features import DEFAULT_POSITION_OPTIONS
    assert DEFAULT_POSITION_OPTIONS == {"rest_own": True, "size_normalised": True, "hold_idle_m": 0.1,
                                        "recalibrate": True}
    for ap, pre in ((ev.build_parser(), ["b"]), (tr.build_parser(), ["b", "--out", "m.npz"])):
        def opts(*a):
            return feature_options_from(ap.parse_args(pre + list(a)))
        assert opts("--features", "positions") == DEFAULT_POSITION_OPTIONS
        cal = {"recalibrate": True}
        assert opts("--features", "positions", "--no-rest-relative") == {"size_normalised": True, **cal}
        assert opts("--features", "positions", "--no-rest-own") == {"size_normalised": True, **cal}
        assert opts("--features", "positions", "--no-rest-relative", "--no-size-normalised") == cal
        assert opts("--features", "positions", "--no-rest-relative", "--no-size-normalised",
                    "--no-recalibrate") == {}
        # the idle-joint hold needs the own rest: off without it, or when told
        assert opts("--features", "positions", "--hold-idle", "0") == {"rest_own": True,
                                                                        "size_normalised": True, **cal}
        assert opts("--features", "positions", "--hold-idle", "0.2")["hold_idle_m"] == 0.2
        assert opts("--features", "positions", "--no-rest-relative", "--rest-own") == DEFAULT_POSITION_OPTIONS
        assert opts("--features", "positions", "--rest-relative") == dict(DEFAULT_POSITION_OPTIONS,
                                                                          rest_relative=True)
        assert opts("--features", "positions", "--rest-partner", "--partner-in-my-frame") == dict(
            DEFAULT_POSITION_OPTIONS, rest_partner=True, partner_in_my_frame=True)
        assert opts("--features", "positions", "--velocity") == dict(DEFAULT_POSITION_OPTIONS,
                                                                     velocity=True)
        assert opts() == {} and opts("--features", "angles") == {}
        assert opts("--size-normalised") == {"size_normalised": True}      # refused later


def test_position_features_give_pm_im_states_in_time_order_unless_told(tmp_path):
    """The command-line tools' algorithm defaults for positions (methods.POSITION_PARAMS):
    pm_im init time; angles keep the paper's K-means; a given value always wins."""
    from test_importers import run
    from interaction_learning.methods import POSITION_PARAMS, with_position_params
    from interaction_learning.model_io import read_metadata
    assert POSITION_PARAMS == {"pm_im": {"init": "time"}}
    assert with_position_params({}, ["pm_im", "gmr"], "positions") == {"pm_im": {"init": "time"}}
    assert with_position_params({}, ["pm_im"], "angles") == {}
    assert with_position_params({"pm_im": {"init": "kmeans"}}, ["pm_im"], "positions") == {
        "pm_im": {"init": "kmeans"}}
    pair_bags(tmp_path, THREE_PAIRS[:2], seed=4)
    for extra, want in (([], "time"), (["--init", "kmeans"], "kmeans")):
        r = run("train", tmp_path / "bags", "--features", "positions", "--states", "4",
                "--iterations", "3", "--out", tmp_path / "m.npz", *extra)
        assert r.returncode == 0, r.stderr
        assert read_metadata(tmp_path / "m.npz")["params"]["init"] == want


def test_evaluate_tune_features_chooses_per_fold_and_says_so(tmp_path):
    """evaluate --tune-features metres on three pairs: every fold names each method's choice
    between the defaults and the body-frame metres with the inner RMSEs, the JSON keeps it."""
    from test_importers import run
    pair_bags(tmp_path, seed=3)
    r = run("evaluate", tmp_path / "bags", "--features", "positions", "--group-by", "group",
            "--methods", "ridge", "mean", "--tune-features", "metres", "--json", tmp_path / "t.json")
    assert r.returncode == 0, r.stderr
    res = json.loads((tmp_path / "t.json").read_text())
    assert res["feature_choices"][1] == {"recalibrate": True}          # metres, answers as given
    assert res["feature_choices"][0]["rest_own"] and res["feature_choices"][0]["size_normalised"]
    for f in res["folds"]:
        c = f["feature_choice"]["ridge"]
        assert c["index"] == int(np.argmin(c["inner_rmse_cm"])) and len(c["inner_rmse_cm"]) == 2
        assert f"[evaluate] fold {f['fold']}: ridge features" in r.stdout
    r = run("evaluate", tmp_path / "bags", "--methods", "ridge", "--tune-features")
    assert r.returncode == 2 and "--tune-features needs --features positions" in r.stderr


def test_train_tune_features_chooses_on_the_bags_groups_and_records_it(tmp_path):
    from test_importers import run
    from interaction_learning.model_io import read_metadata
    pair_bags(tmp_path, seed=3)
    r = run("train", tmp_path / "bags", "--features", "positions", "--states", "4", "--iterations",
            "3", "--no-contact-adapt", "--tune-features", "metres", "--out", tmp_path / "m.npz")
    assert r.returncode == 0, r.stderr
    meta = read_metadata(tmp_path / "m.npz")
    c = meta["provenance"]["feature_choice"]
    assert len(c["candidates"]) == 2 and c["index"] == int(np.argmin(c["inner_rmse_cm"]))
    assert c["candidates"][1] == {"recalibrate": True}
    assert "[train] feature options chosen:" in r.stdout
    chosen = c["candidates"][c["index"]]
    assert bool(meta.get("feature_options", {}).get("rest_own")) == bool(chosen.get("rest_own"))
    one = sorted((tmp_path / "bags").glob("pairA*"))
    r = run("train", *one, "--features", "positions", "--tune-features", "--out", tmp_path / "one.npz")
    assert r.returncode != 0 and "the bags have 1 group(s)" in r.stderr
    assert not (tmp_path / "one.npz").exists()
