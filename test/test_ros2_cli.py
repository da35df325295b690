"""The pipeline as a ROS 2 user drives it, with the real `ros2` command line: `ros2 launch` under a
namespace, `ros2 topic echo` of the responses, `ros2 param set` taking effect (and refused for a
read-only parameter or a bad model file), Ctrl-C stopping everything cleanly.

Needs the standard tools (ros2cli, launch_ros; tf2_msgs for /tf), which the PyPI ROS wheels lack:
`../shared/ros2_tools/install.sh .venv build/ros2_tools` installs them (.ci/run does it when
../shared/ros2_tools exists). Without them these tests skip with that message."""
import importlib.util
import os
import pathlib
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml

from conftest import INSTALL, MARTIAL_ARTS, REPO, driver_and_executor, sample_model_files, spin_until
from ros_helpers import started_with

NS = "/rosws_cli_test"


def _tools_setup():
    p = os.environ.get("ROS2_TOOLS_SETUP")
    return pathlib.Path(p) if p else REPO / "build" / "ros2_tools" / "install" / "setup.bash"


@pytest.fixture(scope="module")
def ros2_env():
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    setup = _tools_setup()
    if setup.is_file():
        out = subprocess.run(["bash", "-c", f'source "{setup}" >/dev/null 2>&1; env -0'], env=env,
                             capture_output=True, check=True).stdout
        env = dict(kv.split("=", 1) for kv in out.decode().split("\0") if "=" in kv)
    # The tools' own colcon install (composition_interfaces, tf2_msgs) must be there too: a venv
    # with ros2cli but without it cannot load launch_ros.
    if (not setup.is_file() or shutil.which("ros2", path=env.get("PATH")) is None
            or importlib.util.find_spec("ros2launch") is None):
        pytest.skip("the real ros2 command line (ros2cli, ros2launch) is not installed here: "
                    "run ../shared/ros2_tools/install.sh .venv build/ros2_tools (CI does it when "
                    "../shared/ros2_tools exists)")
    yield env
    subprocess.run(["ros2", "daemon", "stop"], env=env, capture_output=True, timeout=30)


def ros2(env, *args, timeout=60):
    """Run a ros2 command; without the daemon a fresh CLI node may not have discovered the
    target node or topic yet ("Node not found", "Could not determine the type"): try again, up
    to ten times (discovery of a fresh CLI participant takes seconds on a loaded machine)."""
    for _ in range(10):
        r = subprocess.run(["ros2", *args], env=env, capture_output=True, text=True, timeout=timeout)
        out = r.stdout + r.stderr
        if "Node not found" not in out and "Could not determine the type" not in out:
            break
        time.sleep(2.0)
    return r.returncode, out


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return sample_model_files(tmp_path_factory.mktemp("model"), ("punch_right_high", "kick_left_low"), 2,
                              pm_im=dict(n_states=8))["pm_im"]


def test_pkg_xml_and_launch_file_are_installed(ros2_env):
    rc, out = ros2(ros2_env, "pkg", "xml", "nao_sim_bridge")
    assert rc == 0 and "<exec_depend>tf2_msgs</exec_depend>" in out and "mujoco" in out, out
    rc, out = ros2(ros2_env, "pkg", "xml", "interaction_learning")
    assert rc == 0 and "launch_ros" in out and "ament_index_python" in out and "rosbags" in out, out
    rc, out = ros2(ros2_env, "pkg", "xml", "interaction_bringup")
    assert rc == 0 and all(f"<exec_depend>{p}</exec_depend>" in out for p in (
        "interaction_learning", "nao_retarget", "nao_sim_bridge")), out
    rc, out = ros2(ros2_env, "launch", "interaction_bringup", "pipeline.launch.py", "--show-args")
    assert rc == 0, out
    for arg in ("model", "algorithm", "namespace", "use_sim_time", "sim", "floating", "bag",
                "input_type", "contact_radius", "contact_source"):
        assert f"'{arg}'" in out, f"launch argument {arg} missing:\n{out}"
    # Its old name in interaction_learning says where it moved and starts nothing.
    rc, out = ros2(ros2_env, "launch", "interaction_learning", "pipeline.launch.py", "--show-args")
    assert rc != 0 and "ros2 launch interaction_bringup pipeline.launch.py" in out, out


