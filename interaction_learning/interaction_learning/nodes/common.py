"""The node helpers' former name: this module *is* :mod:`interaction_ros.node` (the node base,
parameter declaration, ``run_node``)."""
import sys

from interaction_ros import node as _module

sys.modules[__name__] = _module
