"""The rest posture with a confidence: a still start gives the rest of before (the mean of the
first frames), a moving start or a trial active from its first frame is refused and reported,
the refused person gets the still people's mean rest (training, evaluation, the model file),
and the engine streams the same rest as the batch transform (offline == online). Idle joints
held at the own rest: found in training, recorded in the model file, applied online as in
evaluation."""
from interaction_ros import blas_threads  # noqa: F401,I001  (one BLAS thread: small matrices)

import numpy as np
import pytest

from interaction_learning.features import (FeatureTransform, REST_SPREAD_M, check_feature_options,
                                           hold_mask, measure_rest, rest_track, transform_demos)

EIGHT = ("spine_chest", "head", "right_shoulder", "left_shoulder", "right_elbow", "left_elbow",
         "right_hand", "left_hand")
_BASE = np.array([[0, 0, .30], [0, 0, .76], [0, -.155, .30], [0, .155, .30], [0, -.17, .02],
                  [0, .17, .02], [.05, -.2, -.25], [.05, .2, -.25]])


def _person(rng, T=30, moving_start=False, shift=0.0):
    """(T, 24): at rest, the right hand pushed forward from frame 10; ``moving_start``: the
    right hand already sweeping 1.6 m over the first frames (a recording cut mid-motion)."""
    P = np.repeat(_BASE[None], T, axis=0) + rng.normal(0, .002, (T, 8, 3)) + shift
    P[10:, 6, 0] += 0.3 * np.sin(np.linspace(0, np.pi, T - 10))
    if moving_start:
        P[:8, 6, 0] += np.linspace(1.6, 0.0, 8)
    return P.reshape(T, -1)


def test_a_still_start_gives_the_rest_of_before():
    rng = np.random.default_rng(0)
    X = _person(rng)
    e = measure_rest(X)
    assert e.still and e.window == (0, 5) and np.allclose(e.rest, X[:5].mean(axis=0))
    assert e.spread < 0.02 and "frames 0-4" in e.reason
    # the causal rest known at each frame is exactly the old one (mean of the frames so far,
    # frozen after five), whatever the fallback
    old = np.array([X[:min(t + 1, 5)].mean(axis=0) for t in range(len(X))])
    assert np.array_equal(rest_track(X, e, np.full(24, 9.0)), old)
    An, back = FeatureTransform(rest_own=True).transform_a(X, EIGHT, before=12,
                                                           rest_fallback=np.full(24, 9.0))
    assert np.allclose(An, X - old) and np.allclose(back(An), X)


def test_a_moving_start_is_refused_and_gets_the_fallback():
    rng = np.random.default_rng(1)
    X = _person(rng, moving_start=True)
    e = measure_rest(X)
    assert not e.still and e.rest is None and e.spread > REST_SPREAD_M
    assert "refused" in e.reason and "no still" in e.reason
    fb = np.linspace(0, 1, 24)
    r = rest_track(X, e, fb)
    assert np.array_equal(r[4:], np.repeat(fb[None], len(X) - 4, axis=0))
    assert np.allclose(r[:4], np.cumsum(X[:4], axis=0) / np.arange(1, 5)[:, None])
    # active from the first frame: no frame before the interaction, refused from frame 0
    still = _person(rng)
    e0 = measure_rest(still, before=0)
    assert not e0.still and "active from the first frame" in e0.reason
    assert np.array_equal(rest_track(still, e0, fb), np.repeat(fb[None], len(still), axis=0))
    # no fallback: no rest subtracted from that person
    An, _ = FeatureTransform(rest_own=True).transform_a(still, EIGHT, before=0)
    assert np.array_equal(An, still)