def test_launch_under_a_namespace_echo_and_param_set(ros2_env, model, ros_context):
    from interaction_msgs.msg import AgentPosture
    # Started with the default SIGINT/SIGTERM dispositions, whatever this test run inherited:
    # `ros2 launch` (upstream) does not take SIGINT back when it inherits it ignored, and with
    # respawn (the default) it would then restart the nodes that the group's SIGINT stopped.
    launch = subprocess.Popen(
        started_with(["ros2", "launch", "interaction_bringup", "pipeline.launch.py", f"model:={model}",
                      f"namespace:={NS}", f"bag:={MARTIAL_ARTS / 'kick_left_low_03'}", "bag_loop:=true",
                      "floating:=false"], "SIG_DFL"),
        env=ros2_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    with driver_and_executor(ros_context, name="cli_probe") as (probe, ex):
        observed = []
        probe.create_subscription(AgentPosture, f"{NS}/interaction/observed", observed.append, 100)
        try:
            nodes = {f"{NS}/{n}" for n in ("skeleton_ingest", "interaction_inference", "retarget", "nao_sim",
                                           "interaction_markers", "bag_replay")}
            assert spin_until(ex, lambda: nodes <= set(probe.get_fully_qualified_node_names()), 90.0, 0.1), \
                probe.get_fully_qualified_node_names()
            want = {f"{NS}/{t}" for t in ("human/joint_states", "interaction/observed", "interaction/response",
                                          "interaction/behaviors", "interaction/markers", "nao/joint_commands",
                                          "nao/joint_states", "robot_description")}

            def topic_names():
                return {n for n, _ in probe.get_topic_names_and_types()}
            assert spin_until(ex, lambda: want <= topic_names(), 30.0, 0.1), sorted(want - topic_names())
            # Every topic of the namespaced nodes resolves under the namespace (the graph may also hold
            # other tests' un-namespaced topics, so ask per node rather than for the whole graph).
            outside = set()
            for name in nodes:
                ns, base = name.rsplit("/", 1)
                for get in (probe.get_publisher_names_and_types_by_node,
                            probe.get_subscriber_names_and_types_by_node):
                    outside |= {t for t, _ in get(base, ns) if not t.startswith(NS + "/")}
            # /diagnostics is absolute by convention (diagnostic_updater, the aggregator listen there).
            assert outside <= {"/rosout", "/parameter_events", "/diagnostics"}, sorted(outside)

            rc, out = ros2(ros2_env, "topic", "echo", "--once", "--no-daemon", f"{NS}/interaction/response",
                           "--field", "behavior", timeout=60)
            assert rc == 0 and out.split()[0] in ("kick_left_low", "punch_right_high"), out

            # A parameter that takes effect: the ingest's agent_id, in every posture from then on.
            rc, out = ros2(ros2_env, "param", "set", "--no-daemon", f"{NS}/skeleton_ingest", "agent_id", "partner_2")
            assert rc == 0 and "successful" in out.lower(), out
            spin_until(ex, lambda: False, 1.5)          # drain what was queued while the CLI ran
            n = len(observed)
            assert spin_until(ex, lambda: len(observed) > n + 10, 20.0)
            assert {m.agent_id for m in observed[n:]} == {"partner_2"}
            # The model is the contract: a rate other than the model's is refused with the reason.
            rc, out = ros2(ros2_env, "param", "set", "--no-daemon", f"{NS}/skeleton_ingest", "rate", "20.0")
            assert "failed" in out.lower() and "disagrees with the model" in out, out

            rc, out = ros2(ros2_env, "param", "set", "--no-daemon", f"{NS}/retarget", "timeout", "5.0")
            assert rc == 0 and "successful" in out.lower(), out
            rc, out = ros2(ros2_env, "param", "get", "--no-daemon", f"{NS}/retarget", "timeout")
            assert "5.0" in out, out

            # Refused with the reason, and the running model is what `param get` reports.
            rc, out = ros2(ros2_env, "param", "set", "--no-daemon", f"{NS}/skeleton_ingest", "input_topic", "x")
            assert "read-only" in out, out
            rc, out = ros2(ros2_env, "param", "set", "--no-daemon", f"{NS}/interaction_inference", "model",
                           "/nonexistent.npz")
            assert "failed" in out.lower() and "/nonexistent.npz" in out, out
            rc, out = ros2(ros2_env, "param", "get", "--no-daemon", f"{NS}/interaction_inference", "model")
            assert str(model) in out, out
        finally:
            t0 = time.monotonic()
            os.killpg(launch.pid, signal.SIGINT)
            try:
                log = launch.communicate(timeout=30)[0]
            except subprocess.TimeoutExpired:
                os.killpg(launch.pid, signal.SIGKILL)
                log = launch.communicate()[0]
    assert launch.returncode == 0, log[-4000:]
    assert "Traceback" not in log, log[-4000:]
    assert "np.float64" not in log, "numpy reprs in the logs"
    assert log.count("process has finished cleanly") >= 5, log[-4000:]
    stop_s = time.monotonic() - t0
    print(f"ros2 launch stopped {stop_s:.1f} s after SIGINT")
    assert stop_s < 10.0, log[-4000:]
    # Start-up logs name the resolved (namespaced) topics.
    assert f"{NS}/human/joint_states -> {NS}/interaction/observed" in log, log[-4000:]


@pytest.mark.slow
def test_ros2_param_lists_sets_and_swaps_the_algorithm_parameters(ros2_env, model, tmp_path):
    """`ros2 param list/set/dump` on interaction_inference: the loaded algorithm's run-time
    parameters are there, a valid value is taken, a bad one refused with the reason; swapping
    the model for another algorithm's (`ros2 param set model`) replaces them by the new model's.
    (Descriptors, every parameter of every algorithm: test_ros_params, in-process; each CLI
    call here costs 2-4 s.)"""
    hmm = sample_model_files(tmp_path, ("punch_right_high", "kick_left_low"), 1,
                             hmm_ppca_im=dict(n_states=4, n_components=2, n_iter=3))["hmm_ppca_im"]
    ns = NS + "_params"
    node = f"{ns}/interaction_inference"
    proc = subprocess.Popen(
        [str(INSTALL / "interaction_learning" / "lib" / "interaction_learning" / "interaction_inference"),
         "--ros-args", "-p", f"model:={model}", "-r", f"__ns:={ns}"],
        env=ros2_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        rc, out = ros2(ros2_env, "param", "list", node)
        assert rc == 0, out
        names = out.split()
        assert "response" in names and "response_smoothing" not in names, out
        rc, out = ros2(ros2_env, "param", "set", node, "response", "map")
        assert rc == 0 and "successful" in out.lower(), out

        rc, out = ros2(ros2_env, "param", "set", node, "model", str(hmm))
        assert rc == 0 and "successful" in out.lower(), out
        rc, out = ros2(ros2_env, "param", "dump", node)          # names and values at once
        params = yaml.safe_load(out)[node]["ros__parameters"]
        assert params["response_smoothing"] == 0.3 and "response" not in params, out   # the new model's
        rc, out = ros2(ros2_env, "param", "set", node, "response_smoothing", "2.0")
        assert "failed" in out.lower() and "0.99" in out, out          # out of range, with the range
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        log = proc.communicate(timeout=20)[0]
    assert proc.returncode == 0 and "Traceback" not in log, log[-3000:]
    assert "parameter response set to 'map'" in log, log[-3000:]
