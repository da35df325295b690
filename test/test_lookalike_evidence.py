"""The look-alike evidence recogniser (interaction_learning.lookalike_evidence) and its report
beside eq. 4 in evaluate (--lookalike-evidence)."""
import json

import numpy as np
import pytest

from interaction_learning.evaluation import Trial, evaluate
from interaction_learning.lookalike_evidence import (EVIDENCE_FEATURES, EvidenceRecognizer,
                                                     EvidenceStream, combine_picks,
                                                     confidence_level, evidence_features)

NAMES = ("spine_chest", "head", "right_shoulder", "left_shoulder", "right_hand", "left_hand")
RH, LH = NAMES.index("right_hand"), NAMES.index("left_hand")


def _partner(kind, rng, T=40, contact=20, size=1.0):
    """A partner in their own body frame (x forward, z up): the right hand reaches forward to
    shoulder height by frame ``contact`` (the same for both kinds), then "back" returns to
    rest and "up" rises above the head. Only what happens after the contact differs."""
    base = np.array([[0, 0, 1.3], [0, 0, 1.6], [0, -0.18, 1.45], [0, 0.18, 1.45],
                     [0.05, -0.2, 1.0], [0.05, 0.2, 1.0]]) * size
    P = np.tile(base, (T, 1, 1))
    t = np.arange(T)
    s = np.clip((t - 6) / (contact - 6), 0, 1)[:, None]
    meet = np.array([0.45, -0.15, 1.4]) * size
    P[:, RH] = base[RH] + s * (meet - base[RH])
    after = np.clip((t - contact) / 10, 0, 1)[:, None]
    goal = base[RH] if kind == "back" else np.array([0.3, -0.15, 1.95]) * size
    P[:, RH] += after * (goal - meet)
    P += rng.normal(0, 2e-3, P.shape)
    return P.reshape(T, -1)


def _trials(n_per_group=2, groups=3, seed=0, **kw):
    rng = np.random.default_rng(seed)
    out = []
    for g in range(groups):
        for kind in ("back", "up"):
            for k in range(n_per_group):
                B = _partner(kind, rng, size=0.9 + 0.1 * g, **kw)
                A = B.copy()          # the controlled person does not matter to the evidence
                out.append(Trial(kind, A, B, f"{kind}{g}{k}", f"g{g}", (6, len(B)),
                                 world={"B_joints": list(NAMES)}))
    return out


def test_the_evidence_is_causal_and_the_stream_equals_the_batch():
    B = _partner("up", np.random.default_rng(1))
    F = evidence_features(B, NAMES)
    assert F.shape == (len(B), len(EVIDENCE_FEATURES)) and np.isfinite(F).all()
    for t in (0, 2, 4, 10, 25):                    # later frames changed: frame t's row is not
        C = B.copy()
        C[t + 1:] += np.random.default_rng(t).normal(0, 0.2, C[t + 1:].shape)
        np.testing.assert_array_equal(evidence_features(C, NAMES)[:t + 1], F[:t + 1])
    stream = EvidenceStream(NAMES)
    rows = np.array([stream.step(b).copy() for b in B])
    np.testing.assert_allclose(rows, F, rtol=0, atol=1e-12)
    stream.reset()
    np.testing.assert_allclose(stream.step(B[0]), F[0], atol=1e-12)
    # what it measures: the contact height at shoulder level, the hand above the head at the end
    col = {n: k for k, n in enumerate(EVIDENCE_FEATURES)}
    assert abs(F[24, col["contact_height"]] - (1.4 - 1.45)) < 0.02
    assert F[-1, col["height_since_contact"]] > 0.4 and F[-1, col["hand_height"]] > 0.4


