"""Interaction-learning algorithms and their registry.

Every algorithm is a module of this package with a subclass of
:class:`~interaction_learning.models.base.InteractionModel`; ``REGISTRY`` names it once. train,
evaluate, model_io, the inference node and the report take their choices from here, and an
unknown name is an error everywhere (:func:`get_algorithm`).
"""
from __future__ import annotations

import importlib

from .base import InteractionModel, Param, Stepper

__all__ = ["REGISTRY", "SPEED_STUDIES", "DEFAULT_ALGORITHM", "algorithm_names", "get_algorithm",
           "get_speed_studies", "InteractionModel", "Param", "Stepper"]

# name -> "module:Class" (imported on first use). One line per algorithm.
REGISTRY: dict[str, str] = {
    "ppca_im": ".ppca_im:PPCAIM",
    "pm_im": ".pm_im:PMIM",
    "hmm_ppca_im": ".hmm_ppca_im:HMMPPCAIM",
}

# name -> module of the algorithm's own speed studies for `benchmark`, beyond the per-frame grid:
# ``studies(seed, repeats, real_demos) -> {report key: data}`` (prints its tables; merged into
# ``benchmark --json``; ``real_demos``: the sample bags' demonstrations or None) and
# ``markdown(reports) -> [README lines]``. The studies import their model, never the reverse.
SPEED_STUDIES: dict[str, str] = {
    "pm_im": ".pm_im_speed",
}

DEFAULT_ALGORITHM = "pm_im"   # what train uses without --algorithm


def algorithm_names() -> tuple:
    return tuple(REGISTRY)


def get_algorithm(name: str) -> type:
    """The algorithm class registered under ``name``; ValueError naming the known ones."""
    if name not in REGISTRY:
        raise ValueError(f"unknown algorithm {name!r}; known: {', '.join(REGISTRY) or 'none'}")
    module, cls = REGISTRY[name].split(":")
    return getattr(importlib.import_module(module, __package__), cls)


def get_speed_studies(name: str):
    """The speed-studies module of algorithm ``name`` (see ``SPEED_STUDIES``), or None."""
    get_algorithm(name)                       # an unknown name is an error here too
    module = SPEED_STUDIES.get(name)
    return importlib.import_module(module, __package__) if module else None
