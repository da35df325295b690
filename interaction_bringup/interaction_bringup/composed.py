"""composed_inference / composed_nao: the graph's nodes composed in one process.

usage: ros2 run interaction_bringup composed_inference --ros-args -p model:=FILE
       ros2 run interaction_bringup composed_nao --ros-args -p model:=FILE
       [-p name:=value ...] [-p NODE:name:=value ...]

The same nodes, topics and parameters as the separate executables (see their --help), composed
in one process on one single-threaded executor: no process hand-offs between the stages, one
Python interpreter instead of two, the lowest end-to-end latency. ``composed_inference`` runs
skeleton_ingest + interaction_inference; ``composed_nao`` adds NAO's retarget (skeleton in,
nao/joint_commands out). ``-p name:=value`` reaches every node that declares ``name`` (e.g.
``model``, which both ingest and inference read); ``-p skeleton_ingest:rate:=30`` or
``-p retarget:velocity_scale:=0.3`` reaches one node.

(Formerly ``ros2 run interaction_learning pipeline`` and ``ros2 run nao_retarget pipeline``:
those names still start these, with a deprecation warning.)
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys

from interaction_ros.node import _user_sets, run_node


class ComposedInference:
    """Builds the composed nodes (the factory ``run_node`` spins on one executor); a subclass
    adds nodes after them by overriding :meth:`extra_nodes`."""

    node_name = "composed_inference"
    #: parameters this executable does not take -> where they went (refused at start-up)
    MOVED = {"retarget": "the composition with retarget is `ros2 run interaction_bringup composed_nao`"}

    def __init__(self, **kwargs):
        self.kwargs = kwargs

    def __call__(self):
        return self.build(**self.kwargs)

    def extra_nodes(self, **kwargs) -> list:
        """Nodes after ingest and inference, in data-flow order (none here)."""
        return []

    def build(self, **kwargs) -> list:
        """The nodes, in data-flow order: [ingest, inference, *extra_nodes]."""
        from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
        from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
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


class ComposedNao(ComposedInference):
    """ingest -> inference -> retarget."""

    node_name = "composed_nao"
    MOVED = {}

    def extra_nodes(self, **kwargs) -> list:
        from nao_retarget.nodes.retarget import RetargetNode
        return [RetargetNode(**kwargs)]


def main(args=None):
    return run_node(ComposedInference(), args)


def main_nao(args=None):
    return run_node(ComposedNao(), args)


if __name__ == "__main__":
    sys.exit(main())
