"""Small helpers shared by the nodes: declared-and-validated parameters and a `main` that runs
a node the way `ros2 run` does. Topic names, QoS and stamps: :mod:`interaction_ros.topics`,
:mod:`interaction_ros.stamps`."""
from __future__ import annotations

import math
import os
import sys
import time

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter

from .heap import freeze_startup_heap

TYPE_DESCRIPTION_PARAM = "start_type_description_service"   # rclpy's node parameter


class LeanNode(Node):
    """An rclpy Node with only the waitables the project's nodes need (each one is added to,
    and checked in, the executor's wait set on every wake-up: per message, not per second).

    * No ``~/get_type_description`` service: nothing in the graph asks for it (the tools have
      the message definitions installed; bags store their own type hashes). A user who wants it
      gives ``-p start_type_description_service:=true`` (command line or params file).
    * Publishers without rclpy's default QoS event handlers (two waitables each: the
      incompatible-QoS and incompatible-type warnings). The subscriptions keep theirs, so a
      mismatch on a node's input is still reported where it matters, by the subscriber.
    * The six parameter services stay (`ros2 param get/set/list/describe`).
    """

    def __init__(self, node_name, **kwargs):
        overrides = list(kwargs.pop("parameter_overrides", None) or [])
        if not any(p.name == TYPE_DESCRIPTION_PARAM for p in overrides) and not _user_sets(
                TYPE_DESCRIPTION_PARAM, kwargs.get("cli_args")):
            overrides.append(Parameter(TYPE_DESCRIPTION_PARAM, value=False))
        super().__init__(node_name, parameter_overrides=overrides, **kwargs)

    def create_publisher(self, *args, event_callbacks=None, **kwargs):
        if event_callbacks is None:
            event_callbacks = PublisherEventCallbacks(use_default_callbacks=False)
        return super().create_publisher(*args, event_callbacks=event_callbacks, **kwargs)


def _user_sets(name, cli_args=None) -> bool:
    """Whether the process's (or the node's own) ROS arguments set parameter ``name``, with
    ``-p`` or in a ``--params-file`` (for any node: then rclpy's own rules apply to every node
    of the process)."""
    args = list(sys.argv) + list(cli_args or [])
    for i, a in enumerate(args):
        if f"{name}:=" in a:
            return True
        if a == "--params-file" and i + 1 < len(args):
            try:
                with open(args[i + 1]) as f:
                    if name in f.read():
                        return True
            except OSError:
                pass
    return False


def declare(node, name, default, description, *, choices=None, min_value=None, max_value=None,
            read_only=False, on_set=None, ignore_override=False):
    """Declare a parameter with a descriptor (shown by `ros2 param describe`) and remember its
    constraints so :func:`install_validation` can reject bad values at start-up and at run time.

    Every parameter either takes effect when set at run time or is read-only, never accepted and
    ignored: give ``on_set(value)`` (applies the new value; raises ValueError with the reason to
    reject it, before changing anything) or ``read_only=True`` (`ros2 param set` is refused).
    :func:`install_validation` refuses a node that declares a parameter with neither.
    ``ignore_override``: declare with ``default`` even if the command line or a parameter file
    set ``name`` (a value the node takes from elsewhere, e.g. a newly loaded model's)."""
    desc = ParameterDescriptor(description=description + (" (read-only: set it at start-up)"
                                                          if read_only else ""),
                               read_only=read_only)
    if choices:
        desc.additional_constraints = "one of: " + ", ".join(repr(c) for c in choices)
    if isinstance(default, float) and (min_value is not None or max_value is not None):
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(min_value if min_value is not None else -1e308),
            to_value=float(max_value if max_value is not None else 1e308), step=0.0)]
    elif isinstance(default, int) and not isinstance(default, bool) and (
            min_value is not None or max_value is not None):
        desc.integer_range = [IntegerRange(from_value=int(min_value if min_value is not None else -2**62),
                                           to_value=int(max_value if max_value is not None else 2**62),
                                           step=1)]
    node.declare_parameter(name, default, desc, ignore_override=ignore_override)
    rules = node.__dict__.setdefault("_param_rules", {})
    rules[name] = (choices, min_value, max_value)
    if not read_only:
        node.__dict__.setdefault("_param_appliers", {})[name] = on_set
    value = node.get_parameter(name).value
    problem = _check(name, value, rules[name])
    if problem:
        raise ValueError(problem)
    return value


