"""Anticipation (issue 22): the response k frames ahead and the partner's forecast.

The HMMs' propagated state equals alpha A^k computed directly; lookahead 0 is the old path
bit for bit; online == offline with a lookahead; the model files keep PPCA-IM's latent
dynamics; the forecast has the documented shape and is the propagated partner emission."""
import numpy as np
import pytest

from interaction_learning.library import InteractionLibrary
from interaction_learning.synthetic import demos

PARAMS = {"pm_im": dict(n_states=6, n_iter=5), "hmm_ppca_im": dict(n_states=5, n_iter=5),
          "ppca_im": dict(tau=3, n_components=3)}


@pytest.fixture(scope="module")
def libs():
    d = demos(n_behaviors=2, n_trials=3, seed=1, T=40)
    return {a: InteractionLibrary(a, **p).fit(d) for a, p in PARAMS.items()}, d


def test_pm_im_propagated_posterior_is_alpha_times_a_power(libs):
    lib = libs[0]["pm_im"]
    B = libs[1]["b0"][0][1]
    st = lib.model.stepper()
    for b in B[:15]:
        st.step(b)
    f = st._filters[0][1]
    for h in range(2):
        direct = f.alpha[h]
        for _ in range(3):
            direct = direct @ f.models[h].transmat_
        np.testing.assert_allclose(f.posterior_ahead(h, 3), direct, rtol=1e-12, atol=1e-15)
        m = lib.model.estimators_[h]
        mean, _ = st.response(h, frames_ahead=3)
        np.testing.assert_allclose(mean, direct @ m.means_a_, rtol=1e-10, atol=1e-12)


def test_hmm_ppca_response_ahead_uses_propagated_weights(libs):
    lib = libs[0]["hmm_ppca_im"]
    B = libs[1]["b1"][0][1]
    st = lib.model.stepper()
    for b in B[:12]:
        st.step(b)
    m = lib.model
    sl = m.online_view().block(1)
    A = m.transmat_[sl, sl]
    st2 = lib.model.stepper()
    for b in B[:12]:
        st2.step(b)
    # the same response with the state weights replaced by w A^2, by hand
    w = st._w[sl].copy()
    st2._w[sl] = w @ A @ A
    np.testing.assert_allclose(st.response(1, frames_ahead=2)[0], st2.response(1)[0], rtol=1e-10)


