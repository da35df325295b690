"""pipeline: skeleton_ingest + interaction_inference + retarget in one process.

usage: ros2 run nao_retarget pipeline --ros-args -p model:=FILE
       [-p name:=value ...] [-p NODE:name:=value ...]

interaction_learning's single-process pipeline (see `ros2 run interaction_learning pipeline
--help`) with NAO's retarget node on the same single-threaded executor: skeleton in,
nao/joint_commands out, no process hand-off on the way. The same nodes, topics and parameters as
the separate executables (see their --help): ``-p name:=value`` reaches every node that declares
``name`` (e.g. ``model``), ``-p retarget:velocity_scale:=0.3`` one node.

It lives here, not in interaction_learning: this package depends on interaction_learning, never
the reverse.
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys

from interaction_learning.nodes.common import run_node
from interaction_learning.nodes.pipeline import Pipeline as _IngestInference


class Pipeline(_IngestInference):
    """ingest -> inference -> retarget, built for ``run_node``."""

    MOVED = {}

    def extra_nodes(self, **kwargs) -> list:
        from .retarget import RetargetNode
        return [RetargetNode(**kwargs)]


def main(args=None):
    return run_node(Pipeline(), args)


if __name__ == "__main__":
    sys.exit(main())