def test_training_records_the_refusal_and_the_still_peoples_mean_rest():
    rng = np.random.default_rng(2)
    A1, A2 = _person(rng, shift=0.05), _person(rng, shift=-0.05)
    Am, B = _person(rng, moving_start=True), _person(rng)
    demos = {"push": [(A1, B), (A2, B), (Am, B), (A1, B)]}
    actives = {"push": [(10, 30), (10, 30), (10, 30), (0, 20)]}    # the last: active from 0
    dn, rec = transform_demos(demos, {"rest_own": True, "size_normalised": True}, EIGHT, EIGHT,
                              actives=actives)
    mean_still = np.mean([A1[:5].mean(axis=0), A2[:5].mean(axis=0)], axis=0)
    assert np.allclose(rec["rest_a"], mean_still)
    rep = rec["rest_report"]["controlled"]
    assert rep["people"] == 4 and rep["refused"] == 2
    assert set(rep["why"]) == {"no still 5-frame window in the first 5 frames",
                               "active from the first frame"}
    assert "partner" not in rec["rest_report"]          # rest_partner off: nothing to report
    # the refused person's answers are their displacement from the still people's mean rest
    ft = FeatureTransform(rest_own=True, size_normalised=True)
    want, _ = ft.transform_a(Am, EIGHT, before=10, rest_fallback=mean_still)
    assert np.allclose(dn["push"][2][0], want)
    # an unmarked trial (a mark over the whole trial) is judged by its stillness alone
    _, rec2 = transform_demos({"push": [(A1, B)]}, {"rest_own": True}, EIGHT, EIGHT,
                              actives={"push": [(0, 30)]})
    assert rec2["rest_report"]["controlled"]["refused"] == 0
    # nobody still: no rest for anyone, recorded as a zero rest
    _, rec3 = transform_demos({"push": [(Am, B)]}, {"rest_own": True}, EIGHT, EIGHT)
    assert rec3["rest_report"]["controlled"]["refused"] == 1 and not any(rec3["rest_a"])


def test_the_engine_streams_the_rest_as_the_batch_transform(tmp_path):
    """rest_partner on, a partner whose start moves: the engine (the model file's rest_b as the
    fallback) answers exactly as the offline transform + predict + inverse; the model file
    records the report."""
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import load_library, save_library
    from interaction_learning.models import get_algorithm
    rng = np.random.default_rng(3)
    demos = {"push": [(_person(rng), _person(rng, moving_start=k == 0, shift=0.02 * k))
                      for k in range(4)],
             "wave": [(_person(rng, shift=0.1), _person(rng, shift=-0.03 * k)) for k in range(3)]}
    opts = {"rest_own": True, "rest_partner": True, "size_normalised": True, "hold_idle_m": 0.05}
    dn, rec = transform_demos(demos, opts, EIGHT, EIGHT)
    assert rec["rest_report"]["partner"]["refused"] == 1 and len(rec["rest_b"]) == 24
    # only the right hand moves (0.3 m forward): every other joint is held, for both behaviours
    assert rec["idle_joints"] == {b: [n for n in EIGHT if n != "right_hand"] for b in demos}
    lib = InteractionLibrary(get_algorithm("hmm_ppca_im")(n_lags=1)).fit(dn)
    path = tmp_path / "m.npz"
    save_library(path, lib, EIGHT, EIGHT, 10.0, features="positions", feature_options=rec)
    _, meta = load_library(path)
    assert meta["feature_options"]["rest_report"] == rec["rest_report"]
    eng = InteractionEngine.load(path)
    Bx = _person(rng, moving_start=True)
    got, notes = [], []
    for t, b in enumerate(Bx):
        got.append(eng.step(eng.value_names_b, b).mean)
        c = eng.pop_calibration()
        if c is not None:
            notes.append((t, *c))
    got = np.stack(got)
    assert not eng.transform.rest_estimate_b_.still
    # said once, when the size and rest freeze, and as a refusal (the node logs it as a warning)
    assert len(notes) == 1 and notes[0][0] == eng.transform.calibration_frames - 1
    assert notes[0][2] is True and "rest refused" in notes[0][1]
    assert "trained partners' mean rest is subtracted instead" in notes[0][1]
    assert "size " in notes[0][1]
    # a new stream (tracking lost) calibrates and says so again; a still partner's rest is taken
    eng.reset()
    for b in _person(rng):
        eng.step(eng.value_names_b, b)
        c = eng.pop_calibration() or c
    assert c[1] is False and "rest taken from frames 0-4" in c[0]
    ft = FeatureTransform.from_options(opts)
    Bn = ft.transform_b(Bx, EIGHT, rest_fallback=np.asarray(rec["rest_b"]))
    assert np.allclose(Bn[6:], (Bx[6:] - rec["rest_b"]) * Bn[6, 0] / (Bx[6, 0] - rec["rest_b"][0]))
    pred = lib.predict(Bn)
    keep = hold_mask(rec["idle_joints"], lib.behaviors_, EIGHT)
    want = ft.inverse_transform_a(pred["mean"] * keep[pred["selected"]], rec["size_a"], rec["rest_a"])
    assert np.allclose(got, want, atol=1e-9)
    # the held joints are the trained rest exactly; the right hand is answered
    held = np.flatnonzero(keep[0] == 0)
    assert np.allclose(got[:, held], np.asarray(rec["rest_a"])[held])
    assert np.abs(got[:, 18:21] - np.asarray(rec["rest_a"])[18:21]).max() > 0.05