@pytest.mark.parametrize("algo", list(PARAMS))
def test_lookahead_zero_is_the_old_path_and_online_equals_offline(libs, algo):
    lib, d = libs[0][algo], libs[1]
    B = d["b1"][1][1]
    plain = lib.predict(B)
    zero = lib.predict(B, frames_ahead=0)
    assert plain["mean"].tobytes() == zero["mean"].tobytes()
    assert plain["variance"].tobytes() == zero["variance"].tobytes()
    ahead = lib.predict(B, frames_ahead=2.5)
    on = lib.online()
    on.frames_ahead = 2.5
    rows = np.array([on.step(b).mean for b in B])
    np.testing.assert_array_equal(rows, ahead["mean"])
    assert not np.allclose(ahead["mean"], plain["mean"])
    # 2.5 frames: halfway between the 2- and 3-frame answers
    two, three = lib.predict(B, frames_ahead=2)["mean"], lib.predict(B, frames_ahead=3)["mean"]
    np.testing.assert_allclose(ahead["mean"], 0.5 * (two + three), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("algo", list(PARAMS))
def test_forecast_shape_and_first_step(libs, algo):
    lib, d = libs[0][algo], libs[1]
    on = lib.online()
    B = d["b0"][2][1]
    for b in B[:20]:
        on.step(b)
    mean, var = on.forecast(5)
    assert mean.shape == var.shape == (5, B.shape[1])
    assert np.all(np.isfinite(mean)) and np.all(var >= 0)
    if algo == "pm_im":
        f = on.stepper._filters[0][1]
        h = on.selector.current
        w = f.alpha[h] @ f.models[h].transmat_
        np.testing.assert_allclose(mean[0], w @ f.models[h].means_b_, rtol=1e-10, atol=1e-12)


def test_ppca_latent_dynamics_survive_the_model_file(libs, tmp_path):
    from interaction_learning.model_io import load_library, save_library
    lib = libs[0]["ppca_im"]
    path = tmp_path / "p.npz"
    save_library(path, lib, [f"a{i}" for i in range(6)], [f"b{i}" for i in range(6)], 10.0)
    back, _ = load_library(path)
    B = libs[1]["b0"][0][1]
    np.testing.assert_allclose(back.predict(B, frames_ahead=3)["mean"], lib.predict(B, frames_ahead=3)["mean"])


def test_the_former_lookahead_names_still_work_with_a_deprecation_warning(libs):
    """predict(lookahead=) and OnlinePredictor.lookahead counted frames: now frames_ahead."""
    lib = libs[0]["pm_im"]
    B = libs[1]["b1"][1][1]
    with pytest.warns(DeprecationWarning, match="frames_ahead"):
        old = lib.predict(B, lookahead=2)["mean"]
    np.testing.assert_array_equal(old, lib.predict(B, frames_ahead=2)["mean"])
    on = lib.online()
    with pytest.warns(DeprecationWarning, match="frames_ahead"):
        on.lookahead = 1.5
    assert on.frames_ahead == 1.5


def test_bad_lookahead_is_refused(libs):
    on = libs[0]["pm_im"].online()
    with pytest.raises(ValueError, match="lookahead"):
        on.frames_ahead = -1
    with pytest.raises(ValueError, match="lookahead"):
        on.stepper.response(0, frames_ahead=1.5)


def _lag_trials(n=3, T=40):
    """Positions: A follows B one frame late (two behaviours, one group per repetition)."""
    from interaction_learning.evaluation import Trial
    rng = np.random.default_rng(0)
    out = []
    for sign, kind in ((1, "up"), (-1, "down")):
        for i in range(n):
            z = np.linspace(0, 1, T)
            s = sign * np.sin(np.pi * z)
            B = np.stack([s, 0 * z, z, 0 * z, s, 0.5 * z], 1) * 0.3 + rng.normal(0, 0.003, (T, 6))
            out.append(Trial(kind, np.vstack([B[:1], B[:-1]]) * 0.8, B, f"{kind}{i}", f"g{i}", (5, T - 5)))
    return out


def test_evaluate_lookahead_keys_and_baselines():
    from interaction_learning.evaluation import evaluate, trial_errors
    res = evaluate(_lag_trials(), ["pm_im", "ridge"], features="positions", group_by="group",
                   params={"pm_im": {"n_states": 6, "n_iter": 5}, "ridge": {"tau": 2}},
                   rate=10.0, lookahead_s=0.3)
    m = res["methods"]
    assert res["lookahead_s"] == 0.3 and res["lookahead_frames"] == 3
    for name in ("pm_im", "ridge"):
        assert {name, f"{name}/hold_last", f"{name}/const_velocity", f"{name}/now"} <= set(m)
        assert all(np.isfinite(m[k]["rmse_cm"]) for k in m)
    assert m["pm_im"]["anticipates"] and not m["ridge"]["anticipates"]
    # a method that cannot anticipate is scored as its own hold-last
    assert m["ridge"]["rmse_cm"] == m["ridge/hold_last"]["rmse_cm"]
    # the baselines by hand on one trial: hold-last = the answer 3 frames before, constant
    # velocity = that answer plus 3 times its last change; scored on frames >= 3 of the active part
    from interaction_learning.evaluation import lookahead_variants, make_method
    tr = _lag_trials()
    demos = {}
    for t in tr[1:]:
        demos.setdefault(t.behavior, []).append((t.A, t.B))
    meth = make_method("ridge", {"tau": 2}).fit(demos)
    now, _ = meth.run(tr[0].B)
    v, scored = lookahead_variants(meth, tr[0], 3)
    assert scored.active == (5, 35)
    np.testing.assert_array_equal(v["/hold_last"][0][10], now[7])
    np.testing.assert_allclose(v["/const_velocity"][0][10], now[7] + 3 * (now[7] - now[6]))
    assert trial_errors(v["/now"][0], scored, "positions")["n_cm"] == 30 * 2


def test_evaluate_former_lookahead_keyword_is_seconds_with_a_deprecation_warning():
    from interaction_learning.evaluation import evaluate
    with pytest.warns(DeprecationWarning, match="lookahead_s"):
        res = evaluate(_lag_trials(), ["ridge"], features="positions", group_by="group",
                       rate=10.0, lookahead=0.3)
    assert res["lookahead_s"] == 0.3 and res["lookahead_frames"] == 3
    with pytest.raises(TypeError, match="lookahead_s"):
        evaluate(_lag_trials(), ["ridge"], lookahead=0.3, lookahead_s=0.3)


def test_evaluate_lookahead_zero_equals_now():
    from interaction_learning.evaluation import evaluate
    res = evaluate(_lag_trials(), ["pm_im"], features="positions", group_by="group",
                   params={"pm_im": {"n_states": 6, "n_iter": 5}}, lookahead_s=0.0)
    m = res["methods"]
    assert m["pm_im"]["rmse_cm"] == m["pm_im/hold_last"]["rmse_cm"] == m["pm_im/now"]["rmse_cm"] \
        == m["pm_im/const_velocity"]["rmse_cm"]


def test_evaluate_cli_lookahead_json(tmp_path):
    import json
    from conftest import REPO
    from interaction_learning.cli.evaluate import main
    out = tmp_path / "e.json"
    assert main([str(REPO / "bags" / "high_five"), "--methods", "pm_im", "--states", "6",
                 "--lookahead", "0.2", "--json", str(out), "--quiet"]) == 0
    res = json.loads(out.read_text())
    assert res["lookahead_s"] == 0.2 and res["lookahead_frames"] == 2
    assert set(res["methods"]) == {"pm_im", "pm_im/hold_last", "pm_im/const_velocity", "pm_im/now"}
    assert all({"rmse_cm", "recognition", "decision_s"} <= set(s) for s in res["methods"].values())


def test_a_stepper_without_lookahead_refuses_it():
    from interaction_learning.models.base import Stepper

    class Old(Stepper):
        behaviors = ["x"]

        def reset(self):
            pass

        def step(self, b):
            return np.zeros(1)

        def response(self, h):
            return np.zeros(1), np.zeros(1)
    assert "cannot anticipate" in Old().anticipation_problem()
