"""Deprecated executable names of this package, kept so existing command lines still work.

usage: ros2 run interaction_learning pipeline ...   (now: ros2 run interaction_bringup composed_inference ...)
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys

from interaction_ros.node import run_moved


def pipeline(args=None) -> int:
    """`ros2 run interaction_learning pipeline`: warns, then becomes `interaction_bringup composed_inference`."""
    return run_moved("interaction_learning pipeline", "interaction_bringup", "composed_inference", args)


if __name__ == "__main__":
    sys.exit(pipeline())