def test_separable_only_after_contact_recognised_after_not_before():
    train, test = _trials(seed=0), _trials(groups=2, seed=5)
    rec = EvidenceRecognizer(window=5).fit(train)
    assert rec.classes_ == ["back", "up"] and rec.coef_.shape == (len(EVIDENCE_FEATURES), 2)
    assert rec.cross_fitted_ and rec.held_out_frames_ > 0 and 0.5 < rec.confidence_level_ <= 1.0
    before = after = 0.0
    for tr in test:
        p = rec.predict_proba(tr.B)
        truth = rec.classes_.index(tr.behavior)
        assert np.allclose(p.sum(axis=1), 1.0)
        before += p[8:20, truth].mean() / len(test)
        after += (rec.predict(tr.B)[32:] == tr.behavior).mean() / len(test)
    assert 0.3 < before < 0.7          # before the contact the two cannot be told apart
    assert after > 0.95                # well after it they are
    assert rec.score(test) > 0.6
    # the online recogniser equals the batch path frame by frame
    B = test[0].B
    on = rec.online()
    steps = [on.step(b) for b in B]
    np.testing.assert_allclose([s[0] for s in steps], rec.predict_proba(B), atol=1e-12)
    assert [s[1] for s in steps] == list(rec.selection(B))
    p = rec.predict_proba(B)
    assert [s[2] for s in steps] == [int(np.argmax(r)) if r.max() >= rec.confidence_level_ else -1
                                     for r in p]


def test_deterministic_and_round_trip_bitwise():
    train = _trials()
    a, b = EvidenceRecognizer().fit(train), EvidenceRecognizer().fit(train)
    np.testing.assert_array_equal(a.coef_, b.coef_)
    assert a.confidence_level_ == b.confidence_level_
    # groups given explicitly are the trials' own: the same fit; one group per trial differs
    g = EvidenceRecognizer().fit(train, groups=[t.group for t in train])
    assert g.confidence_level_ == a.confidence_level_ and g.held_out_frames_ == a.held_out_frames_
    each = EvidenceRecognizer().fit(train, groups=range(len(train)))
    np.testing.assert_array_equal(each.coef_, a.coef_)          # the model itself: all trials
    assert each.held_out_frames_ == a.held_out_frames_ == a.n_frames_
    arrays, info = a.to_arrays()
    info = json.loads(json.dumps(info))                 # what a model file keeps
    c = EvidenceRecognizer.from_arrays({k: np.array(v) for k, v in arrays.items()}, info)
    for k in ("coef_", "intercept_", "feature_mean_", "feature_scale_"):
        np.testing.assert_array_equal(getattr(c, k), getattr(a, k))
    assert (c.classes_, c.joint_names_, c.confidence_level_, c.get_params()) == (
        a.classes_, a.joint_names_, a.confidence_level_, a.get_params())
    np.testing.assert_array_equal(c.predict_proba(train[0].B), a.predict_proba(train[0].B))
    bad = dict(arrays, coef=arrays["coef"][:3])
    with pytest.raises(ValueError, match="'coef'"):
        EvidenceRecognizer.from_arrays(bad, info)
    with pytest.raises(ValueError, match="'feature_scale'"):
        EvidenceRecognizer.from_arrays(dict(arrays, feature_scale=-arrays["feature_scale"]), info)
    with pytest.raises(ValueError, match="confidence_level"):
        EvidenceRecognizer.from_arrays(arrays, dict(info, confidence_level=3.0))


def test_one_group_cannot_cross_fit_the_confidence():
    train = [t for t in _trials() if t.group == "g0"]
    rec = EvidenceRecognizer().fit(train)
    assert not rec.cross_fitted_ and rec.confidence_level_ == np.inf
    assert not rec.confident(rec.predict_proba(train[0].B)).any()
    arrays, info = rec.to_arrays()
    assert info["confidence_level"] is None
    assert EvidenceRecognizer.from_arrays(arrays, info).confidence_level_ == np.inf


