"""Executable names of this package that moved up to interaction_bringup: each says where to,
in one line, and starts nothing.

usage: ros2 run nao_retarget pipeline ...   (now: ros2 run interaction_bringup composed_nao ...)
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads, as every executable)

import sys

from interaction_ros.node import moved_executable


def pipeline(args=None) -> int:
    """`ros2 run nao_retarget pipeline`: moved to `ros2 run interaction_bringup composed_nao`."""
    return moved_executable("nao_retarget pipeline", "interaction_bringup", "composed_nao", args)


if __name__ == "__main__":
    sys.exit(pipeline())
