"""The answers' calibration on cross-fitted answers (interaction_learning.recalibration): the
least-squares shrinkage and offset per selected behaviour, learnt by the library only from
answers to groups the model never saw (three groups or more, else dropped with the reason),
applied before the contact model online and offline alike, stored in the model file without
pickle and checked there, and switched on by the feature option ``recalibrate`` in evaluate."""
from interaction_ros import blas_threads  # noqa: F401,I001  (one BLAS thread: small matrices)

import numpy as np
import pytest

from interaction_learning.recalibration import MIN_GROUPS, ResponseCalibration


def test_fit_recovers_the_shrinkage_and_offset_per_behaviour_and_joint():
    rng = np.random.default_rng(0)
    T, D = 400, 6                                    # two joints of x, y, z
    P = rng.normal(size=(T, D))
    sel = (np.arange(T) >= T // 2).astype(int)
    Y = np.empty_like(P)
    c = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.5])
    Y[sel == 0] = 0.5 * P[sel == 0] + c                 # behaviour 0: halve, shift
    Y[sel == 1] = 2.0 * P[sel == 1]                     # behaviour 1: would amplify: clipped at 1
    cal = ResponseCalibration().fit([P], [sel], [Y], n_behaviors=3)
    assert np.allclose(cal.weights_[0], 0.5) and np.allclose(cal.offsets_[0], c)
    assert np.allclose(cal.weights_[1], 1.0)
    # never selected: the identity
    assert np.array_equal(cal.weights_[2], np.ones(D)) and not cal.offsets_[2].any()
    assert cal.frames_.tolist() == [T // 2, T // 2, 0]
    # one weight per joint: its three channels share it
    Y2 = P.copy()
    Y2[:, 0] *= 0.0                                    # x of joint 0 not followed at all
    cal2 = ResponseCalibration().fit([P], [np.zeros(T, int)], [Y2], n_behaviors=1)
    assert np.allclose(cal2.weights_[0, :3], 2 / 3, atol=0.05) and np.allclose(cal2.weights_[0, 3:], 1)
    # an answer that never varies is no evidence: weight 0, the truth's mean
    flat = np.zeros((T, D))
    cal3 = ResponseCalibration().fit([flat], [np.zeros(T, int)], [Y], n_behaviors=1)
    assert not cal3.weights_.any() and np.allclose(cal3.offsets_[0], Y.mean(0))


def test_apply_is_apply_all_and_scales_the_variance():
    rng = np.random.default_rng(1)
    P, Y = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    sel = rng.integers(0, 2, 50)
    cal = ResponseCalibration(min_frames=1).fit([P], [sel], [Y + 0.3 * P], n_behaviors=2)
    M = cal.apply_all(sel, P)
    for t in (0, 17, 49):
        m, v = cal.apply(sel[t], P[t], np.ones(3))
        assert np.allclose(m, M[t]) and np.allclose(v, cal.weights_[sel[t]] ** 2)
    # only the active part is learnt from
    act = ResponseCalibration(min_frames=1).fit([P], [sel], [Y], 2, actives=[slice(10, 30)])
    assert act.frames_.sum() == 20


@pytest.mark.parametrize("bad, message", [
    (lambda P, s, Y: ([P], [s], [Y[:, :2]]), "do not match"),
    (lambda P, s, Y: ([P], [s + 5], [Y]), "selects behaviour"),
    (lambda P, s, Y: ([P], [], [Y]), "the same number"),
])
def test_bad_calibration_data_is_named(bad, message):
    P = np.zeros((10, 3))
    with pytest.raises(ValueError, match=message):
        ResponseCalibration().fit(*bad(P, np.zeros(10, int), P), n_behaviors=2)


def _demos(rng, groups, T=40):
    """{behaviour: [(A, B)]}: B a partner's push of size g, A the response, person-specific:
    every group answers with its own gain (what a model cannot know for a new person)."""
    demos, gr = {}, {}
    t = np.linspace(0, 1, T)
    for beh, shape in (("push", np.sin(np.pi * t)), ("wave", np.sin(4 * np.pi * t))):
        for g in range(groups):
            for rep in range(3):
                amp = 0.3 + 0.05 * rep
                B = np.stack([amp * shape, 0.1 * shape, 0 * t], 1) + rng.normal(0, 0.01, (T, 3))
                gain = 0.6 + 0.4 * g / max(1, groups - 1)
                A = np.stack([gain * amp * shape, 0 * t, 0.05 * g + 0 * t], 1) + rng.normal(0, 0.01, (T, 3))
                demos.setdefault(beh, []).append((A, B))
                gr.setdefault(beh, []).append(f"g{g}")
    return demos, gr


def test_the_library_learns_it_from_unseen_groups_and_applies_it_online(tmp_path):
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import load_library, save_library
    from interaction_learning.models import get_algorithm
    rng = np.random.default_rng(2)
    demos, groups = _demos(rng, 4)
    model = lambda: get_algorithm("pm_im")(n_states=6, random_state=0)  # noqa: E731
    plain = InteractionLibrary(model()).fit(demos)
    lib = InteractionLibrary(model(), calibration=ResponseCalibration()).fit(demos, groups=groups)
    assert lib.calibration_report_ == {"on": True, "groups": 4, "folds": 4,
                                       "frames": dict(zip(lib.behaviors_, lib.calibration.frames_.tolist()))}
    assert lib.calibration.frames_.sum() == sum(len(A) for ts in demos.values() for A, _ in ts)
    B = demos["push"][1][1]
    p, r = plain.predict(B), lib.predict(B)
    assert np.array_equal(p["selected"], r["selected"])       # the same model, the same picks
    assert np.allclose(r["mean"], lib.calibration.apply_all(p["selected"], p["mean"]))
    assert not np.allclose(r["mean"], p["mean"])
    # the model file keeps it; the loaded library answers bitwise the same
    path = tmp_path / "m.npz"
    save_library(path, lib, ["j"], ["k"], 10.0, features="positions")
    back, meta = load_library(path)
    assert meta["calibration"] == {"channels_per_joint": 3, "min_frames": 10}
    assert np.array_equal(back.predict(B)["mean"], r["mean"])
    # too few groups: dropped, and the library says why
    few = InteractionLibrary(model(), calibration=ResponseCalibration()).fit(
        demos, groups={h: ["g0"] * len(g) for h, g in groups.items()})
    assert few.calibration is None and few.calibration_report_["on"] is False
    assert f"needs {MIN_GROUPS} or more" in few.calibration_report_["reason"]
    assert np.array_equal(few.predict(B)["mean"], p["mean"])


def test_a_bad_calibration_in_a_model_file_is_refused_naming_it(tmp_path):
    import json
    import zipfile
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import ModelFileError, load_library, save_library
    rng = np.random.default_rng(3)
    demos, groups = _demos(rng, 3)
    lib = InteractionLibrary("pm_im", n_states=4, calibration=ResponseCalibration()).fit(demos, groups=groups)
    path = tmp_path / "m.npz"
    save_library(path, lib, ["j"], ["k"], 10.0, features="positions")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    bad = dict(arrays)
    bad["calibration/weights"] = arrays["calibration/weights"] * 3.0
    np.savez(tmp_path / "bad.npz", **bad)
    with pytest.raises(ModelFileError, match="calibration/weights is outside"):
        load_library(tmp_path / "bad.npz")
    short = {k: v for k, v in arrays.items() if k != "calibration/offsets"}
    np.savez(tmp_path / "short.npz", **short)
    with pytest.raises(ModelFileError, match="calibration/offsets is missing"):
        load_library(tmp_path / "short.npz")
    meta = json.loads(bytes(arrays["meta"]).decode())
    meta.pop("calibration")
    orphan = dict(arrays, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    np.savez(tmp_path / "orphan.npz", **orphan)
    with pytest.raises(ModelFileError, match="without metadata 'calibration'"):
        load_library(tmp_path / "orphan.npz")
    assert zipfile.is_zipfile(path)


def test_evaluate_recalibrates_the_models_only_when_asked():
    from interaction_learning.evaluation import Trial, evaluate
    rng = np.random.default_rng(4)
    demos, groups = _demos(rng, 4)
    trials = [Trial(h, A, B, f"{h}{i}", groups[h][i]) for h, ts in demos.items()
              for i, (A, B) in enumerate(ts)]
    kw = dict(features="positions", group_by="group", params={"pm_im": {"n_states": 6}})
    plain = evaluate(trials, ["pm_im", "ridge"], **kw)
    cal = evaluate(trials, ["pm_im", "ridge"], feature_options={"recalibrate": True}, **kw)
    assert cal["methods"]["ridge"] == plain["methods"]["ridge"]           # baselines: none
    assert cal["methods"]["pm_im"]["rmse_cm"] != plain["methods"]["pm_im"]["rmse_cm"]
    assert cal["methods"]["pm_im"]["recognition"] == plain["methods"]["pm_im"]["recognition"]


def test_train_recalibrates_on_three_pairs_and_the_engine_applies_it(tmp_path):
    """import_skeletons --format npz of three pairs, train --recalibrate: the file keeps the
    calibration and says what it learnt from; the engine answers through it; one pair's
    bags alone: not recalibrated, and said why."""
    from test_importers import run
    from test_partners import pair_bags
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.model_io import read_metadata
    pair_bags(tmp_path, seed=5)
    r = run("train", tmp_path / "bags", "--features", "positions", "--recalibrate", "--states", "4",
            "--iterations", "5", "--no-contact-adapt", "--out", tmp_path / "m.npz")
    assert r.returncode == 0, r.stderr
    assert "[train] answers recalibrated on cross-fitted answers to unseen groups (3 groups, 3 folds)" in r.stdout
    meta = read_metadata(tmp_path / "m.npz")
    rep = meta["feature_options"]["recalibration"]
    assert meta["feature_options"]["recalibrate"] and rep["on"] and rep["groups"] == 3
    eng = InteractionEngine.load(tmp_path / "m.npz")
    cal = eng.predictor.calibration
    assert cal is not None and cal.weights_.shape == (2, 3 * len(meta["joint_names_a"]))
    b = np.zeros(len(eng.value_names_b)) + 0.1
    with_cal = [eng.step(eng.value_names_b, b).mean for _ in range(3)]
    eng.reset()
    eng.predictor.calibration = None
    without = [eng.step(eng.value_names_b, b).mean for _ in range(3)]
    assert not np.allclose(with_cal[-1], without[-1])
    one = sorted((tmp_path / "bags").glob("pairA*"))
    r = run("train", *one, "--features", "positions", "--recalibrate", "--states", "4",
            "--iterations", "5", "--no-contact-adapt", "--out", tmp_path / "one.npz")
    assert r.returncode == 0, r.stderr
    assert "[train] answers not recalibrated: the demonstrations have 1 group(s)" in r.stdout
    assert "calibration" not in read_metadata(tmp_path / "one.npz")


def test_tuned_models_are_recalibrated_too():
    """evaluate --tune: the grid is scored on the model alone, the refitted library is
    recalibrated on the fold's groups like the untuned one."""
    from interaction_learning.evaluation import Trial, evaluate
    from interaction_learning.tuning import InteractionModelCV, tuned_factories
    rng = np.random.default_rng(6)
    demos, groups = _demos(rng, 4)
    cv = InteractionModelCV("pm_im", grid={"n_states": [4, 6]}, max_folds=2,
                            calibration={"channels_per_joint": 3}).fit(demos, groups)
    assert cv.library_.calibration is not None and cv.library_.calibration_report_["groups"] == 4
    trials = [Trial(h, A, B, f"{h}{i}", groups[h][i]) for h, ts in demos.items()
              for i, (A, B) in enumerate(ts)]
    kw = dict(features="positions", group_by="group", feature_options={"recalibrate": True})
    with_cal = evaluate(trials, ["pm_im"], factories=tuned_factories(
        ["pm_im"], grids={"pm_im": {"n_states": [4, 6]}}, max_folds=2,
        calibration={"channels_per_joint": 3}), **kw)
    without = evaluate(trials, ["pm_im"], factories=tuned_factories(
        ["pm_im"], grids={"pm_im": {"n_states": [4, 6]}}, max_folds=2), **kw)
    assert [f["tuning"] for f in with_cal["folds"]] == [f["tuning"] for f in without["folds"]]
    assert with_cal["methods"]["pm_im"]["rmse_cm"] != without["methods"]["pm_im"]["rmse_cm"]


def test_feature_options_chosen_per_fold_by_inner_cross_validation():
    """evaluate_choosing_features(trials, methods, [...]): each outer fold gives each method the candidate with the
    lowest inner leave-one-group-out RMSE over its training groups; one candidate equals a
    plain evaluate with it; the choice and the inner scores are in each fold's entry."""
    from interaction_learning.evaluation import Trial, evaluate
    from interaction_learning.feature_choice import evaluate_choosing_features
    rng = np.random.default_rng(7)
    demos, groups = _demos(rng, 4)
    trials = [Trial(h, A, B, f"{h}{i}", groups[h][i]) for h, ts in demos.items()
              for i, (A, B) in enumerate(ts)]
    kw = dict(features="positions", group_by="group", params={"pm_im": {"n_states": 4}})
    one = evaluate_choosing_features(trials, ["pm_im", "ridge"], [{"recalibrate": True}], **kw)
    plain = evaluate(trials, ["pm_im", "ridge"], feature_options={"recalibrate": True}, **kw)
    assert one["methods"] == plain["methods"] and one["feature_choices"] == [{"recalibrate": True}]
    two = evaluate_choosing_features(trials, ["pm_im", "ridge"], [{}, {"recalibrate": True}], **kw)
    assert len(two["folds"]) == 4
    for f in two["folds"]:
        for m in ("pm_im", "ridge"):
            c = f["feature_choice"][m]
            assert len(c["inner_rmse_cm"]) == 2 and c["index"] == int(np.argmin(c["inner_rmse_cm"]))
        # the baseline has no calibration: both candidates score the same, the first is kept
        assert f["feature_choice"]["ridge"]["index"] == 0
    assert two["methods"]["ridge"] == plain["methods"]["ridge"]
    with pytest.raises(ValueError, match=r"feature_choices\[1\]: unknown option 'bogus'"):
        evaluate_choosing_features(trials, ["ridge"], [{}, {"bogus": True}], **kw)
