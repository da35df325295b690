"""The model protocol: an algorithm is its own module plus one registry line.

A tiny constant-mean algorithm, defined here and registered with one line, goes through every
generic part unchanged: train (CLI flags from its PARAMS), the model file, the library's
selection and predict, and the run-time InteractionEngine."""
import numpy as np
import pytest

from conftest import REPO
from interaction_learning import models
from interaction_learning.models.base import Param, PerBehaviorModel, Stepper, read_array
from interaction_learning.synthetic import demos


class _Gaussian:
    """One behaviour: the controlled agent's mean pose; the partner a diagonal Gaussian."""

    def __init__(self, floor):
        self.floor = floor

    def fit(self, trials):
        A = np.concatenate([a for a, _ in trials])
        B = np.concatenate([b for _, b in trials])
        self.mean_a_, self.var_a_ = A.mean(0), A.var(0) + self.floor
        self.mean_b_, self.var_b_ = B.mean(0), B.var(0) + self.floor
        self.n_features_a_, self.n_features_b_ = A.shape[1], B.shape[1]
        return self


class _ConstantStepper(Stepper):
    def __init__(self, behaviors, ests):
        self.behaviors = behaviors
        self._mb = np.stack([e.mean_b_ for e in ests])
        self._vb = np.stack([e.var_b_ for e in ests])
        self._const = -0.5 * np.log(2 * np.pi * self._vb).sum(1)
        self._ests = ests

    def reset(self):
        pass

    def step(self, b):
        return self._const - 0.5 * (((b - self._mb) ** 2) / self._vb).sum(1)

    def response(self, h):
        return self._ests[h].mean_a_, self._ests[h].var_a_


class ConstantMean(PerBehaviorModel):
    name = "constant_mean"
    title = "constant mean"
    PARAMS = (Param("variance_floor", 1e-3, "float", "added to every variance", low=1e-12),)

    def _new_estimator(self, behavior, trials):
        return _Gaussian(self.variance_floor)

    def stepper(self):
        self.check_fitted()
        return _ConstantStepper(self.behaviors_, self.estimators_)

    def _estimator_arrays(self, i, e):
        return {k: getattr(e, k + "_") for k in ("mean_a", "var_a", "mean_b", "var_b")}, {}

    def _estimator_from_arrays(self, i, arrays, entry, da, db):
        e = _Gaussian(self.variance_floor)
        for k, d in (("mean_a", da), ("var_a", da), ("mean_b", db), ("var_b", db)):
            setattr(e, k + "_", read_array(arrays, f"b{i}/{k}", (d,)))
        e.n_features_a_, e.n_features_b_ = da, db
        return e


@pytest.fixture
def registered(monkeypatch):
    # The one registry line an algorithm needs.
    monkeypatch.setitem(models.REGISTRY, "constant_mean", f"{__name__}:ConstantMean")
    return ConstantMean


def test_a_registered_algorithm_runs_through_library_file_and_engine(tmp_path, registered):
    from interaction_learning.inference import InteractionEngine
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import load_library, save_library
    train, test = demos(3, 4, seed=5, T=50), demos(3, 1, seed=6, T=50)
    lib = InteractionLibrary("constant_mean", variance_floor=1e-2).fit(train)
    names_a, names_b = [f"a{i}" for i in range(6)], [f"b{i}" for i in range(6)]
    path = tmp_path / "cm.npz"
    save_library(path, lib, names_a, names_b, 10.0)
    lib2, meta = load_library(path)
    assert meta["algorithm"] == "constant_mean" and meta["params"] == {"variance_floor": 1e-2}
    assert isinstance(lib2.model, ConstantMean) and lib2.behaviors_ == ["b0", "b1", "b2"]
    # Recognition through the generic selection: the partner's mean pose tells the behaviours apart.
    for k, (name, trials) in enumerate(test.items()):
        A, B = trials[0]
        r = lib2.predict(B)
        assert r["mean"].shape == A.shape            # one answer per frame
        np.testing.assert_allclose(r["mean"][-1], lib.model.estimators_[r["selected"][-1]].mean_a_)
        active = np.linalg.norm(B, axis=1) > 1.0
        assert np.mean(r["selected"][active] == k) > 0.8, name
    # The run-time engine, with the partner's joints in another order (mapped by name).
    eng = InteractionEngine.load(path)
    A, B = test["b1"][0]
    order = np.random.default_rng(0).permutation(6)
    out = [eng.step([names_b[i] for i in order], b[order]) for b in B]
    ref = lib2.predict(B)
    assert len(out) == len(B) and [o.selected for o in out] == ref["selected"].tolist()
    np.testing.assert_allclose(np.stack([o.mean for o in out]), ref["mean"])
    peak = int(np.argmax(np.linalg.norm(B, axis=1)))
    assert out[peak].behavior == "b1"
    with pytest.raises(ValueError, match="variance_floor of constant_mean is fixed at training time"):
        InteractionEngine.load(path, overrides={"variance_floor": 1.0})


