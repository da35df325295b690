"""Person-invariant features that survive real captures: a body size from several segments
checked against each other (no scaling where they disagree, and it says which), the rest
posture per side, the partner in the controlled person's frame (offline == online, the engine
included), and the command-line defaults the development protocol chose."""
from interaction_ros import blas_threads  # noqa: F401,I001  (one BLAS thread: small matrices)

import numpy as np
import pytest

from interaction_learning.features import (REFERENCE_SIZE_M, FeatureTransform, measure_size,
                                           partner_relative, position_features, body_frame,
                                           transform_demos)

# the judged recordings' eight upper-body points
EIGHT = ("spine_chest", "head", "right_shoulder", "left_shoulder", "right_elbow", "left_elbow",
         "right_hand", "left_hand")
_BASE = np.array([[0, 0, .30], [0, 0, .76], [0, -.155, .30], [0, .155, .30], [0, -.17, .02],
                  [0, .17, .02], [.05, -.2, -.25], [.05, .2, -.25]])


def _eight(rng, T=30, scale=1.0, move=0.3):
    """(T, 8, 3) of the eight points, at rest then the right hand pushed forward."""
    P = np.repeat(_BASE[None], T, axis=0) + rng.normal(0, .002, (T, 8, 3))
    P[10:, 6, 0] += move * np.sin(np.linspace(0, np.pi, T - 10))
    return scale * P


def test_size_from_several_segments_scales_with_the_person_and_says_which():
    rng = np.random.default_rng(0)
    P = _eight(rng)
    e = measure_size(P[:5], EIGHT)
    assert e.scaled and set(e.used) == {"shoulder_width", "upper_arm_left", "upper_arm_right",
                                        "head_chest"}
    assert e.size == pytest.approx(REFERENCE_SIZE_M, rel=0.03) and e.confidence > 0.5
    assert "head_chest" in e.reason and "shoulder_width" in e.reason
    for c in (0.8, 1.2):
        assert measure_size(c * P[:5], EIGHT).size == pytest.approx(c * e.size, rel=1e-9)


def test_size_leaves_a_narrowed_shoulder_line_out_and_names_it():
    """A depth camera narrows the shoulders of a turned person: that segment disagrees with the
    arms and the head-chest length and is left out (named), the others give the size."""
    rng = np.random.default_rng(1)
    P = _eight(rng)[:5]
    mid = P[:, [2, 3]].mean(axis=1, keepdims=True)
    P[:, [2, 3]] = mid + 0.62 * (P[:, [2, 3]] - mid)      # 38 % narrower
    P[:, 4:6] += P[:, [2, 3]] - _BASE[[2, 3]]              # the elbows hang under the shoulders
    e = measure_size(P, EIGHT)
    assert e.scaled and "shoulder_width" not in e.used
    assert "disagrees" in e.left_out["shoulder_width"] and "shoulder_width" in e.reason
    assert e.size == pytest.approx(REFERENCE_SIZE_M, rel=0.05)


def test_size_refuses_to_scale_when_the_segments_disagree_and_never_falls_back():
    rng = np.random.default_rng(2)
    P = _eight(rng)[:5]
    P[:, 1, 2] = 0.30 + 0.9                                # a head 90 cm above the chest
    P[:, 2, 1], P[:, 3, 1] = -0.06, 0.06                    # shoulders 12 cm apart
    e = measure_size(P, EIGHT)
    assert not e.scaled and e.size == REFERENCE_SIZE_M and e.factor == 1.0
    assert "disagree" in e.reason and e.confidence == 0.0
    assert {"head_chest", "shoulder_width"} <= set(e.left_out)
    # one segment alone is never trusted; none at all: no posture-dependent spread instead
    one = measure_size(P[:, [0, 1]], ("spine_chest", "head"))
    assert not one.scaled and "cannot be checked" in one.reason
    none = measure_size(P[:, [6, 7]], ("right_hand", "left_hand"))
    assert not none.scaled and "no segment" in none.reason
    # the transform then leaves that person in metres, and the record says so
    ft = FeatureTransform(size_normalised=True)
    X = P.reshape(5, -1)
    assert np.allclose(ft.transform_b(X, EIGHT), X)
    good = _eight(rng).reshape(30, -1)
    demos = {"bump": [(good, X), (good, good)]}
    _, rec = transform_demos(demos, {"size_normalised": True}, EIGHT, EIGHT)
    rep = rec["size_report"]
    assert rep["partner"]["unscaled"] == 1 and rep["partner"]["people"] == 2
    assert rep["controlled"]["unscaled"] == 0
    assert rep["partner"]["segments_left_out"]["head_chest"] >= 1


