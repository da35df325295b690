"""Shared fixtures: a private rclpy Context per test, spinning helpers, paths."""
import contextlib
import os
import pathlib
import sys
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
INSTALL = REPO / "install"
SHARED = REPO.parent / "shared"

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
# MuJoCo picks its OpenGL backend when first imported (by any test module): headless EGL.
os.environ.setdefault("MUJOCO_GL", "egl")


def shared_path(*parts) -> pathlib.Path:
    """A file under ../shared, or skip the test with a clear message when it is absent."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} is absent: this test needs the project's shared data beside the repo")
    return p


@pytest.fixture
def ros_context():
    """rclpy initialised on a private Context, shut down after the test."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        try:
            rclpy.shutdown(context=ctx)
        except Exception:  # already shut down by the test
            pass


@contextlib.contextmanager
def driver_and_executor(ros_context, *nodes, name="driver"):
    """``with driver_and_executor(ctx, node_under_test, name="probe") as (driver, executor):``

    A plain rclpy node ``name`` (the test's own publishers, subscriptions and clients) and one
    SingleThreadedExecutor spinning it with ``nodes``; on leaving, the executor is shut down and
    every node (``nodes`` and the driver) destroyed, however the block ends."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    driver = rclpy.create_node(name, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    everyone = (*nodes, driver)
    for n in everyone:
        executor.add_node(n)
    try:
        yield driver, executor
    finally:
        executor.shutdown()
        for n in everyone:
            n.destroy_node()


def spin_until(executor, predicate, timeout=5.0, step=0.02):
    """Step ``executor`` with spin_once until ``predicate()`` is true or ``timeout`` passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return predicate()


@pytest.fixture
def installed_env():
    """Environment for child processes that run installed executables."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return env
