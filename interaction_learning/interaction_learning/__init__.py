"""Learning responsive robot behaviour by imitation: interaction models (PPCA-IM, PM-IM and
whatever else ``interaction_learning.models`` registers), libraries, model files.

The modules here import no rclpy (the ROS nodes live in ``interaction_learning.nodes``), so the
maths can be tested and benchmarked alone. The names below load on first use: importing the
package loads no numpy, so that a node or tool can pin the math threads first
(:mod:`interaction_ros.blas_threads`).
"""
import importlib

_LAZY = {
    "InteractionLibrary": ".library", "OnlinePredictor": ".library",
    "ModelFileError": ".model_io", "load_library": ".model_io", "save_library": ".model_io",
    "algorithm_names": ".models", "get_algorithm": ".models",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