def test_bad_input_names_the_problem():
    tr = _trials()
    with pytest.raises(ValueError, match="l2"):
        EvidenceRecognizer(l2=-1)
    with pytest.raises(ValueError, match="confidence"):
        EvidenceRecognizer(confidence=1.5)
    with pytest.raises(ValueError, match="unknown parameter"):
        EvidenceRecognizer(random_state=0)
    with pytest.raises(ValueError, match="left hand"):
        evidence_features(tr[0].B[:, :15], NAMES[:5])
    with pytest.raises(ValueError, match=r"B: expected \(frames, 18\)"):
        evidence_features(tr[0].B[:, :12], NAMES)
    nan = tr[0].B.copy()
    nan[3, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        evidence_features(nan, NAMES)
    with pytest.raises(ValueError, match="groups: 2 for 12 trials"):
        EvidenceRecognizer().fit(tr, groups=["a", "b"])
    with pytest.raises(ValueError, match=r"trials\[0\]: has no 'B'"):
        EvidenceRecognizer().fit([object()])
    with pytest.raises(ValueError, match="joint_names"):
        EvidenceRecognizer().fit([Trial("x", t.A, t.B) for t in tr])
    with pytest.raises(RuntimeError, match="not fitted"):
        EvidenceRecognizer().predict(tr[0].B)
    with pytest.raises(ValueError, match="frame: expected 18 values"):
        EvidenceStream(NAMES).step(np.zeros(5))


def test_combine_picks_and_the_confidence_level():
    proba = np.array([[0.9, 0.1], [0.6, 0.4], [0.2, 0.8]])
    # eq. 4's picks index its own names, here in the other order
    assert list(combine_picks(proba, 0.7, np.array([0, 0, 1]), ["a", "b"], ["b", "a"])) == [0, 1, 1]
    assert list(combine_picks(proba, 0.95, np.array([0, 0, 0]), ["a", "b"])) == [0, 0, 0]
    with pytest.raises(ValueError, match="fallback_classes"):
        combine_picks(proba, 0.7, np.zeros(3, int), ["a", "b"], ["a", "c"])
    with pytest.raises(ValueError, match="fallback"):
        combine_picks(proba, 0.7, np.zeros(2, int), ["a", "b"])
    # right above 0.8 only: 0.9 ok, 0.85 ok, 0.8 wrong, 0.7 ok -> 90 % needs p >= 0.85
    assert confidence_level([0.9, 0.85, 0.8, 0.7], [1, 1, 0, 1], 0.9) == 0.85
    assert confidence_level([0.9], [0], 0.9) == np.inf


NEW_KEYS = ("recognition_evidence", "decision_s_evidence", "recognition_combined",
            "decision_s_combined")


def _without_new_keys(res):
    """An evaluate result (or its --json) without the look-alike keys and wall times."""
    out = json.loads(json.dumps(res, default=str))
    for m, s in out["methods"].items():
        per = out["per_behavior"][m] if "per_behavior" in out else s["per_behavior"]
        for v in [s] + list(per.values()):
            for k in NEW_KEYS:
                v.pop(k, None)
    for f in out["folds"]:
        f.pop("lookalike_evidence", None)
    for m in out.get("seconds", {}):
        out["seconds"][m] = 0.0
    return out


def test_evaluate_reports_the_evidence_beside_eq4_and_changes_nothing_else():
    trials = _trials(n_per_group=2, groups=3, seed=2)
    kw = dict(features="positions", group_by="group", params={"pm_im": {"n_states": 6}})
    plain = evaluate(trials, ["pm_im", "mean"], **kw)
    withev = evaluate(_trials(n_per_group=2, groups=3, seed=2), ["pm_im", "mean"],
                      lookalike_evidence={}, **kw)
    assert _without_new_keys(withev) == _without_new_keys(plain)
    for k in NEW_KEYS:
        assert k not in plain["methods"]["pm_im"]
    s = withev["methods"]["pm_im"]
    assert 0.6 < s["recognition_evidence"] <= 1.0 and 0.0 <= s["decision_s_evidence"] <= 4.0
    assert 0.0 <= s["recognition_combined"] <= 1.0 and s["decision_s_combined"] >= 0.0
    for b in ("back", "up"):
        v = withev["per_behavior"]["pm_im"][b]
        assert all(v[k] is not None for k in NEW_KEYS)
    assert all(withev["methods"]["mean"][k] is None for k in NEW_KEYS)   # selects nothing
    levels = [f["lookalike_evidence"] for f in withev["folds"]]
    assert len(levels) == 3 and all(f["cross_fitted"] and 0.5 < f["confidence_level"] <= 1.0
                                    for f in levels)
    with pytest.raises(ValueError, match="lookalike_evidence: needs features 'positions'"):
        evaluate(trials, ["mean"], features="angles", lookalike_evidence={})
    with pytest.raises(ValueError, match="l2"):
        evaluate(trials, ["mean"], features="positions", lookalike_evidence={"l2": -1})


def _library_with_evidence(trials):
    from interaction_learning.library import InteractionLibrary
    demos = {}
    for t in trials:
        demos.setdefault(t.behavior, []).append((t.A, t.B))
    lib = InteractionLibrary("pm_im", n_states=6, random_state=0).fit(demos)
    lib.evidence = EvidenceRecognizer(window=lib.window, hysteresis=lib.hysteresis).fit(trials)
    return lib


def test_model_file_keeps_the_recogniser_and_the_engine_reports_its_pick(tmp_path):
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.model_io import ModelFileError, load_library, save_library
    trials = _trials(seed=3)
    lib = _library_with_evidence(trials)
    path = tmp_path / "m.npz"
    save_library(path, lib, NAMES, NAMES, 10.0, features="positions")
    back, meta = load_library(path)
    assert meta["lookalike_evidence"]["classes"] == ["back", "up"]
    np.testing.assert_array_equal(back.evidence.coef_, lib.evidence.coef_)
    eng = InteractionEngine.load(path)
    B = _trials(groups=1, seed=9)[-1].B                      # an "up" partner
    picks = [eng.step(eng.value_names_b, b) for b in B]
    assert [r.evidence_behavior for r in picks] == list(lib.evidence.predict(B))
    assert picks[-1].evidence_behavior == "up" and picks[-1].combined_behavior == "up"
    sure = lib.evidence.confident(lib.evidence.predict_proba(B))
    eq4 = [r.behavior for r in picks]
    own = lib.evidence.predict_proba(B).argmax(axis=1)
    assert [r.combined_behavior for r in picks] == [
        lib.evidence.classes_[o] if s else e for o, s, e in zip(own, sure, eq4)]
    eng.reset()
    assert eng.step(eng.value_names_b, B[0]).evidence_behavior == picks[0].evidence_behavior
    # without it: None, and a file whose recogniser does not fit the library is refused
    plain = _library_with_evidence(trials)
    plain.evidence = None
    save_library(tmp_path / "p.npz", plain, NAMES, NAMES, 10.0, features="positions")
    r = InteractionEngine.load(tmp_path / "p.npz").step(eng.value_names_b, B[0])
    assert r.evidence_behavior is None and r.combined_behavior is None
    with pytest.raises(ValueError, match="rate"):
        save_library(tmp_path / "r.npz", lib, NAMES, NAMES, 20.0, features="positions")
    import zipfile
    with zipfile.ZipFile(path) as z, zipfile.ZipFile(tmp_path / "bad.npz", "w") as out:
        for item in z.infolist():
            data = z.read(item)
            if item.filename == "evidence/coef.npy":
                import io
                buf = io.BytesIO()
                np.save(buf, np.zeros((3, 2)))
                data = buf.getvalue()
            out.writestr(item, data)
    with pytest.raises(ModelFileError, match="look-alike evidence: array 'coef'"):
        load_library(tmp_path / "bad.npz")


def test_train_refuses_the_evidence_with_one_group():
    from types import SimpleNamespace
    from interaction_learning.cli.train import TrainingError, fit_lookalike_evidence
    trials = [t for t in _trials() if t.group == "g0"]
    meta = {b: [SimpleNamespace(active=t.active, group=t.group) for t in trials if t.behavior == b]
            for b in ("back", "up")}
    demos = {b: [(t.A, t.B) for t in trials if t.behavior == b] for b in ("back", "up")}
    data = SimpleNamespace(features="positions", joint_names_b=list(NAMES), demos=demos, meta=meta)
    with pytest.raises(TrainingError, match="at least two groups"):
        fit_lookalike_evidence(data, {}, 10, 2.0, 10.0, print)
    with pytest.raises(TrainingError, match="--features positions"):
        fit_lookalike_evidence(SimpleNamespace(**dict(data.__dict__, features="angles")), {}, 10, 2.0,
                               10.0, print)
    for b in demos:                      # two groups: fitted, its level cross-fitted
        meta[b] = [SimpleNamespace(active=m.active, group=f"p{k}") for k, m in enumerate(meta[b])]
    lines = []
    rec = fit_lookalike_evidence(data, {}, 10, 2.0, 10.0, lines.append)
    assert rec.cross_fitted_ and "cross-fitted over 2 groups" in lines[0]


def test_evaluate_cli_on_nuisi_look_alikes_adds_keys_and_changes_nothing(tmp_path, installed_env,
                                                                        capsys):
    """The NuiSI fist bump and high five (one person pair, shared frame), a few repetitions
    each: evaluate --json without the flag is the same file with the flag minus its keys."""
    import subprocess
    from conftest import INSTALL, shared_path
    from interaction_learning.cli import evaluate as cli
    src = [shared_path("mocap", "nuisi", "v1", f) for f in ("fistbump1_agent1.npz",
                                                            "highfive1_agent1.npz")]
    exe = INSTALL / "interaction_learning" / "lib" / "interaction_learning"
    subprocess.run([str(exe / "import_skeletons"), *src, "--format", "nuisi-v1",
                    "--register-shared-frame", "--out", tmp_path / "v1s"], check=True,
                   capture_output=True, env=installed_env, timeout=300)
    bags = sorted((tmp_path / "v1s").glob("fistbump1-r0[0-4]")) + sorted(
        (tmp_path / "v1s").glob("highfive1-r0[0-4]"))
    common = [*map(str, bags), "--features", "positions", "--methods", "pm_im", "mean",
              "--states", "6", "--no-contact-adapt", "--quiet"]
    assert cli.main(common + ["--json", str(tmp_path / "a.json")]) == 0
    plain_out = capsys.readouterr().out
    assert cli.main(common + ["--json", str(tmp_path / "b.json"), "--lookalike-evidence"]) == 0
    flag_out = capsys.readouterr().out
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert _without_new_keys(b) == _without_new_keys(a) == json.loads(json.dumps(a))
    strip = lambda t: [ln.split("(")[0] for ln in t.splitlines()]  # noqa: E731 (wall time)
    assert strip(flag_out)[:len(strip(plain_out))] == strip(plain_out)
    assert "Look-alike evidence beside eq. 4" in flag_out
    s = b["methods"]["pm_im"]
    assert 0.5 <= s["recognition_evidence"] <= 1.0 and 0.0 <= s["recognition_combined"] <= 1.0
    assert set(s["per_behavior"]) == {"fistbump", "highfive"}
    assert all(k in s["per_behavior"]["fistbump"] for k in NEW_KEYS)
    assert b["methods"]["mean"]["recognition_evidence"] is None
    assert all("confidence_level" in f["lookalike_evidence"] for f in b["folds"])
    assert cli.main(common[:-1] + ["--features", "angles", "--lookalike-evidence"]) == 2
    assert "--lookalike-evidence needs --features positions" in capsys.readouterr().err


def test_the_inference_node_publishes_the_evidence_beside_eq4(ros_context, tmp_path):
    """interaction_inference with a model file holding the recogniser: every
    BehaviorLikelihoods message carries the evidence's pick and the combination beside eq. 4's
    selection, as the engine computes them; a model without it leaves both empty."""
    from rclpy.parameter import Parameter
    from conftest import driver_and_executor, spin_until
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.model_io import save_library
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_msgs.msg import AgentPosture, BehaviorLikelihoods
    lib = _library_with_evidence(_trials(seed=3))
    path = tmp_path / "m.npz"
    save_library(path, lib, NAMES, NAMES, 10.0, features="positions")
    lib.evidence = None
    save_library(tmp_path / "plain.npz", lib, NAMES, NAMES, 10.0, features="positions")
    B = _trials(groups=1, seed=9)[-1].B                      # an "up" partner
    for model, with_evidence in ((path, True), (tmp_path / "plain.npz", False)):
        eng = InteractionEngine.load(model)
        want = [eng.step(eng.value_names_b, b) for b in B]
        node = InteractionInferenceNode(context=ros_context,
                                        parameter_overrides=[Parameter("model", value=str(model))])
        with driver_and_executor(ros_context, node, name="probe") as (drv, ex):
            got = []
            drv.create_subscription(BehaviorLikelihoods, "/interaction/behaviors", got.append, 100)
            pub = drv.create_publisher(AgentPosture, "/interaction/observed", 100)
            assert spin_until(ex, lambda: pub.get_subscription_count() > 0
                              and node.pub_behaviors.get_subscription_count() > 0, 5.0)
            for t, b in enumerate(B):
                m = AgentPosture()
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(t * 100_000_000, 1_000_000_000)
                m.header.frame_id = "partner"
                m.joint_names = list(eng.value_names_b)
                m.angles = b.tolist()
                m.tracking_state = AgentPosture.TRACKING_TRACKED
                pub.publish(m)
                n = t + 1
                assert spin_until(ex, lambda: len(got) >= n, 5.0), (t, len(got))
        assert [m.selected_behavior for m in got] == [r.behavior for r in want]
        if with_evidence:
            assert [m.evidence_behavior for m in got] == [r.evidence_behavior or "" for r in want]
            assert [m.combined_behavior for m in got] == [r.combined_behavior or "" for r in want]
            assert got[-1].evidence_behavior == "up"
        else:
            assert {m.evidence_behavior for m in got} == {""} == {m.combined_behavior for m in got}
