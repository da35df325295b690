"""Online inference over a loaded model library, without ROS: name mapping, reset, per-frame
timing. The ROS node (``nodes/interaction_inference.py``) is a thin adapter."""
from __future__ import annotations

import time

import numpy as np

from . import contract as rt
from .model_io import load_library

__all__ = ["InteractionEngine", "Response"]


class Response:
    __slots__ = ("mean", "variance", "log_likelihoods", "selected", "behavior", "seconds")

    def __init__(self, mean, variance, log_likelihoods, selected, behavior, seconds):
        self.mean, self.variance = mean, variance
        self.log_likelihoods, self.selected = log_likelihoods, selected
        self.behavior, self.seconds = behavior, seconds


class InteractionEngine:
    """A loaded model library plus its online predictor.

    ``InteractionEngine.load(path, algorithm=None, behavior=None, overrides=None)`` raises
    ModelFileError / ValueError with a clear message; ``overrides`` sets run-time parameters of
    the algorithm (e.g. ``{"response": "map"}`` for PM-IM; a parameter the algorithm lacks or
    fixes at training time is an error). ``step(names, values)`` maps the frame onto the
    model's opponent joints by name and returns a :class:`Response` (every frame);
    ``reset()`` forgets the history (tracking loss)."""

    def __init__(self, library, meta, path, behavior=None):
        self.library, self.meta, self.path = library, meta, path
        self.algorithm = meta["algorithm"]
        self.behaviors = list(library.behaviors_)
        self.joint_names_a = list(meta["joint_names_a"])
        self.joint_names_b = list(meta["joint_names_b"])
        self.features = meta.get("features", "angles")
        # The names a posture carries: one per value ("<joint>.x|y|z" for position features).
        if self.features == "positions":
            from .features import feature_names
            self.value_names_a = feature_names(self.joint_names_a)
            self.value_names_b = feature_names(self.joint_names_b)
        else:
            self.value_names_a, self.value_names_b = self.joint_names_a, self.joint_names_b
        self.predictor = library.online(behavior=behavior or None)
        self.sample_rate = float(meta["sample_rate"])
        self.period_ns = rt.seconds_to_ns(1.0 / self.sample_rate)
        self._name_index = rt.NameIndex(self.value_names_b, what="posture")
        self._last_stamp = None

    @classmethod
    def load(cls, path, algorithm=None, behavior=None, overrides=None):
        library, meta = load_library(path)
        if algorithm and algorithm != meta["algorithm"]:
            raise ValueError(f"{path}: the file holds a {meta['algorithm']} library, "
                             f"but algorithm={algorithm!r} was asked for")
        if behavior and behavior not in library.behaviors_:
            raise ValueError(f"{path}: no behaviour {behavior!r} (the library has {library.behaviors_})")
        if overrides:
            library.model.set_runtime_params(**overrides)
        return cls(library, meta, path, behavior)

    def reset(self) -> None:
        self.predictor.reset()
        self._last_stamp = None

    def check_period(self, stamp_ns: int) -> str | None:
        """The contract's rate check: consecutive postures must be one model period apart
        (within 25 %); returns a message saying what disagrees, or None. A gap longer than
        three periods (a dropped frame, tracking loss) is not a rate mismatch."""
        last, self._last_stamp = self._last_stamp, int(stamp_ns)
        if last is None:
            return None
        dt = stamp_ns - last
        if dt > 3 * self.period_ns or abs(dt - self.period_ns) <= 0.25 * self.period_ns:
            return None
        return (f"postures {rt.ns_to_seconds(dt) * 1e3:.1f} ms apart, but the model {self.path} was "
                f"trained at {self.sample_rate:g} Hz ({rt.ns_to_seconds(self.period_ns) * 1e3:.1f} ms): "
                f"ingest at the model's rate (skeleton_ingest -p model:=...)")

    def step(self, names, angles):
        t0 = time.perf_counter()
        try:
            idx = self._name_index.index(names)
        except ValueError as exc:
            raise ValueError(f"{exc}; the model {self.path} was trained on {len(self.joint_names_b)} "
                             f"partner joints") from None
        a = np.asarray(angles, dtype=np.float64)
        if a.shape != (len(names),):
            raise ValueError(f"{len(names)} joint names but {a.size} angles")
        b = a[idx]
        if not np.all(np.isfinite(b)):
            raise ValueError("posture has NaN or inf angles")
        r = self.predictor.step(b)
        return Response(r.mean, r.variance, r.log_likelihoods, r.selected,
                        self.behaviors[r.selected], time.perf_counter() - t0)
