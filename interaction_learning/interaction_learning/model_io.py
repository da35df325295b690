"""Versioned model-library files: numpy arrays in one ``.npz`` plus JSON metadata.

Layout (format version 2): key ``meta`` holds the UTF-8 JSON metadata as a uint8 array; every
other key is ``<algorithm>/<array>``, the algorithm's own arrays (``to_arrays()``), e.g.
``pm_im/b0/transmat``. The metadata records the algorithm's registry name and hyper-parameters,
the selection parameters, the behaviours, the features (``angles`` or ``positions``), the joint
names of both agents and the model rate, and (optional) ``feature_options``, the person-invariant
feature options (features.FeatureTransform) with the controlled person's size / rest posture for the
run-time mapping: the file is the contract between training and run time. A library with a
contact model adds ``contact/<array>`` and metadata ``contact``; one with the look-alike
evidence recogniser (:mod:`interaction_learning.lookalike_evidence`) ``evidence/<array>`` and
metadata ``lookalike_evidence`` (its behaviours, partner joints and rate must be the file's);
one whose answers are recalibrated (:mod:`interaction_learning.recalibration`)
``calibration/<array>`` and metadata ``calibration``.
No object arrays, so files load with ``allow_pickle=False`` and never execute data. Files are
written to a temporary file in the same folder, flushed and fsync'ed, then renamed over the
target: a crash never leaves a half-written model, and readers never see one. Version 1 files
(before the model protocol) are not read: retrain them.

Reading validates everything before use (a bad file is one ModelFileError naming the file and the
problem, and never half-loads): the zip directory and every array's .npy header are checked
*before any data is decompressed* (only ``meta`` and ``<algorithm>/<array>`` members, numeric
dtypes, declared sizes within the member, at most ``max_bytes`` in all); then the metadata's
types and values; then each algorithm's ``from_arrays`` checks its arrays (shapes, finiteness,
probabilities, positive-definite covariances); an array the algorithm does not read is refused.
"""
from __future__ import annotations

import json
import math
import os
import re
import zipfile

import numpy as np

from .atomic import atomic_write
from .features import FeatureTransform, check_feature_options, feature_channels
from .library import SELECTION_PARAMS, InteractionLibrary
from .models import algorithm_names, get_algorithm

__all__ = ["save_library", "load_library", "read_metadata", "ModelFileError", "FORMAT_VERSION",
           "FEATURES", "values_per_joint"]

FORMAT_VERSION = 2
FORMAT_NAME = "interaction_learning.model_library"
# Feature kinds and how many numbers each joint name stands for (see features.py).
FEATURES = {"angles": 1, "positions": 3}
DEFAULT_FEATURES = "angles"


# Size limits checked from the zip directory before decompression (uncompressed bytes).
MAX_MODEL_BYTES = 1 << 30
MAX_META_BYTES = 16 << 20
MAX_MEMBERS = 100_000
MAX_WINDOW = 100_000          # behaviour-selection window, frames (it is allocated per behaviour)
MAX_RATE_HZ = 1000.0
# 'meta' and '<algorithm>/<name>[/<name>...]' (per-behaviour models use '<algorithm>/b<i>/<array>').
_MEMBER = re.compile(r"^(meta|[a-z][a-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)+)\.npy$")


class ModelFileError(ValueError):
    """A model file that cannot be used; the message names the file and the problem."""


def values_per_joint(features: str) -> int:
    if features not in FEATURES:
        raise ValueError(f"features must be one of {sorted(FEATURES)}, got {features!r}")
    return FEATURES[features]


