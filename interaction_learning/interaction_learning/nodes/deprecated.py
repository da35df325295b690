"""Executable names of this package that moved up to interaction_bringup: each says where to,
in one line, and starts nothing.

usage: ros2 run interaction_learning pipeline ...   (now: ros2 run interaction_bringup composed_inference ...)
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads, as every executable)

import sys

from interaction_ros.node import moved_executable


def pipeline(args=None) -> int:
    """`ros2 run interaction_learning pipeline`: moved to `ros2 run interaction_bringup composed_inference`."""
    return moved_executable("interaction_learning pipeline", "interaction_bringup", "composed_inference", args)


if __name__ == "__main__":
    sys.exit(pipeline())