def test_an_unstable_segment_is_left_out():
    rng = np.random.default_rng(3)
    P = _eight(rng, T=10)
    P[::2, 4, 2] -= 0.15                                   # the left... right elbow jumps
    e = measure_size(P, EIGHT)
    assert "upper_arm_right" in e.left_out and "unstable" in e.left_out["upper_arm_right"]
    assert e.scaled


def test_the_rest_posture_per_side():
    rng = np.random.default_rng(4)
    A = _eight(rng).reshape(30, -1) + 0.1
    B = _eight(rng).reshape(30, -1) - 0.2
    own = FeatureTransform(rest_own=True)
    An, back = own.transform_a(A, EIGHT)
    assert np.allclose(An[:5].mean(axis=0), 0, atol=0.01) and np.allclose(back(An), A)
    assert np.array_equal(own.transform_b(B, EIGHT), B)             # the partner untouched
    assert np.allclose(own.inverse_transform_a(An, rest_a=A[0]), An + A[0])
    partner = FeatureTransform(rest_partner=True)
    An, back = partner.transform_a(A, EIGHT)
    assert np.array_equal(An, A) and not partner.rest_a             # the controlled untouched
    Bn = partner.transform_b(B, EIGHT)
    assert np.allclose(Bn[4], B[4] - B[:5].mean(axis=0))
    assert np.array_equal(partner.inverse_transform_a(An, rest_a=A[0]), An)
    both = FeatureTransform(rest_relative=True)
    assert both.rest_a and both.rest_b
    # model files: rest_own records rest_a, rest_partner does not need it
    _, rec = transform_demos({"x": [(A, B)]}, {"rest_own": True}, EIGHT, EIGHT)
    assert len(rec["rest_a"]) == 24 and rec["rest_own"]
    _, rec = transform_demos({"x": [(A, B)]}, {"rest_partner": True}, EIGHT, EIGHT)
    assert "rest_a" not in rec and rec["rest_partner"]


def _shared_frame_pair(rng, T=30, d=1.1):
    """The partner and the controlled person face to face in one world frame."""
    turn = np.diag([-1.0, -1.0, 1.0])
    P = _eight(rng, T) + np.array([0, 0, 1.1])
    C = _eight(rng, T, scale=0.9) @ turn.T + np.array([d, 0.2, 1.0])
    C[10:, 6, 0] -= 0.2 * np.sin(np.linspace(0, np.pi, T - 10))
    return P, C


def test_the_partner_in_my_frame_is_where_their_hands_are_relative_to_me():
    rng = np.random.default_rng(5)
    P, C = _shared_frame_pair(rng)
    A, fa = position_features(C, EIGHT, P)
    B, _ = position_features(P, EIGHT, C)
    rel = partner_relative(fa, P)
    ft = FeatureTransform(partner_in_my_frame=True)
    both = np.concatenate([B, rel], axis=1)
    assert np.array_equal(ft.transform_b(both, EIGHT), rel)
    # my frame: x towards the partner, so their hand is ~d m ahead of me
    assert rel[0, 3 * 6] == pytest.approx(np.linalg.norm((P[0] - C[0]).mean(axis=0)[:2]), abs=0.3)
    # with the contact model's channels kept too, and with size and rest: batch == streaming
    for opts in (dict(partner_in_my_frame=True, partner_relative=True),
                 dict(partner_in_my_frame=True, size_normalised=True, rest_partner=True,
                      rest_own=True)):
        ft = FeatureTransform(**opts)
        batch = ft.transform_b(both, EIGHT)
        ft.reset()
        assert np.array_equal(np.stack([ft.step_b(b, EIGHT) for b in both]), batch)
    assert FeatureTransform(partner_in_my_frame=True, partner_relative=True).transform_b(
        both, EIGHT).shape == both.shape