def test_train_cli_takes_a_registered_algorithm_and_its_flags(tmp_path, registered, capsys):
    from interaction_learning.cli import train
    from interaction_learning.model_io import load_library
    out = tmp_path / "cm.npz"
    rc = train.main([str(REPO / "bags" / "high_five"), str(REPO / "bags" / "handover"), "--out", str(out),
                     "--algorithm", "constant_mean", "--variance-floor", "0.05", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    lib, meta = load_library(out)
    assert meta["params"] == {"variance_floor": 0.05} and sorted(lib.behaviors_) == ["handover", "high_five"]
    with pytest.raises(SystemExit):
        train.main([str(REPO / "bags" / "high_five"), "--out", str(out), "--algorithm", "constant_mean",
                    "--tau", "3"])
    assert "--tau is not an option of constant_mean" in capsys.readouterr().err


def test_benchmark_times_a_registered_algorithm(registered, capsys):
    """benchmark times every registered algorithm (one without a grid of its own: its class
    defaults, once), so a new algorithm is timed without touching the benchmark."""
    from interaction_learning.cli import benchmark
    rows = benchmark.latency_tables(tiny=True)["latency"]
    mine = [r for r in rows if r["algorithm"] == "constant mean"]
    assert [r["behaviors"] for r in mine] == [1, 4] and all(r["path"] == "online" for r in mine)
    assert all(r["median_ms"] > 0 for r in mine)
    assert {r["algorithm"] for r in rows} >= {"PPCA-IM", "PM-IM", "HMM-PPCA-IM", "constant mean"}


def test_unknown_algorithm_is_an_error_everywhere(tmp_path):
    with pytest.raises(ValueError, match="unknown algorithm 'constant_mean'; known: .*pm_im"):
        models.get_algorithm("constant_mean")
    from interaction_learning.cli import train
    with pytest.raises(SystemExit):
        train.main(["x", "--out", str(tmp_path / "m.npz"), "--algorithm", "constant_mean"])


def test_param_parse_and_check():
    p = Param("n_states", 30, "int_or_list", "states", low=1, flag="states")
    assert p.cli_flag == "--states"
    assert p.parse("12") == 12 and p.parse("20:40:10") == [20, 30, 40] and p.parse("4,6") == [4, 6]
    for bad, msg in (("0", ">= 1"), ("x", "whole number"), ("5:2", "bad range"), ("1.5", "whole number")):
        with pytest.raises(ValueError, match=msg):
            p.parse(bad)
    q = Param("n_components", None, "int_or_none", "latent", low=1)
    assert q.parse("auto") is None and q.parse("7") == 7
    r = Param("covariance_type", "full", "str", "cov", choices=("full", "diag"))
    with pytest.raises(ValueError, match="must be one of"):
        r.parse("spherical")


def _state(obj):
    """Every attribute of a model and of the objects it holds (estimators, PPCAs, HMMs), as
    {path: value}, to see what stepping changes."""
    out = {}
    for k, v in vars(obj).items():
        if isinstance(v, list) and v and hasattr(v[0], "__dict__"):
            for i, e in enumerate(v):
                out.update({f"{k}[{i}].{kk}": vv for kk, vv in _state(e).items()})
        elif hasattr(v, "__dict__") and not isinstance(v, type) and k != "_online":
            out.update({f"{k}.{kk}": vv for kk, vv in _state(v).items()})
        else:
            out[k] = dict(v) if isinstance(v, dict) else v    # a cache filled in place shows
    return out


def _same(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b, equal_nan=True)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a is b or a == b


@pytest.mark.parametrize("algorithm", models.algorithm_names())
def test_a_stepper_leaves_its_model_as_it_found_it(algorithm):
    """Each algorithm hands its stepper what it needs once: stepping, responding (now and ahead)
    and forecasting add, change or remove no attribute of the model or of its estimators."""
    d = demos(n_behaviors=2, n_trials=3, seed=2, T=40)
    params = {"n_states": 6, "n_iter": 5} if algorithm != "ppca_im" else {"tau": 4}
    lib = models.get_algorithm(algorithm)(**params).fit(d)
    before = _state(lib)
    st = lib.stepper()
    for b in d["b1"][0][1]:
        st.step(b)
        for h in range(2):
            st.response(h)
            st.response(h, frames_ahead=3)
        st.forecast(1, 4)
    st.reset()
    st.step(d["b0"][0][1][0])
    after = _state(lib)
    assert before.keys() == after.keys(), sorted(set(before) ^ set(after))
    changed = [k for k in before if not _same(before[k], after[k])]
    assert not changed, changed


def test_the_hmm_ppca_online_view_is_read_only():
    d = demos(n_behaviors=2, n_trials=3, seed=2, T=40)
    m = models.get_algorithm("hmm_ppca_im")(n_states=6, n_iter=5).fit(d)
    view = m.online_view()
    with pytest.raises(ValueError, match="read-only"):
        view.transmat[0, 0] = 0.5
    with pytest.raises(AttributeError):
        view.response_model = "ppca"
    assert m.transmat_.flags.writeable      # the model's own arrays stay the model's
