"""Online inference over a loaded model library, without ROS: name mapping, reset, per-frame
timing. The ROS node (``nodes/interaction_inference.py``) is a thin adapter."""
from __future__ import annotations

import time

import numpy as np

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
        self.predictor = library.online(behavior=behavior or None)
        self._names = None
        self._index = None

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

    def _map(self, names):
        if self._names is not None and (names is self._names or names == self._names):
            return self._index
        pos = {n: i for i, n in enumerate(names)}
        missing = [n for n in self.joint_names_b if n not in pos]
        if missing:
            raise ValueError(f"posture lacks {len(missing)} joints the model needs (first: {missing[:3]})")
        self._names = list(names)
        self._index = np.array([pos[n] for n in self.joint_names_b])
        return self._index

    def step(self, names, angles):
        t0 = time.perf_counter()
        idx = self._map(names)
        a = np.asarray(angles, dtype=np.float64)
        if a.shape != (len(names),):
            raise ValueError(f"{len(names)} joint names but {a.size} angles")
        b = a[idx]
        if not np.all(np.isfinite(b)):
            raise ValueError("posture has NaN or inf angles")
        r = self.predictor.step(b)
        return Response(r.mean, r.variance, r.log_likelihoods, r.selected,
                        self.behaviors[r.selected], time.perf_counter() - t0)