def undeclare(node, name) -> None:
    """Undeclare a parameter made with :func:`declare` (gone from `ros2 param list`; setting it
    is refused as undeclared) and forget its constraints and applier."""
    node.undeclare_parameter(name)
    node.__dict__.get("_param_rules", {}).pop(name, None)
    node.__dict__.get("_param_appliers", {}).pop(name, None)


def declare_topic(node, name, default, description):
    """:func:`declare` a topic-name parameter: read-only, because the node makes its publisher or
    subscription once, at start-up (remapping the topic works as well). ``default``: the
    run-time contract's relative name."""
    return declare(node, name, default, description, read_only=True)


def declare_attribute(node, name, default, description, *, attr=None, **constraints):
    """:func:`declare` a parameter whose value is simply the node's attribute ``attr`` (default:
    the parameter's name): set now, and again whenever the parameter is set at run time (after
    validation). ``constraints``: choices, min_value, max_value. Returns the value."""
    attr = attr or name
    value = declare(node, name, default, description, on_set=lambda v: setattr(node, attr, v), **constraints)
    setattr(node, attr, value)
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
    """Install the run-time parameter callback: a change breaking the declared constraints is
    rejected with the reason; an accepted one is applied by its parameter's ``on_set``.

    rclpy calls the callback before it stores the values, so an applier sees the new value as
    its argument and the old ones through ``get_parameter``. In a multi-parameter (atomic) set
    the appliers run in order; the first that fails rejects the set (those before it have
    taken effect and are reported)."""
    appliers = node.__dict__.get("_param_appliers", {})
    unhandled = sorted(n for n, fn in appliers.items() if fn is None)
    if unhandled:
        raise RuntimeError(f"{node.get_name()}: parameters {unhandled} are neither read-only nor "
                           "applied at run time (declare(..., on_set=...) or read_only=True)")

    def callback(params):
        for p in params:
            rule = node._param_rules.get(p.name)
            if rule:
                problem = _check(p.name, p.value, rule)
                if problem:
                    return SetParametersResult(successful=False, reason=problem)
        applied = []
        for p in params:
            fn = appliers.get(p.name)
            if fn is None:
                continue
            if p.value == node.get_parameter(p.name).value:
                continue        # unchanged: nothing to apply
            try:
                fn(p.value)
            except (ValueError, OSError, RuntimeError) as exc:
                done = f" (already applied: {applied})" if applied else ""
                return SetParametersResult(successful=False, reason=f"{p.name}: {exc}{done}")
            applied.append(p.name)
            node.get_logger().info(f"parameter {p.name} set to {p.value!r}")
        if on_change:
            return on_change(params)
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(callback)