def _jsonable(v):
    if isinstance(v, (np.bool_,)):
        return bool(v)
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
                 features: str = DEFAULT_FEATURES, feature_options: dict | None = None) -> dict:
    """Write ``library`` to ``path`` atomically; returns the metadata written.
    ``feature_options``: the person-invariant feature options the library was trained with
    (:func:`features.check_feature_options`; stored under ``feature_options``, absent when
    empty = plain body-frame features). E.g.
    ``{"partner_relative": True}``: B is [the partner in their own frame, the partner in the
    controlled person's frame], twice the partner's joints. A library with a contact model
    (:class:`~interaction_learning.contact.ContactModel`) stores its arrays as ``contact/<name>``
    and its settings under ``contact``."""
    library._check_fitted()
    model = library.model
    per = values_per_joint(features)
    feature_options = _check_feature_options("save_library", feature_options, features,
                                             len(joint_names_a))
    joint_names_a, joint_names_b = list(joint_names_a), list(joint_names_b)
    if (len(joint_names_a) * per != library.n_features_a_
            or len(joint_names_b) * per * feature_channels(feature_options) != library.n_features_b_):
        raise ValueError(f"joint names ({len(joint_names_a)}, {len(joint_names_b)}) x {per} "
                         f"({features}) do not match the model ({library.n_features_a_}, "
                         f"{library.n_features_b_})")
    if not (np.isfinite(sample_rate) and sample_rate > 0):
        raise ValueError(f"sample_rate must be positive, got {sample_rate!r}")
    own, info = model.to_arrays()
    arrays = {f"{model.name}/{k}": np.asarray(v) for k, v in own.items()}
    for k, v in arrays.items():
        if v.dtype == object or v.dtype.kind not in "fiub":
            raise ValueError(f"{model.name}.to_arrays(): array '{k}' has dtype {v.dtype}")
    info = dict(info)
    info.pop("behaviors", None)        # stored once, at the top level
    meta = {
        "format": FORMAT_NAME, "format_version": FORMAT_VERSION,
        "algorithm": model.name, "params": model.get_params(),
        "selection": library.selection_params(), "behaviors": list(library.behaviors_),
        "features": features, "joint_names_a": joint_names_a, "joint_names_b": joint_names_b,
        "sample_rate": float(sample_rate), "model": info, "provenance": provenance or {},
    }
    if feature_options:
        meta["feature_options"] = feature_options
    contact = getattr(library, "contact", None)
    if contact is not None:
        if not feature_options.get("partner_relative"):
            raise ValueError("a contact model needs feature_options partner_relative")
        c_arrays, meta["contact"] = contact.to_arrays()
        arrays.update({f"contact/{k}": np.asarray(v) for k, v in c_arrays.items()})
    calibration = getattr(library, "calibration", None)
    if calibration is not None:
        k_arrays, meta["calibration"] = calibration.to_arrays()
        arrays.update({f"calibration/{k}": np.asarray(v) for k, v in k_arrays.items()})
    evidence = getattr(library, "evidence", None)
    if evidence is not None:
        if features != "positions":
            raise ValueError("the look-alike evidence needs position features")
        e_arrays, meta["lookalike_evidence"] = evidence.to_arrays()
        _check_evidence_fits(meta["lookalike_evidence"], meta)
        arrays.update({f"evidence/{k}": np.asarray(v) for k, v in e_arrays.items()})
    meta = _jsonable(meta)
    arrays["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    # Atomic, and no temporary file left behind (nor one of an earlier killed writer).
    atomic_write(path, lambda f: np.savez_compressed(f, **arrays), suffix=".npz")
    return meta


def read_metadata(path) -> dict:
    """The JSON metadata of a model file (validated format, version and contract fields)."""
    return _read(path)[1]


def load_library(path, max_bytes: int = MAX_MODEL_BYTES) -> tuple[InteractionLibrary, dict]:
    """Load a model library file; returns (library, metadata). Raises ModelFileError (and only
    that) for any file that cannot be used; ``max_bytes`` bounds its uncompressed size."""
    path = os.fspath(path)
    data, meta = _read(path, max_bytes)
    contact_arrays = {k[len("contact/"):]: data.pop(k) for k in list(data) if k.startswith("contact/")}
    calibration_arrays = {k[len("calibration/"):]: data.pop(k) for k in list(data)
                          if k.startswith("calibration/")}
    evidence_arrays = {k[len("evidence/"):]: data.pop(k) for k in list(data)
                       if k.startswith("evidence/")}
    algo = meta["algorithm"]
    prefix = algo + "/"
    n_behaviors = len(meta["behaviors"])
    for k in data:
        m = re.match(r"^[a-z0-9_]+/b([0-9]+)/", k)
        if not k.startswith(prefix) or (m is not None and int(m.group(1)) >= n_behaviors):
            raise ModelFileError(f"{path}: array '{k}' is not part of a {algo} model of "
                                 f"{n_behaviors} behaviours")
    arrays = _ReadTracker({k[len(prefix):]: v for k, v in data.items()})
    per = FEATURES[meta["features"]]
    options = meta.get("feature_options") or {}
    da = len(meta["joint_names_a"]) * per
    db = len(meta["joint_names_b"]) * per * feature_channels(options)
    try:
        cls = get_algorithm(algo)
        info = dict(meta.get("model") or {}, behaviors=list(meta["behaviors"]))
        c_info = meta.get("contact")
        split = isinstance(c_info, dict) and isinstance(c_info.get("params"), dict) and \
            not c_info["params"].get("model_sees_relative", False)
        model = cls.from_arrays(dict(meta["params"]), arrays, info, da, db // 2 if split else db)
        if list(model.behaviors_) != list(meta["behaviors"]):
            raise ValueError("the model's behaviours differ from the metadata's")
        unread = sorted(set(arrays) - arrays.read)
        if unread:
            raise ValueError(f"array '{unread[0]}' is not part of the format ({len(unread)} unread)")
        lib = InteractionLibrary(model, **{k: v for k, v in meta["selection"].items()})
        lib.contact = _load_contact(meta, contact_arrays, da, db)
        lib.calibration = _load_calibration(meta, calibration_arrays, n_behaviors, da)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError, OverflowError,
            np.linalg.LinAlgError) as exc:
        text = str(exc).replace("array '", f"array '{prefix}")
        raise ModelFileError(f"{path}: {algo} model: {type(exc).__name__}: {text}"
                             if not isinstance(exc, ValueError) else f"{path}: {algo} model: {text}") from None
    except MemoryError:
        raise ModelFileError(f"{path}: {algo} model: too large to build in memory") from None
    try:
        lib.evidence = _load_evidence(meta, evidence_arrays)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{path}: look-alike evidence: {exc}") from None
    return lib, meta


def _check_feature_options(where, options, features, n_joints_a) -> dict:
    """Validated ``feature_options`` (ValueError): known keys and types, position features
    only, and what the run-time mapping needs (``size_a`` with size normalisation, ``rest_a``
    of J*3 numbers with rest-relative features)."""
    o = check_feature_options(options, f"{where} 'feature_options'")
    if not FeatureTransform.from_options(o).active:
        return o
    if features != "positions":
        raise ValueError(f"{where} 'feature_options' {sorted(o)} need position features, not {features!r}")
    if o.get("size_normalised") and "size_a" not in o:
        raise ValueError(f"{where} 'feature_options': size_normalised needs size_a (the "
                         f"controlled person's size, m)")
    if (o.get("rest_relative") or o.get("rest_own")) and len(o.get("rest_a", ())) != 3 * n_joints_a:
        raise ValueError(f"{where} 'feature_options': rest_relative / rest_own needs rest_a of "
                         f"{3 * n_joints_a} numbers (the controlled person's rest posture), got "
                         f"{len(o.get('rest_a', ()))}")
    return o


class _ReadTracker(dict):
    """The arrays handed to ``from_arrays``, remembering which it read (the rest are not part
    of the format and refuse the file)."""

    def __init__(self, *a):
        super().__init__(*a)
        self.read = set()

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self.read.add(key)
        return super().get(key, default)


def _inspect_zip(path, max_bytes):
    """Check the zip directory and each member's .npy header before any data is decompressed:
    names of the format, numeric dtypes, declared sizes within the member and the limits."""
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
            if len(infos) > MAX_MEMBERS:
                raise ModelFileError(f"{path}: {len(infos)} arrays (limit {MAX_MEMBERS})")
            total = 0
            for info in infos:
                if not _MEMBER.match(info.filename):
                    raise ModelFileError(f"{path}: member '{info.filename}' is not part of the "
                                         f"format (only 'meta' and '<algorithm>/<array>')")
                name = info.filename[:-4]
                limit = MAX_META_BYTES if name == "meta" else max_bytes
                total += info.file_size
                if info.file_size > limit or total > max_bytes:
                    raise ModelFileError(f"{path}: array '{name}' is {info.file_size} bytes uncompressed"
                                         f" ({total} so far; limit {limit} per array, {max_bytes} in "
                                         f"all): refused before decompression")
                with z.open(info) as f:
                    version = np.lib.format.read_magic(f)
                    shape, _, dtype = (np.lib.format.read_array_header_1_0(f) if version == (1, 0)
                                       else np.lib.format.read_array_header_2_0(f))
                if dtype.hasobject or dtype.kind not in ("u" if name == "meta" else "fiu") \
                        or dtype.fields is not None:
                    raise ModelFileError(f"{path}: array '{name}' has dtype {dtype}, not a number type "
                                         f"of the format")
                need = math.prod(shape) * dtype.itemsize
                if need > info.file_size:
                    raise ModelFileError(f"{path}: array '{name}' declares {shape} {dtype} ({need} "
                                         f"bytes) but holds {info.file_size}")
    except ModelFileError:
        raise
    except Exception as exc:   # zipfile/zlib/numpy raise many types for corrupt files
        raise ModelFileError(f"{path}: not a readable model file (truncated or corrupt?): "
                             f"{type(exc).__name__}: {exc}") from None


def _read(path, max_bytes=MAX_MODEL_BYTES):
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ModelFileError(f"{path}: no such model file")
    _inspect_zip(path, max_bytes)
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except Exception as exc:   # (zlib.error, EOFError, ValueError, ...: a corrupt member)
        raise ModelFileError(f"{path}: not a readable model file (truncated or corrupt?): {exc}") from None
    if "meta" not in data:
        raise ModelFileError(f"{path}: missing 'meta' (not an interaction model library)")
    try:
        meta = json.loads(bytes(data.pop("meta").astype(np.uint8)).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path}: metadata is not valid JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise ModelFileError(f"{path}: metadata is not an object")
    if meta.get("format") != FORMAT_NAME:
        raise ModelFileError(f"{path}: not an interaction model library (format {meta.get('format')!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(f"{path}: format version {meta.get('format_version')!r} is not supported "
                             f"(this software reads version {FORMAT_VERSION}; retrain older files)")
    _check_meta(path, meta)
    return data, meta


def _check_meta(path, meta):
    """The contract fields every reader relies on (types and consistency)."""
    for key in ("algorithm", "params", "selection", "behaviors", "features", "joint_names_a",
                "joint_names_b", "sample_rate"):
        if key not in meta:
            raise ModelFileError(f"{path}: metadata misses '{key}'")
    for key in ("algorithm", "features"):
        if not isinstance(meta[key], str):
            raise ModelFileError(f"{path}: metadata '{key}' must be a string, got {meta[key]!r:.80}")
    if meta["algorithm"] not in algorithm_names():
        raise ModelFileError(f"{path}: unknown algorithm {meta['algorithm']!r} "
                             f"(this software knows {', '.join(algorithm_names())})")
    if meta["features"] not in FEATURES:
        raise ModelFileError(f"{path}: unknown features {meta['features']!r} (known: {sorted(FEATURES)})")
    for key in ("joint_names_a", "joint_names_b", "behaviors"):
        v = meta[key]
        if not isinstance(v, list) or not v or not all(isinstance(n, str) and n for n in v):
            raise ModelFileError(f"{path}: metadata '{key}' must be a non-empty list of names")
        if len(set(v)) != len(v):
            raise ModelFileError(f"{path}: metadata '{key}' has duplicate names")
    rate = meta["sample_rate"]
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (
            0 < rate <= MAX_RATE_HZ):          # (NaN fails too; no float() of a huge int)
        raise ModelFileError(f"{path}: metadata 'sample_rate' must be a positive number of Hz, "
                             f"at most {MAX_RATE_HZ:g}, got {rate!r:.80}")
    for key in ("params", "selection"):
        if not isinstance(meta[key], dict):
            raise ModelFileError(f"{path}: metadata '{key}' must be an object")
    known = {p.name for p in SELECTION_PARAMS}
    unknown = sorted(set(meta["selection"]) - known)
    if unknown:
        raise ModelFileError(f"{path}: unknown selection parameter(s) {unknown}")
    for p in SELECTION_PARAMS:
        if p.name in meta["selection"]:
            try:
                p.check(meta["selection"][p.name])
            except (ValueError, TypeError, OverflowError) as exc:
                raise ModelFileError(f"{path}: metadata 'selection': {exc}") from None
    window = meta["selection"].get("window", 1)
    if window > MAX_WINDOW:
        raise ModelFileError(f"{path}: metadata 'selection': window {window} frames is beyond "
                             f"{MAX_WINDOW}")
    for k, v in meta["params"].items():
        if not (v is None or isinstance(v, (bool, int, float, str)) or (
                isinstance(v, list) and all(isinstance(x, (int, float)) for x in v))):
            raise ModelFileError(f"{path}: metadata 'params': {k} must be a number, string, "
                                 f"boolean or list of numbers, got {v!r:.80}")
    if "feature_options" in meta:
        try:
            _check_feature_options("metadata", meta["feature_options"], meta["features"],
                                   len(meta["joint_names_a"]))
        except ValueError as exc:
            raise ModelFileError(f"{path}: {exc}") from None
    model = meta.get("model")
    if model is not None:
        if not isinstance(model, dict):
            raise ModelFileError(f"{path}: metadata 'model' must be an object")
        per = model.get("per_behavior", [])
        if not isinstance(per, list) or not all(isinstance(e, dict) for e in per):
            raise ModelFileError(f"{path}: metadata 'model.per_behavior' must be a list of objects")


# -- the answers' calibration ---------------------------------------------------------------
def _load_calibration(meta, arrays, n_behaviors, da):
    """The library's ResponseCalibration from ``calibration/*`` arrays and
    ``meta["calibration"]``, or None (neither present)."""
    info = meta.get("calibration")
    if info is None:
        if arrays:
            raise ValueError(f"the array calibration/{sorted(arrays)[0]} without metadata 'calibration'")
        return None
    if not isinstance(info, dict):
        raise ValueError("metadata 'calibration' must be an object")
    from .recalibration import ResponseCalibration
    return ResponseCalibration.from_arrays(arrays, info, n_behaviors, da)


# -- the contact model ------------------------------------------------------------------------
def _load_contact(meta, arrays, da, db):
    """The library's ContactModel from ``contact/*`` arrays and ``meta["contact"]``, or None."""
    info = meta.get("contact")
    if info is None:
        if arrays:
            raise ValueError(f"array 'contact/{sorted(arrays)[0]}' without metadata 'contact'")
        return None
    from .contact import ContactModel
    if not (meta.get("feature_options") or {}).get("partner_relative"):
        raise ValueError("metadata 'contact' needs feature_options partner_relative")
    if not isinstance(info, dict) or not isinstance(info.get("params"), dict):
        raise ValueError("metadata 'contact' must be an object with 'params'")
    if (info.get("n_features_a"), info.get("n_features_b")) != (da, db):
        raise ValueError(f"metadata 'contact': feature sizes {info.get('n_features_a')!r:.20}/"
                         f"{info.get('n_features_b')!r:.20} differ from the model's {da}/{db}")
    return ContactModel.from_arrays(arrays, info, meta["behaviors"])


# -- the look-alike evidence recogniser -------------------------------------------------------
def _check_evidence_fits(info, meta) -> None:
    """The recogniser's behaviours, partner joints and rate are the library's (ValueError)."""
    if meta["features"] != "positions":
        raise ValueError("metadata 'lookalike_evidence' needs position features")
    if list(info.get("classes") or []) != list(meta["behaviors"]):
        raise ValueError(f"its behaviours {info.get('classes')!r:.200} are not the library's "
                         f"{meta['behaviors']}")
    if list(info.get("joint_names") or []) != list(meta["joint_names_b"]):
        raise ValueError("its partner joints are not the file's joint_names_b")
    params = info.get("params") if isinstance(info.get("params"), dict) else {}
    if params.get("rate") != meta["sample_rate"]:
        raise ValueError(f"its rate {params.get('rate')!r:.20} Hz is not the model rate "
                         f"{meta['sample_rate']} Hz")
    window = params.get("window", 1)
    if not isinstance(window, int) or window > MAX_WINDOW:
        raise ValueError(f"its window {window!r:.20} frames is not a whole number up to {MAX_WINDOW}")


def _load_evidence(meta, arrays):
    """The library's EvidenceRecognizer from ``evidence/*`` arrays and
    ``meta["lookalike_evidence"]``, or None."""
    info = meta.get("lookalike_evidence")
    if info is None:
        if arrays:
            raise ValueError(f"array 'evidence/{sorted(arrays)[0]}' without metadata "
                             "'lookalike_evidence'")
        return None
    if not isinstance(info, dict):
        raise ValueError("metadata 'lookalike_evidence' must be an object")
    _check_evidence_fits(info, meta)
    from .lookalike_evidence import EvidenceRecognizer
    known = {"coef", "intercept", "feature_mean", "feature_scale"}
    extra = sorted(set(arrays) - known)
    if extra:
        raise ValueError(f"array 'evidence/{extra[0]}' is not part of the format")
    return EvidenceRecognizer.from_arrays(arrays, info)
