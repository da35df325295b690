"""pipeline: skeleton_ingest + interaction_inference (and optionally retarget) in one process.

usage: ros2 run interaction_learning pipeline --ros-args -p model:=FILE [-p retarget:=true]
       [-p name:=value ...] [-p NODE:name:=value ...]

The same nodes, topics and parameters as the separate executables (see their --help), composed
in one process on one single-threaded executor: no process hand-offs between the stages, one
Python interpreter instead of two or three, the lowest end-to-end latency. ``-p name:=value``
reaches every node that declares ``name`` (e.g. ``model``, which both ingest and inference read);
``-p skeleton_ingest:rate:=30`` reaches one node.

Parameter of this executable (declared on its interaction_inference node, read-only):
  retarget (bool, false)  also run nao_retarget's retarget node in this process (interaction/
                          response -> nao/joint_commands); needs the nao_retarget package.
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import sys

from rcl_interfaces.msg import ParameterDescriptor

from .common import run_node


class Pipeline:
    """Builds the pipeline's nodes (the factory ``run_node`` spins on one executor)."""

    node_name = "pipeline"

    def __init__(self, **kwargs):
        self.kwargs = kwargs

    def __call__(self):
        return self.build(**self.kwargs)

    @staticmethod
    def build(**kwargs) -> list:
        """The nodes, in data-flow order: [ingest, inference(, retarget)]."""
        from .interaction_inference import InteractionInferenceNode
        from .skeleton_ingest import SkeletonIngestNode
        ingest = SkeletonIngestNode(**kwargs)
        nodes = [ingest]
        try:
            inference = InteractionInferenceNode(**kwargs)
            nodes.append(inference)
            want = inference.declare_parameter(
                "retarget", False, ParameterDescriptor(
                    description="pipeline: also run the retarget node in this process",
                    read_only=True)).value
            if not isinstance(want, bool):
                raise ValueError(f"parameter retarget={want!r} must be true or false")
            if want:
                try:
                    from nao_retarget.nodes.retarget import RetargetNode
                except ImportError as exc:
                    raise RuntimeError(f"retarget:=true needs the nao_retarget package ({exc})") from None
                nodes.append(RetargetNode(**kwargs))
        except BaseException:
            for n in reversed(nodes):
                n.destroy_node()
            raise
        return nodes


def main(args=None):
    return run_node(Pipeline(), args)


if __name__ == "__main__":
    sys.exit(main())
