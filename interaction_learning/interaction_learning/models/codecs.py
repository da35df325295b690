"""Model-file codecs of the algorithms: their fitted arrays out (``*_arrays``) and back in,
validated (``read_*``), for ``model_io`` (which adds the file name and the algorithm's prefix).

Readers check every array they read (present, numeric, finite, shape, value ranges) and raise
ValueError naming it; they return plain validated arrays, and the algorithm rebuilds its
estimator from them (so this module imports no algorithm). The format is the algorithms' (one
``b<i>/<name>`` set per behaviour for the per-behaviour libraries, flat arrays for HMM-PPCA-IM).
"""
from __future__ import annotations

import numpy as np

__all__ = ["read_array", "ppca_im_arrays", "read_ppca_im", "path_map_arrays", "read_path_map",
           "hmm_ppca_im_arrays", "read_hmm_ppca_im", "read_behaviors"]


def read_array(arrays: dict, key: str, shape: tuple | None = None, ndim: int | None = None,
               kind: str = "f") -> np.ndarray:
    """``arrays[key]`` checked: present, of numeric ``kind`` ("f" float, "i" integer), finite,
    of ``shape`` (None entries match any length) or ``ndim``; ValueError naming the array."""
    if key not in arrays:
        raise ValueError(f"missing array '{key}'")
    arr = np.asarray(arrays[key])
    if kind == "f" and arr.dtype.kind != "f":
        raise ValueError(f"array '{key}' must be floating point, got dtype {arr.dtype}")
    if kind == "i" and arr.dtype.kind not in "iu":
        raise ValueError(f"array '{key}' must be integer, got dtype {arr.dtype}")
    if ndim is None and shape is not None:
        ndim = len(shape)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"array '{key}' has shape {arr.shape}, expected {ndim} dimensions"
                         + (f" {shape}" if shape is not None else ""))
    if shape is not None and any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise ValueError(f"array '{key}' has shape {arr.shape}, expected {shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ValueError(f"array '{key}' has NaN or inf values")
    return np.ascontiguousarray(arr, dtype=np.float64 if kind == "f" else np.int64)


# -- PPCA-IM: per behaviour b<i>/{mean, scale, components, [latent_F, latent_g, latent_Q], [completed]}
def ppca_im_arrays(m, store_training_data: bool) -> tuple[dict, dict]:
    """(arrays, info entry) of one fitted PPCAInteractionModel."""
    p = m.ppca_
    arrays = {"mean": p.mean_, "scale": p.scale_, "components": p.components_}
    if getattr(m, "latent_dynamics_", None) is not None:
        arrays.update(zip(("latent_F", "latent_g", "latent_Q"), m.latent_dynamics_))
    if store_training_data:
        arrays["completed"] = p.completed_
    return arrays, {"n_components": int(p.n_components_), "noise_variance": float(p.noise_variance_),
                    "n_iter": int(p.n_iter_), "converged": bool(p.converged_)}


def read_ppca_im(arrays, i, entry, tau, da, db) -> dict:
    """Behaviour i's validated PPCA-IM arrays: mean, scale, components (q, D), noise_variance,
    completed (or None), latent_dynamics (F, g, Q) (or None: files written before the
    anticipation), n_iter, converged, frames."""
    D = da + db * (int(tau) + 1)
    comp = read_array(arrays, f"b{i}/components", (None, D))
    if not 1 <= comp.shape[0] <= D:
        raise ValueError(f"array 'b{i}/components' has {comp.shape[0]} latent dimensions")
    out = {"components": comp, "mean": read_array(arrays, f"b{i}/mean", (D,)),
           "scale": read_array(arrays, f"b{i}/scale", (D,))}
    if not np.all(out["scale"] > 0):
        raise ValueError(f"array 'b{i}/scale' has values <= 0")
    out["completed"] = (read_array(arrays, f"b{i}/completed", (None, D))
                        if f"b{i}/completed" in arrays else None)
    s2 = float(entry["noise_variance"])
    if not (np.isfinite(s2) and s2 > 0):
        raise ValueError(f"behaviour {i}: noise_variance must be positive, got {s2!r}")
    out["noise_variance"] = s2
    out["n_iter"] = int(entry.get("n_iter", 0))
    out["converged"] = bool(entry.get("converged", True))
    out["frames"] = int(entry.get("frames", 0))
    q = comp.shape[0]
    out["latent_dynamics"] = None
    if f"b{i}/latent_F" in arrays:     # absent in files written before the anticipation
        out["latent_dynamics"] = (read_array(arrays, f"b{i}/latent_F", (q, q)),
                                  read_array(arrays, f"b{i}/latent_g", (q,)),
                                  read_array(arrays, f"b{i}/latent_Q", (q, q)))
    return out


# -- PM-IM: per behaviour b<i>/{startprob, transmat, means_a, covars_a, means_b, covars_b} -----
_PATH_MAP = ("startprob", "transmat", "means_a", "covars_a", "means_b", "covars_b")


def path_map_arrays(m) -> tuple[dict, dict]:
    """(arrays, info entry) of one fitted PathMapHMM."""
    return ({k: getattr(m, k + "_") for k in _PATH_MAP},
            {"n_states": int(m.n_states), "n_iter": int(m.n_iter_),
             "log_likelihood": float(m.log_likelihood_[-1])})


def read_path_map(arrays, i, entry, covariance_type, da, db) -> dict:
    """Behaviour i's validated PM-IM arrays {name: array} (the names of ``path_map_arrays``)
    plus n_states, n_iter and log_likelihood from its info entry."""
    full = covariance_type == "full"
    trans = read_array(arrays, f"b{i}/transmat", ndim=2)
    N = trans.shape[0]
    if trans.shape != (N, N) or N < 1:
        raise ValueError(f"array 'b{i}/transmat' has shape {trans.shape}, expected square")
    out = {"transmat": trans, "startprob": read_array(arrays, f"b{i}/startprob", (N,))}
    for k, arr in (("transmat", out["transmat"]), ("startprob", out["startprob"][None])):
        if np.any(arr < 0) or not np.allclose(arr.sum(axis=1), 1.0, atol=1e-6):
            raise ValueError(f"array 'b{i}/{k}' is not a probability distribution (per row)")
    for agent, d in (("a", da), ("b", db)):
        out[f"means_{agent}"] = read_array(arrays, f"b{i}/means_{agent}", (N, d))
        cov = read_array(arrays, f"b{i}/covars_{agent}", (N, d, d) if full else (N, d))
        if not full and np.any(cov <= 0):
            raise ValueError(f"array 'b{i}/covars_{agent}' has variances <= 0")
        out[f"covars_{agent}"] = cov
    out["n_states"] = N
    out["n_iter"] = int(entry.get("n_iter", 0))
    out["log_likelihood"] = float(entry.get("log_likelihood", np.nan))
    return out


# -- HMM-PPCA-IM: flat arrays over all behaviours' states ---------------------------------------
_HMM_PPCA = ("offset", "scale", "n_states", "means", "components", "noise_variance", "startprob",
             "transmat")


def hmm_ppca_im_arrays(m) -> tuple[dict, dict]:
    """(arrays, info) of a fitted HMMPPCAIM."""
    arrays = {k: getattr(m, k + "_") for k in _HMM_PPCA}
    if m.response_model == "linear":
        arrays["linear_coef"] = m.linear_coef_
        arrays["linear_var"] = m.linear_var_
    return arrays, {"behaviors": list(m.behaviors_)}


def read_behaviors(info) -> list:
    """The ``behaviors`` of a model's info: a non-empty list of distinct strings."""
    behaviors = info.get("behaviors") if isinstance(info, dict) else None
    if not isinstance(behaviors, list) or not behaviors or \
            not all(isinstance(b, str) for b in behaviors) or len(set(behaviors)) != len(behaviors):
        raise ValueError("info 'behaviors' must be a non-empty list of distinct strings")
    return list(behaviors)


def _get(arrays, name, shape=None, integer=False):
    if name not in arrays:
        raise ValueError(f"array {name!r} is missing")
    a = np.asarray(arrays[name])
    if integer:
        if a.dtype.kind not in "iu":
            raise ValueError(f"array {name!r} must be integer, got {a.dtype}")
    elif a.dtype.kind not in "fiu":
        raise ValueError(f"array {name!r} must be numeric, got {a.dtype}")
    if shape is not None and a.shape != shape:
        raise ValueError(f"array {name!r} has shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"array {name!r} contains NaN or inf")
    return a if integer else a.astype(np.float64)


def read_hmm_ppca_im(arrays, behaviors, da, Dstar, linear) -> dict:
    """Validated HMM-PPCA-IM arrays for the (names of the) ``behaviors``, ``da`` controlled-agent and
    ``Dstar`` partner features (``linear``: with the ridge response's arrays): {name: array}
    (the names of ``hmm_ppca_im_arrays``), the transitions block-diagonal per behaviour and
    every distribution normalised."""
    H, D = len(behaviors), da + Dstar
    n_states = _get(arrays, "n_states", shape=(H,), integer=True).astype(np.int64)
    if np.any(n_states < 1):
        raise ValueError("array 'n_states' must be >= 1 for every behaviour")
    S = int(n_states.sum())
    comps = np.asarray(arrays.get("components", np.zeros(0)))
    if comps.ndim != 3:
        raise ValueError(f"array 'components' must be 3-D (states, {D}, q), got {comps.shape}")
    q = comps.shape[2]
    if q < 1 or q >= D + 1:
        raise ValueError(f"array 'components' has q={q}, must be in [1, {D}]")
    out = {"n_states": n_states, "offset": _get(arrays, "offset", shape=(D,)),
           "scale": _get(arrays, "scale", shape=(D,))}
    if np.any(out["scale"] <= 0):
        raise ValueError("array 'scale' must be positive")
    out["means"] = _get(arrays, "means", shape=(S, D))
    out["components"] = _get(arrays, "components", shape=(S, D, q))
    out["noise_variance"] = s2 = _get(arrays, "noise_variance", shape=(S,))
    if np.any(s2 <= 0):
        raise ValueError("array 'noise_variance' must be positive")
    out["startprob"] = pi = _get(arrays, "startprob", shape=(S,))
    out["transmat"] = A = _get(arrays, "transmat", shape=(S, S))
    if np.any(pi < 0) or np.any(A < 0):
        raise ValueError("arrays 'startprob' and 'transmat' must be non-negative")
    starts = np.r_[0, np.cumsum(n_states)[:-1]]
    block = np.repeat(np.arange(H), n_states)
    if np.any(A[block[:, None] != block[None, :]] != 0):
        raise ValueError("array 'transmat' has transitions between behaviours (must be "
                         "block-diagonal)")
    if not np.allclose(A.sum(axis=1), 1.0, atol=1e-6):
        raise ValueError("array 'transmat' rows must sum to 1")
    for h in range(H):
        if not np.isclose(pi[starts[h]: starts[h] + n_states[h]].sum(), 1.0, atol=1e-6):
            raise ValueError(f"array 'startprob' must sum to 1 for behaviour {behaviors[h]!r}")
    if linear:
        out["linear_coef"] = _get(arrays, "linear_coef", shape=(S, da, Dstar + 1))
        out["linear_var"] = _get(arrays, "linear_var", shape=(S, da))
        if np.any(out["linear_var"] <= 0):
            raise ValueError("array 'linear_var' must be positive")
    return out
