"""Short recordings (the real CMU handshake is 2.5 s, 26 frames at 10 Hz): the defaults adapt
with a warning instead of failing, in the models, in train and in evaluate."""
import subprocess

import numpy as np
import pytest

from conftest import INSTALL, shared_path
from interaction_learning.library import InteractionLibrary
from interaction_learning.models import get_algorithm

EXE = INSTALL / "interaction_learning" / "lib" / "interaction_learning"


def _short_demos(T=13, n=2, seed=0):
    rng = np.random.default_rng(seed)
    z = np.linspace(0, 1, T)[:, None]
    return {"shake": [(np.sin(np.pi * z) * [1.0, 0.5] + rng.normal(0, 0.01, (T, 2)),
                       np.sin(np.pi * z) * [0.3, 1.0, 0.2] + rng.normal(0, 0.01, (T, 3)))
                      for _ in range(n)]}


def test_pm_im_caps_states_at_half_the_frames_with_a_warning():
    demos = _short_demos(T=13, n=2)
    with pytest.warns(UserWarning, match="26 training frames, too few for 30 states; using 13"):
        model = get_algorithm("pm_im")().fit(demos)
    assert model.estimators_[0].n_states == 13
    out = InteractionLibrary(model).predict(demos["shake"][0][1])
    assert out["mean"].shape == (13, 2) and np.all(np.isfinite(out["mean"]))


def test_only_the_defaults_adapt_a_chosen_value_is_an_error():
    demos = _short_demos(T=13, n=2)
    with pytest.raises(ValueError, match="cannot make 40 states from 26"):
        get_algorithm("pm_im")(n_states=40).fit(demos)
    with pytest.raises(ValueError, match="13 frames, too short for tau=15"):
        get_algorithm("ppca_im")(tau=15).fit(demos)


def test_ppca_im_lowers_tau_for_short_trials_with_a_warning():
    demos = _short_demos(T=13, n=2)
    with pytest.warns(UserWarning, match="13 frames, too short for tau=20; using tau=11"):
        model = get_algorithm("ppca_im")(n_components=2).fit(demos)
    assert model.tau == 11
    out = InteractionLibrary(model).predict(demos["shake"][1][1])
    assert out["mean"].shape == (13, 2) and np.all(np.isfinite(out["mean"]))


@pytest.mark.parametrize("algorithm", ["pm_im", "ppca_im"])
def test_train_real_cmu_handshake_with_default_flags(tmp_path, installed_env, algorithm):
    a = shared_path("mocap", "cmu", "18_01.bvh")
    b = shared_path("mocap", "cmu", "19_01.bvh")
    subprocess.run([str(EXE / "bvh_to_bag"), a, b, "--behavior", "shake_hands", "--out", tmp_path / "cmu",
                    "--skip-frames", "1"], check=True, capture_output=True, env=installed_env)
    out = subprocess.run([str(EXE / "train"), tmp_path / "cmu", "--out", tmp_path / "m.npz",
                          "--algorithm", algorithm],
                         capture_output=True, text=True, timeout=300, env=installed_env)
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr
    if algorithm == "pm_im":
        assert "too few for 30 states; using 13" in out.stderr
    from interaction_learning.model_io import load_library
    lib, _ = load_library(tmp_path / "m.npz")
    assert lib.behaviors_ == ["shake_hands"]