def test_partner_in_my_frame_drives_the_engine_as_offline(tmp_path):
    """Train on shared-frame trials with the partner in the controlled person's frame, save,
    load into the inference engine, feed it the partner frames (own + partner-relative channels,
    what skeleton_ingest publishes): the engine's answers equal the offline transform + predict
    + inverse."""
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import save_library
    from interaction_learning.models import get_algorithm
    rng = np.random.default_rng(6)
    demos = {}
    for k in range(6):
        P, C = _shared_frame_pair(rng, d=1.0 + 0.05 * k)
        A, fa = position_features(C, EIGHT, P)
        B, _ = position_features(P, EIGHT, C)
        demos.setdefault("bump" if k % 2 else "wave", []).append(
            (A, np.concatenate([B, partner_relative(fa, P)], axis=1)))
    opts = {"partner_in_my_frame": True, "rest_own": True, "size_normalised": True}
    dn, rec = transform_demos(demos, opts, EIGHT, EIGHT)
    lib = InteractionLibrary(get_algorithm("hmm_ppca_im")(n_lags=1)).fit(dn)
    rec["controlled_height"] = 1.0
    path = tmp_path / "m.npz"
    save_library(path, lib, EIGHT, EIGHT, 10.0, features="positions", feature_options=rec)
    eng = InteractionEngine.load(path)
    assert len(eng.value_names_b) == 2 * 24 and eng.value_names_b[24].startswith("robot/")
    Bx = demos["bump"][0][1]
    got = np.stack([eng.step(eng.value_names_b, b).mean for b in Bx])
    ft = FeatureTransform(**opts)
    want = ft.inverse_transform_a(lib.predict(ft.transform_b(Bx, EIGHT))["mean"], rec["size_a"],
                                  rec["rest_a"])
    assert np.allclose(got, want, atol=1e-9)


def test_evaluate_gives_every_method_the_partner_in_my_frame():
    """With partner_in_my_frame every method, baselines too, sees the partner-relative channels
    (the trials' world) instead of the partner's own frame: their answers change, the shapes
    do not, and a trial without a world is refused by name."""
    from interaction_learning.contact import world_info
    from interaction_learning.evaluation import Trial, evaluate
    rng = np.random.default_rng(7)
    trials = []
    for k in range(6):
        P, C = _shared_frame_pair(rng, d=0.9 + 0.1 * k)
        A, fa = position_features(C, EIGHT, P)
        B, _ = position_features(P, EIGHT, C)
        trials.append(Trial("bump", A, B, f"t{k}", f"g{k % 3}", (5, 30),
                            world=world_info(fa, C, P, EIGHT, EIGHT)))
    kw = dict(group_by="group", joint_names=(EIGHT, EIGHT))
    own = evaluate(trials, ["ridge", "nn"], feature_options={"rest_own": True}, **kw)
    mine = evaluate(trials, ["ridge", "nn"], feature_options={"rest_own": True,
                                                              "partner_in_my_frame": True}, **kw)
    for m in ("ridge", "nn"):
        assert mine["methods"][m]["rmse_cm"] != own["methods"][m]["rmse_cm"]
    import dataclasses
    bare = [dataclasses.replace(t, world=None) for t in trials]
    with pytest.raises(ValueError, match="t0"):
        evaluate(bare, ["ridge"], feature_options={"partner_in_my_frame": True}, **kw)
    assert body_frame(trials[0].world["A_world"][0], EIGHT).origin.shape == (3,)
