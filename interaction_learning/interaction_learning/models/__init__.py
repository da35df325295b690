"""Interaction-learning algorithms and their registry.

Every algorithm is a module of this package with a subclass of
:class:`~interaction_learning.models.base.InteractionModel`; ``REGISTRY`` names it once. train,
evaluate, model_io, the inference node and the report take their choices from here, and an
unknown name is an error everywhere (:func:`get_algorithm`).
"""
from __future__ import annotations

import importlib

from .base import InteractionModel, Param, Stepper

__all__ = ["REGISTRY", "DEFAULT_ALGORITHM", "algorithm_names", "get_algorithm", "InteractionModel",
           "Param", "Stepper"]

# name -> "module:Class" (imported on first use). One line per algorithm.
REGISTRY: dict[str, str] = {
    "ppca_im": ".ppca_im:PPCAIM",
    "pm_im": ".pm_im:PMIM",
    "hmm_ppca_im": ".hmm_ppca_im:HMMPPCAIM",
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