def plain(value):
    """A value as plain Python for logs and messages (numpy scalars print as 0.5, not
    np.float64(0.5)); dicts, lists and tuples converted recursively."""
    if isinstance(value, dict):
        return {plain(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(plain(v) for v in value)
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", 1) == 0:
        return value.item()
    return value


def warn_throttled(node, key: str, period: float, message: str) -> None:
    """A warning at most once per ``period`` seconds (monotonic clock) per ``key``. Unlike
    rclpy's throttle_duration_sec, which is fixed per call site (a changed value raises), the
    period can follow a run-time parameter."""
    now = time.monotonic()
    last = node.__dict__.setdefault("_warned_at", {})
    if period <= 0 or now - last.get(key, -math.inf) >= period:
        last[key] = now
        node.get_logger().warning(message)


def request_stop_on_signals():
    """SIGINT / SIGTERM set the returned Event instead of raising inside a callback: a tool or
    node finishes the callback it is in, then stops (rclpy's own handlers shut the context
    down under running callbacks, which then fail with 'context is not valid')."""
    import signal
    import threading
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    return stop


def finish(nodes, code: int, leave: bool) -> int:
    """Orderly end of a node process: destroy ``nodes`` (last first), shut rclpy down, and when
    ``leave`` (a console entry point) leave the process at once with ``code``."""
    import rclpy
    for node in reversed(list(nodes)):
        node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    if leave:
        exit_now(code)
    return code


def exit_now(code: int = 0):
    """Leave the process at once after an orderly ROS shutdown (entities destroyed, context shut
    down, logs flushed): skips the interpreter's module teardown and the DDS participant's
    deferred destruction, which take 0.3-0.7 s and do nothing the graph still needs."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


EXECUTOR_ENV = "INTERACTION_LEARNING_EXECUTOR"
EXECUTORS = ("single", "events")


def make_executor():
    """The executor a node process spins: ``single`` (default, rclpy's SingleThreadedExecutor)
    or, opt-in with ``INTERACTION_LEARNING_EXECUTOR=events``, rclpy's experimental C++
    EventsExecutor (no wait set rebuilt per wake-up, so less CPU per message: doc/speed.md;
    experimental in rclpy, so not the default). Raises ValueError on another value."""
    from rclpy.executors import SingleThreadedExecutor
    kind = os.environ.get(EXECUTOR_ENV, "single") or "single"
    if kind not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV}={kind!r} must be one of {list(EXECUTORS)}")
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def run_node(factory, args=None, executor_factory=None) -> int:
    """`ros2 run` entry: init, build the node (a ValueError/RuntimeError from the constructor is
    one clear error line and exit code 1, not a traceback), spin until SIGINT/SIGTERM, then
    stop cleanly (exit code 0) within a spin period. ``factory`` may return one node or a list
    of nodes (a single-process pipeline): all of them spin on one executor. ``args=None``: the process's own
    arguments, and the process exits when done (:func:`exit_now`)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from . import blas_threads
    entry = args is None
    if args is None:
        args = sys.argv
    if any(a in ("-h", "--help") for a in args[1:]) and "--ros-args" not in args:
        print(sys.modules[factory.__module__].__doc__ or factory.__doc__ or "")
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = request_stop_on_signals()
    nodes = []
    executor = None
    code = 0
    # The process's DDS participant comes up with its first node: a hidden one (leading
    # underscore) made before the factory, which may load a model for half a second, lets
    # discovery run meanwhile, so a respawned node finds its peers sooner. It ignores the command
    # line's remaps, or `-r __node:=X` would give it the real node's name for that moment.
    early = rclpy.create_node("_" + getattr(factory, "node_name", "node") + "_discovery",
                              enable_rosout=False, start_parameter_services=False,
                              use_global_arguments=False)
    try:
        try:
            try:
                made = factory()
            finally:
                early.destroy_node()
            nodes = list(made) if isinstance(made, (list, tuple)) else [made]
        except (ValueError, RuntimeError, OSError) as exc:
            rclpy.logging.get_logger(getattr(factory, "node_name", "node")).fatal(str(exc))
            code = 1
            return code
        nodes[0].get_logger().info(f"math libraries: {blas_threads.describe()}")
        try:
            executor = executor_factory() if executor_factory else make_executor()
        except ValueError as exc:
            nodes[0].get_logger().fatal(str(exc))
            code = 1
            return code
        nodes[0].get_logger().info(f"executor: {type(executor).__name__}")
        for node in nodes:
            executor.add_node(node)
        # Start-up state out of the collector's full sweeps: 10 ms each, the latency tail.
        freeze_startup_heap()
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=0.2)
        finish(nodes, code, entry)
    return code


def moved_executable(old: str, package: str, executable: str, args=None) -> int:
    """An executable name that moved to a package above this one: one line naming the new
    command, exit code 2 (``--help``: the same as its usage, exit code 0). It starts nothing (a
    package never starts an executable of a package it does not declare)."""
    args = list(sys.argv[1:] if args is None else args)
    if "-h" in args or "--help" in args:
        print(f"usage: ros2 run {package} {executable} ...   ({old} moved there; same arguments)")
        return 0
    print(f"{old}: error: moved to `ros2 run {package} {executable}` (same arguments)",
          file=sys.stderr)
    return 2
