"""Versioned model-library files: numpy arrays in one ``.npz`` plus JSON metadata.

Layout (format version 1): key ``meta`` holds the UTF-8 JSON metadata as a uint8 array; every
other key is ``b<index>/<array>``, e.g. ``b0/transmat``. No object arrays, so files load with
``allow_pickle=False`` and never execute data. Files are written to a temporary file in the same
folder, flushed and fsync'ed, then renamed over the target: a crash never leaves a half-written
model, and readers never see one.
"""
from __future__ import annotations

import json
import os
import tempfile
import zipfile

import numpy as np

from .library import InteractionLibrary
from .models.pm_im import PathMapHMM
from .models.ppca_im import PPCA, PPCAInteractionModel

__all__ = ["save_library", "load_library", "ModelFileError", "FORMAT_VERSION"]

FORMAT_VERSION = 1
FORMAT_NAME = "interaction_learning.model_library"

_LIB_PARAMS = ("algorithm", "tau", "n_components", "variance_retained", "n_states",
               "covariance_type", "reg_covar", "n_iter", "response", "shared_model", "window",
               "hysteresis", "max_iter", "tol", "random_state")


class ModelFileError(ValueError):
    """A model file that cannot be used; the message names the file and the problem."""


def _jsonable(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def save_library(path, library: InteractionLibrary, joint_names_a, joint_names_b,
                 sample_rate: float, provenance: dict | None = None,
                 include_training_data: bool = False) -> dict:
    """Write ``library`` to ``path`` atomically; returns the metadata written.

    ``include_training_data`` stores PPCA-IM's completed training matrix, which only the
    paper-faithful EM prediction needs (it is large: frames x Da + Db (tau + 1))."""
    library._check_fitted()
    joint_names_a, joint_names_b = list(joint_names_a), list(joint_names_b)
    if len(joint_names_a) != library.n_features_a_ or len(joint_names_b) != library.n_features_b_:
        raise ValueError(f"joint names ({len(joint_names_a)}, {len(joint_names_b)}) do not match "
                         f"the model ({library.n_features_a_}, {library.n_features_b_})")
    arrays = {}
    per_behavior = []
    for i, (name, m) in enumerate(zip(library.behaviors_, library.models_)):
        if library.algorithm == "ppca":
            p = m.ppca_
            vals = {"mean": p.mean_, "scale": p.scale_, "components": p.components_}
            if include_training_data:
                vals["completed"] = p.completed_
            info = {"name": name, "n_components": int(p.n_components_),
                    "noise_variance": float(p.noise_variance_), "n_iter": int(p.n_iter_),
                    "converged": bool(p.converged_), "frames": int(m.n_frames_)}
        else:
            vals = {"startprob": m.startprob_, "transmat": m.transmat_, "means_a": m.means_a_,
                    "covars_a": m.covars_a_, "means_b": m.means_b_, "covars_b": m.covars_b_}
            info = {"name": name, "n_states": int(m.n_states), "n_iter": int(m.n_iter_),
                    "log_likelihood": float(m.log_likelihood_[-1])}
        info["trials"] = int(getattr(library, "n_trials_", {}).get(name, 0))
        per_behavior.append(info)
        for k, v in vals.items():
            arrays[f"b{i}/{k}"] = np.asarray(v, dtype=np.float64)
    meta = {
        "format": FORMAT_NAME, "format_version": FORMAT_VERSION,
        "algorithm": library.algorithm, "behaviors": list(library.behaviors_),
        "joint_names_a": joint_names_a, "joint_names_b": joint_names_b,
        "sample_rate": float(sample_rate), "params": {k: getattr(library, k) for k in _LIB_PARAMS},
        "per_behavior": per_behavior, "provenance": provenance or {},
    }
    meta = _jsonable(meta)
    arrays["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return meta


def _need(data, key, path, shape=None):
    if key not in data:
        raise ModelFileError(f"{path}: missing array '{key}'")
    arr = data[key]
    if arr.dtype.kind != "f" or not np.all(np.isfinite(arr)):
        raise ModelFileError(f"{path}: array '{key}' is not finite floating point")
    if shape is not None and arr.shape != shape:
        raise ModelFileError(f"{path}: array '{key}' has shape {arr.shape}, expected {shape}")
    return arr


def read_metadata(path) -> dict:
    """The JSON metadata of a model file (validated format and version)."""
    return _load(path)[1]


def load_library(path) -> tuple[InteractionLibrary, dict]:
    """Load a model library file; returns (library, metadata). Raises ModelFileError."""
    return _load(path)


def _load(path):
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ModelFileError(f"{path}: no such model file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ModelFileError(f"{path}: not a readable model file (truncated or corrupt?): {exc}") from None
    if "meta" not in data:
        raise ModelFileError(f"{path}: missing 'meta' (not an interaction model library)")
    try:
        meta = json.loads(bytes(data["meta"].astype(np.uint8)).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path}: metadata is not valid JSON: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise ModelFileError(f"{path}: not an interaction model library (format {meta.get('format')!r})"
                             if isinstance(meta, dict) else f"{path}: metadata is not an object")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(f"{path}: format version {meta.get('format_version')!r} is not supported "
                             f"(this software reads version {FORMAT_VERSION})")
    for key in ("algorithm", "behaviors", "joint_names_a", "joint_names_b", "sample_rate", "params"):
        if key not in meta:
            raise ModelFileError(f"{path}: metadata misses '{key}'")
    params = {k: meta["params"][k] for k in _LIB_PARAMS if k in meta["params"]}
    da, db = len(meta["joint_names_a"]), len(meta["joint_names_b"])
    behaviors = list(meta["behaviors"])
    if not behaviors:
        raise ModelFileError(f"{path}: the library has no behaviours")
    models = []
    try:
        for i, _ in enumerate(behaviors):
            if meta["algorithm"] == "ppca":
                tau = int(params["tau"])
                D = da + db * (tau + 1)
                comp = _need(data, f"b{i}/components", path)
                if comp.ndim != 2 or comp.shape[1] != D:
                    raise ModelFileError(f"{path}: 'b{i}/components' has shape {comp.shape}, "
                                         f"expected (q, {D}) for tau={tau}")
                p = PPCA()
                p.mean_ = _need(data, f"b{i}/mean", path, (D,))
                p.scale_ = _need(data, f"b{i}/scale", path, (D,))
                p.components_ = comp
                if f"b{i}/completed" in data:
                    p.completed_ = _need(data, f"b{i}/completed", path)
                    if p.completed_.ndim != 2 or p.completed_.shape[1] != D:
                        raise ModelFileError(f"{path}: 'b{i}/completed' has shape {p.completed_.shape}")
                info = meta["per_behavior"][i]
                p.noise_variance_ = float(info["noise_variance"])
                p.n_components_ = comp.shape[0]
                p.n_features_in_ = D
                p.n_iter_ = int(info.get("n_iter", 0))
                p.converged_ = bool(info.get("converged", True))
                p._precompute()
                m = PPCAInteractionModel(tau=tau)
                m.ppca_, m.n_features_a_, m.n_features_b_ = p, da, db
                m.n_frames_ = int(info.get("frames", 0))
                m._make_conditional()
            elif meta["algorithm"] == "pmim":
                trans = _need(data, f"b{i}/transmat", path)
                if trans.ndim != 2 or trans.shape[0] != trans.shape[1]:
                    raise ModelFileError(f"{path}: 'b{i}/transmat' has shape {trans.shape}")
                N = trans.shape[0]
                ctype = params.get("covariance_type", "full")
                cshape = (lambda d: (N, d, d)) if ctype == "full" else (lambda d: (N, d))
                m = PathMapHMM(n_states=N, covariance_type=ctype,
                               response=params.get("response", "mean"))
                m.transmat_ = trans
                m.startprob_ = _need(data, f"b{i}/startprob", path, (N,))
                m.means_a_ = _need(data, f"b{i}/means_a", path, (N, da))
                m.covars_a_ = _need(data, f"b{i}/covars_a", path, cshape(da))
                m.means_b_ = _need(data, f"b{i}/means_b", path, (N, db))
                m.covars_b_ = _need(data, f"b{i}/covars_b", path, cshape(db))
                m.n_features_a_, m.n_features_b_ = da, db
                m.n_iter_ = int(meta["per_behavior"][i].get("n_iter", 0))
                m.log_likelihood_ = np.array([meta["per_behavior"][i].get("log_likelihood", np.nan)])
                m._set_emissions()
            else:
                raise ModelFileError(f"{path}: unknown algorithm {meta['algorithm']!r}")
            models.append(m)
        lib = InteractionLibrary.from_models(behaviors, models, **params)
    except ModelFileError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, np.linalg.LinAlgError) as exc:
        raise ModelFileError(f"{path}: inconsistent model file: {type(exc).__name__}: {exc}") from None
    return lib, meta
