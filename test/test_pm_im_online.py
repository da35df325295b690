"""PM-IM online step: the float32 quadratic-form emission against float64 (densities, filtered
log-likelihoods, responses, behaviour selections on the sample bags)."""
import json

import numpy as np
import pytest

from conftest import MARTIAL_ARTS, REPO
from interaction_learning.dataset import load_training_set
from interaction_learning.models import pm_im
from interaction_learning.models.pm_im import ForwardFilter, PathMapHMM
from interaction_learning.models.quadratic_emission import QuadraticFormEmission
from interaction_learning.synthetic import demos


@pytest.mark.parametrize("ctype", ["full", "diag"])
def test_quadratic_form_equals_the_gaussian_density(ctype):
    data = demos(1, 2, seed=2, T=50, da=9, db=12)["b0"]
    m = PathMapHMM(n_states=10, covariance_type=ctype, n_iter=5, random_state=0).fit(data)
    em = m.emission_b_
    B = data[1][1]
    exact = em.log_prob(B)
    q64 = QuadraticFormEmission(em.means, em.precisions, em.log_norm, dtype=np.float64)
    q32 = QuadraticFormEmission(em.means, em.precisions, em.log_norm, dtype=np.float32)
    got64 = np.array([q64(b).copy() for b in B])
    got32 = np.array([q32(b).copy() for b in B])
    np.testing.assert_allclose(got64, exact, rtol=1e-9, atol=1e-8)
    # float32: bounded relative to the size of the terms (the density spans many nats).
    scale = np.abs(exact).max()
    assert np.abs(got32 - exact).max() < 1e-5 * scale
    assert q32.bytes_per_frame * 2 == q64.bytes_per_frame
    # From covariances directly: the same densities.
    qc = QuadraticFormEmission.from_covariances(em.means, m.covars_b_, dtype=np.float64)
    np.testing.assert_allclose(np.array([qc(b).copy() for b in B]), exact, rtol=1e-9, atol=1e-8)


def test_expanding_around_the_mean_state_keeps_float32_accurate():
    """Frames far from the origin (e.g. positions of a person 3 m away): the raw expansion at
    0 cancels large terms in float32, the centred one does not."""
    data = demos(1, 2, seed=2, T=50, da=9, db=12)["b0"]
    data = [(a, b + 3.0) for a, b in data]
    m = PathMapHMM(n_states=10, n_iter=5, random_state=0).fit(data)
    em = m.emission_b_
    B = data[1][1]
    exact = em.log_prob(B)
    centred = QuadraticFormEmission(em.means, em.precisions, em.log_norm)
    raw = QuadraticFormEmission(em.means, em.precisions, em.log_norm, center=np.zeros(12))
    err_c = np.abs(np.array([centred(b).copy() for b in B]) - exact).max()
    err_r = np.abs(np.array([raw(b).copy() for b in B]) - exact).max()
    assert err_c < 0.1 * err_r, (err_c, err_r)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="precisions"):
        QuadraticFormEmission(np.zeros((3, 2)), np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="dtype"):
        QuadraticFormEmission(np.zeros((3, 2)), np.ones((3, 2)), np.zeros(3), dtype=np.float16)


@pytest.fixture(scope="module")
def martial_arts():
    """The sample martial-arts bags: 12 behaviours, their train and held-out trials at 10 Hz."""
    ma = MARTIAL_ARTS
    entries = json.loads((REPO / "bags" / "manifest.json").read_text())["bags"]
    train = [(e["behavior"], REPO / "bags" / e["path"]) for e in entries
             if e["task"] == "martial_arts" and e["split"] == "train"]
    held = [(e["behavior"], REPO / "bags" / e["path"]) for e in entries
            if e["task"] == "martial_arts" and e["split"] == "held_out"]
    assert ma.is_dir() and len(train) == 36 and len(held) == 12
    return load_training_set(labelled=train).demos, load_training_set(labelled=held).demos


@pytest.mark.parametrize("ctype", ["full", "diag"])
def test_float32_online_step_matches_float64_on_the_sample_bags(martial_arts, ctype):
    train, held = martial_arts
    names = sorted(train)
    models = [PathMapHMM(n_states=20, covariance_type=ctype, n_iter=15, random_state=0).fit(train[n])
              for n in names]
    f64 = ForwardFilter(models, emission_dtype=np.float64)
    f32 = ForwardFilter(models)
    assert f32.emission.dtype == np.float32
    worst_inc = worst_mean = worst_var = 0.0
    frames = 0
    for true_name in names:
        for _, B in held[true_name]:
            f64.reset()
            f32.reset()
            ev64 = np.zeros(len(names))
            ev32 = np.zeros(len(names))
            for b in B:
                i64 = f64.step(b).copy()
                i32 = f32.step(b).copy()
                # float32 error is relative: frames far from every state of a behaviour have
                # log-likelihoods of -1e5 nats; near ones (those that decide) a few nats.
                worst_inc = max(worst_inc, (np.abs(i64 - i32) / (0.01 + 1e-6 * np.abs(i64))).max())
                ev64 += i64
                ev32 += i32
                # Same behaviour selected, and each behaviour's response nearly equal.
                assert np.argmax(ev64) == np.argmax(ev32)
                for h in range(len(names)):
                    m64, v64 = f64.response(h)
                    m32, v32 = f32.response(h)
                    worst_mean = max(worst_mean, np.abs(m64 - m32).max())
                    worst_var = max(worst_var, np.abs(v64 - v32).max())
                frames += 1
    assert frames > 100
    assert worst_inc < 1.0, worst_inc           # |error| < 0.01 nat + 1e-6 |log-likelihood|
    assert worst_mean < 1e-3, worst_mean        # rad, any behaviour (also hopeless ones)
    assert worst_var < 1e-3, worst_var          # rad^2
    print(f"\n{ctype}: float32 vs float64 over {frames} held-out frames: "
          f"log-lik error {worst_inc:.2f} x (0.01 nat + 1e-6 |ll|), response {worst_mean:.2e} rad, variance {worst_var:.2e}")


def test_library_predictions_do_not_flip_with_float32(martial_arts, monkeypatch):
    """The whole library (window evidence + hysteresis selection) on the held-out bags."""
    from functools import partial
    from interaction_learning import library as library_module
    from interaction_learning.library import InteractionLibrary
    train, held = martial_arts
    lib = InteractionLibrary("pm_im", n_states=20, n_iter=15, random_state=0).fit(train)
    runs = {}
    original = pm_im.ForwardFilter
    for dtype in (np.float32, np.float64):
        patched = partial(original, emission_dtype=dtype)
        for module in (library_module, pm_im):     # whichever builds the filters
            if hasattr(module, "ForwardFilter"):
                monkeypatch.setattr(module, "ForwardFilter", patched)
        runs[dtype] = [lib.predict(B) for name in sorted(held) for _, B in held[name]]
    for r32, r64 in zip(runs[np.float32], runs[np.float64]):
        np.testing.assert_array_equal(r32["selected"], r64["selected"])
        np.testing.assert_allclose(r32["mean"], r64["mean"], atol=1e-3)
        np.testing.assert_allclose(r32["log_likelihoods"], r64["log_likelihoods"], rtol=2e-6, atol=0.05)
