"""pipeline: skeleton_ingest + interaction_inference in one process.

usage: ros2 run interaction_learning pipeline --ros-args -p model:=FILE
       [-p name:=value ...] [-p NODE:name:=value ...]

The same nodes, topics and parameters as the separate executables (see their --help), composed
in one process on one single-threaded executor: no process hand-offs between the stages, one
Python interpreter instead of two, the lowest end-to-end latency. ``-p name:=value`` reaches
every node that declares ``name`` (e.g. ``model``, which both ingest and inference read);
``-p skeleton_ingest:rate:=30`` reaches one node.

With retarget in the same process as well (interaction/response -> nao/joint_commands):
`ros2 run nao_retarget pipeline` (it lives in nao_retarget, which depends on this package, never
the reverse).
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys

from .common import _user_sets, run_node


class Pipeline:
    """Builds the pipeline's nodes (the factory ``run_node`` spins on one executor). A package
    above this one extends it by overriding :meth:`extra_nodes` (nao_retarget's pipeline adds
    retarget)."""

    node_name = "pipeline"
    #: parameters this executable no longer takes -> where they went (refused at start-up)
    MOVED = {"retarget": "the pipeline with retarget is `ros2 run nao_retarget pipeline`"}

    def __init__(self, **kwargs):
        self.kwargs = kwargs

    def __call__(self):
        return self.build(**self.kwargs)

    def extra_nodes(self, **kwargs) -> list:
        """Nodes after ingest and inference, in data-flow order (none here)."""
        return []

    def build(self, **kwargs) -> list:
        """The nodes, in data-flow order: [ingest, inference, *extra_nodes]."""
        from .interaction_inference import InteractionInferenceNode
        from .skeleton_ingest import SkeletonIngestNode
        for name, where in self.MOVED.items():
            if _user_sets(name, kwargs.get("cli_args")):
                raise ValueError(f"parameter {name}: {where}")
        nodes = [SkeletonIngestNode(**kwargs)]
        try:
            nodes.append(InteractionInferenceNode(**kwargs))
            nodes += self.extra_nodes(**kwargs)
        except BaseException:
            for n in reversed(nodes):
                n.destroy_node()
            raise
        return nodes


def main(args=None):
    return run_node(Pipeline(), args)


if __name__ == "__main__":
    sys.exit(main())
