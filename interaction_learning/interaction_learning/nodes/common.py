"""Small helpers shared by the nodes: declared-and-validated parameters and a `main` that runs
a node the way `ros2 run` does. Topic names, QoS and stamps are the run-time contract's
(``interaction_learning.contract``)."""
from __future__ import annotations

import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult


def declare(node, name, default, description, *, choices=None, min_value=None, max_value=None,
            read_only=False):
    """Declare a parameter with a descriptor (shown by `ros2 param describe`) and remember its
    constraints so :func:`install_validation` can reject bad values at start-up and at run time."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if choices:
        desc.additional_constraints = "one of: " + ", ".join(choices)
    if isinstance(default, float) and (min_value is not None or max_value is not None):
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(min_value if min_value is not None else -1e308),
            to_value=float(max_value if max_value is not None else 1e308), step=0.0)]
    elif isinstance(default, int) and not isinstance(default, bool) and (
            min_value is not None or max_value is not None):
        desc.integer_range = [IntegerRange(from_value=int(min_value if min_value is not None else -2**62),
                                           to_value=int(max_value if max_value is not None else 2**62),
                                           step=1)]
    node.declare_parameter(name, default, desc)
    rules = node.__dict__.setdefault("_param_rules", {})
    rules[name] = (choices, min_value, max_value)
    value = node.get_parameter(name).value
    problem = _check(name, value, rules[name])
    if problem:
        raise ValueError(problem)
    return value


def _check(name, value, rule):
    choices, lo, hi = rule
    if choices and value not in choices:
        return f"parameter {name}={value!r} must be one of {list(choices)}"
    if lo is not None and value < lo:
        return f"parameter {name}={value!r} must be >= {lo}"
    if hi is not None and value > hi:
        return f"parameter {name}={value!r} must be <= {hi}"
    return None


def install_validation(node, on_change=None):
    """Reject run-time parameter changes that break the declared constraints."""
    def callback(params):
        for p in params:
            rule = node._param_rules.get(p.name)
            if rule:
                problem = _check(p.name, p.value, rule)
                if problem:
                    return SetParametersResult(successful=False, reason=problem)
        if on_change:
            return on_change(params)
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(callback)


def run_node(factory, args=None, executor_factory=None) -> int:
    """`ros2 run` entry: init, build the node (a ValueError/RuntimeError from the constructor is
    one clear error line and exit code 1, not a traceback), spin until Ctrl-C. ``factory`` may
    return one node or a list of nodes (a single-process pipeline): all of them spin on one
    single-threaded executor (one thread per process, no wait-set contention)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .. import blas_threads
    if args is None:
        args = sys.argv
    if any(a in ("-h", "--help") for a in args[1:]) and "--ros-args" not in args:
        print(sys.modules[factory.__module__].__doc__ or factory.__doc__ or "")
        return 0
    rclpy.init(args=args)
    nodes = []
    try:
        try:
            made = factory()
            nodes = list(made) if isinstance(made, (list, tuple)) else [made]
        except (ValueError, RuntimeError, OSError) as exc:
            rclpy.logging.get_logger(getattr(factory, "node_name", "node")).fatal(str(exc))
            return 1
        nodes[0].get_logger().info(f"math libraries: {blas_threads.describe()}")
        executor = executor_factory() if executor_factory else SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
