"""The math-thread pinning's former name: this module *is* :mod:`interaction_ros.blas_threads`
(import either first, before numpy)."""
import sys

from interaction_ros import blas_threads as _module

sys.modules[__name__] = _module
