"""Shared fixtures: a private rclpy Context per test, spinning helpers, paths."""
# The test process pins the math libraries to one thread before numpy loads, like every node and
# tool (unpinned, OpenBLAS spins one thread per core and the small linear algebra of the tests
# runs up to 10x slower on a loaded 2-core machine). Children inherit the variables; the tests
# of the pinning itself start their children with a clean environment (test_blas_threads).
from interaction_ros import blas_threads  # noqa: F401,E402  (first: before numpy)
import contextlib
import os
import pathlib
import sys
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
INSTALL = REPO / "install"
# ../shared beside the repo; SHARED_DIR names it elsewhere (e.g. a worktree of the repo)
SHARED = pathlib.Path(os.environ.get("SHARED_DIR") or REPO.parent / "shared")
MARTIAL_ARTS = REPO / "bags" / "martial_arts"      # the sample bags the tests train on and replay

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
sys.path.append(str(REPO))          # the studies package (studies/), imported like any module
# MuJoCo picks its OpenGL backend when first imported (by any test module): headless EGL.
os.environ.setdefault("MUJOCO_GL", "egl")


def sample_model_files(folder, behaviors, trials, **params_by_algorithm) -> dict:
    """Small libraries trained on the sample martial-arts bags (trials ``00`` .. ``trials-1`` of
    each of ``behaviors``; canonical angles at the model rate, seed 0), saved as model files:
    ``sample_model_files(d, ["kick_left_low"], 2, pm_im={"n_states": 8})`` -> {"pm_im": d/"pm_im.npz"}."""
    from interaction_learning import skeleton as sk
    from interaction_learning.contract import MODEL_RATE_HZ
    from interaction_learning.dataset import load_training_set
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import save_library
    labelled = [(b, MARTIAL_ARTS / f"{b}_{k:02d}") for b in behaviors for k in range(trials)]
    data = load_training_set(labelled=labelled, rate=MODEL_RATE_HZ)
    paths = {}
    for algorithm, params in params_by_algorithm.items():
        lib = InteractionLibrary(algorithm, random_state=0, **params).fit(data.demos)
        paths[algorithm] = pathlib.Path(folder) / f"{algorithm}.npz"
        save_library(paths[algorithm], lib, sk.ANGLE_NAMES, sk.ANGLE_NAMES, MODEL_RATE_HZ)
    return paths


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


def publish_time(info) -> float:
    """The DDS source timestamp (s, system clock) of a received message, from the message info a
    two-argument subscription callback gets: when the publisher sent it. Timing checks of what a
    node publishes use it rather than the receive time, which a busy executor delays by tens
    of milliseconds for one message and not the next."""
    return info["source_timestamp"] * 1e-9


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