def test_hold_idle_needs_the_own_rest_and_evaluate_applies_it():
    from interaction_learning.evaluation import Trial, evaluate
    with pytest.raises(ValueError, match="hold_idle_m needs rest_own"):
        check_feature_options({"hold_idle_m": 0.1, "size_normalised": True})
    rng = np.random.default_rng(4)
    trials = [Trial(b, _person(rng, shift=0.01 * k), _person(rng), f"{b}{k}", f"g{k % 3}", (10, 30))
              for k in range(6) for b in ("push", "wave")]
    common = dict(features="positions", group_by="group", joint_names=(EIGHT, EIGHT))
    off = evaluate(trials, ["hmm_ppca_im", "mean"], feature_options={"rest_own": True}, **common)
    on = evaluate(trials, ["hmm_ppca_im", "mean"],
                  feature_options={"rest_own": True, "hold_idle_m": 0.05}, **common)
    assert on["methods"]["mean"]["rmse_cm"] == off["methods"]["mean"]["rmse_cm"]  # no selection
    # every joint but the right hand stays at the person's own rest: no error left there but
    # the noise of the synthetic people (2 mm), less than the model's answer had
    jo, jf = on["methods"]["hmm_ppca_im"]["joint_rmse_cm"], off["methods"]["hmm_ppca_im"]["joint_rmse_cm"]
    assert max(jo[:6] + jo[7:]) < 0.6 and jo[6] == pytest.approx(jf[6])


def test_train_and_evaluate_say_whose_rest_was_refused(tmp_path, capsys):
    """The judged path (interchange files -> bags -> train / evaluate with the defaults): the
    trials of one pair whose ``active`` part starts at their first frame are refused a rest,
    both commands say so, and the model file records it."""
    from interaction_learning.cli import evaluate, train
    from interaction_learning.model_io import read_metadata
    from test_upper_body import _import, _recordings
    (tmp_path / "npz").mkdir()
    paths = _recordings(tmp_path / "npz")
    for p in paths:
        if "pairB" in str(p):                      # cut where the interaction starts
            with np.load(p) as f:
                a = dict(f)
            a["active"] = np.array([0, len(a["t"]) - 5])
            np.savez_compressed(p, **a)
    assert _import(paths, tmp_path / "bags") == 0
    capsys.readouterr()
    assert train.main([str(tmp_path / "bags"), "--features", "positions", "--algorithm",
                       "pm_im", "--states", "6", "--out", str(tmp_path / "m.npz")]) == 0
    out = capsys.readouterr().out
    assert ("[train] rest posture of the controlled people: 8 of 12 people still at the start; "
            "refused 4 (active from the first frame 4)") in out
    rep = read_metadata(tmp_path / "m.npz")["feature_options"]["rest_report"]["controlled"]
    assert rep == {"people": 12, "refused": 4, "why": {"active from the first frame": 4}}
    assert evaluate.main([str(tmp_path / "bags"), "--features", "positions", "--group-by",
                          "group", "--methods", "ridge", "mean"]) == 0
    assert "[evaluate] rest posture of the controlled people: 8 of 12" in capsys.readouterr().out
