"""Node performance structure: one thread per node process, model loading off the executor
thread (frames keep flowing while a file is read, then an atomic swap)."""
import threading
import time

import pytest

from rclpy.parameter import Parameter

from interaction_msgs.srv import LoadModel
from ros_helpers import bag_messages
from test_pipeline_nodes import BEHAVIORS, HELD_OUT, Graph, models  # noqa: F401  (fixture)


def test_frames_keep_flowing_while_a_model_loads(ros_context, models):  # noqa: F811
    g = Graph(ros_context, models["pm_im"])
    try:
        node = g.inference
        real = node._load_engine
        loading = {"threads": set()}
        release = threading.Event()

        def slow_load(path):
            loading["threads"].add(threading.current_thread().name)
            release.wait(5.0)                   # a slow disk: held until the test lets go
            return real(path)
        node._load_engine = slow_load
        client = g.node.create_client(LoadModel, "/interaction_inference/load_model")
        assert g.settle(client.service_is_ready)
        fut = client.call_async(LoadModel.Request(path=str(models["ppca_im"])))
        msgs = [m for _, m in bag_messages(HELD_OUT)]
        assert g.settle(lambda: bool(loading["threads"]), 3.0)
        n = len(g.responses)
        g.feed(msgs[:30])
        # The old model answered every frame while the new one was still loading.
        ok = g.settle(lambda: len(g.responses) >= n + 10, 3.0)
        assert ok, (n, len(g.responses), node.frames, g.ingest.received, len(g.observed))
        assert not fut.done() and all(r.algorithm == "pm_im" for r in g.responses)
        assert loading["threads"] == {"load_model"}          # not the executor thread
        release.set()
        assert g.settle(fut.done, 5.0)
        assert fut.result().success and list(fut.result().behaviors) == BEHAVIORS
        g.feed(msgs[30:])
        assert g.settle(lambda: g.responses[-1].algorithm == "ppca_im")
    finally:
        g.close()


@pytest.mark.parametrize("executor", ["single", "events"])
def test_single_process_pipeline_with_retarget(ros_context, models, installed_env, executor):  # noqa: F811
    """interaction_bringup's `composed_nao`: ingest + inference + retarget in one process, the same topics and
    parameters as the separate nodes; every frame answered with a response and a NAO command.
    Also with the opt-in EventsExecutor (INTERACTION_LEARNING_EXECUTOR=events)."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from conftest import driver_and_executor, spin_until
    from interaction_msgs.msg import InteractionResponse
    from ros_helpers import Process
    proc = Process("interaction_bringup", "composed_nao", "--ros-args", "-p", f"model:={models['pm_im']}",
                   "-p", "skeleton_ingest:max_gap:=2.0",
                   env=dict(installed_env, INTERACTION_LEARNING_EXECUTOR=executor), log="capture")
    with driver_and_executor(ros_context, name="robot_software") as (node, ex):
        responses, commands = [], []
        node.create_subscription(InteractionResponse, "/interaction/response", responses.append, 100)
        node.create_subscription(JointState, "/nao/joint_commands", commands.append, 100)
        pub = node.create_publisher(JointState, "/human/joint_states", qos_profile_sensor_data)
        try:
            assert spin_until(ex, lambda: pub.get_subscription_count() > 0
                              and node.count_publishers("/nao/joint_commands") > 0, 30.0), proc.stop()
            want = {"skeleton_ingest", "interaction_inference", "retarget"}
            assert spin_until(ex, lambda: want <= {n for n, _ in node.get_node_names_and_namespaces()}, 10.0)
            msgs = [m for _, m in bag_messages(HELD_OUT)]
            for m in msgs[:60]:                     # 2 s at the bag's 30 Hz
                pub.publish(m)
                spin_until(ex, lambda: False, 1.0 / 30.0, step=0.005)
            assert spin_until(ex, lambda: len(responses) >= 20, 10.0), (len(responses), proc.stop())
            stamps = {(r.header.stamp.sec, r.header.stamp.nanosec) for r in responses}
            assert len(responses) == 20 and responses[-1].algorithm == "pm_im"
            # The retarget stage in the same process answered the responses (same stamps).
            assert spin_until(ex, lambda: len({(c.header.stamp.sec, c.header.stamp.nanosec)
                                               for c in commands} & stamps) >= 20, 5.0)
            # Per-node parameters reach their node in the shared process.
            from rcl_interfaces.srv import GetParameters
            cli = node.create_client(GetParameters, "/skeleton_ingest/get_parameters")
            assert spin_until(ex, cli.service_is_ready, 10.0)
            fut = cli.call_async(GetParameters.Request(names=["max_gap"]))
            assert spin_until(ex, fut.done, 10.0)
            assert fut.result().values[0].double_value == 2.0
        finally:
            out = proc.stop()
    assert "math libraries: 1 BLAS thread" in out and "Traceback" not in out, out
    assert ("executor: EventsExecutor" if executor == "events" else "executor: SingleThreadedExecutor") in out
    assert proc.returncode == 0, out


def test_an_unknown_executor_is_one_clear_error(models, installed_env):  # noqa: F811
    from ros_helpers import Process
    proc = Process("interaction_learning", "interaction_inference", "--ros-args", "-p",
                   f"model:={models['pm_im']}", env=dict(installed_env, INTERACTION_LEARNING_EXECUTOR="fast"),
                   log="capture")
    proc.popen.wait(timeout=30)
    out = proc.stop()
    assert proc.returncode == 1 and "Traceback" not in out, out
    assert "INTERACTION_LEARNING_EXECUTOR='fast' must be one of ['single', 'events']" in out, out



def test_nodes_carry_only_the_waitables_they_need(ros_context, models):  # noqa: F811
    """Every waitable is in the executor's wait set on every wake-up: the nodes start no
    ~/get_type_description service and their publishers no QoS event handlers; the parameter
    services stay (and work), the subscriptions keep their incompatible-QoS warnings, and the
    type description service comes back when a user asks for it."""
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor

    from conftest import spin_until
    from interaction_learning.nodes.interaction_inference import InteractionInferenceNode
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    from nao_retarget.nodes.retarget import RetargetNode
    params = {"describe_parameters", "get_parameters", "get_parameter_types", "list_parameters",
              "set_parameters", "set_parameters_atomically"}
    nodes = [SkeletonIngestNode(context=ros_context),
             InteractionInferenceNode(context=ros_context, parameter_overrides=[
                 Parameter("model", value=str(models["pm_im"]))]),
             RetargetNode(context=ros_context)]
    own = {"skeleton_ingest": set(), "interaction_inference": {"load_model"}, "retarget": set()}
    try:
        for n in nodes:
            services = {s.srv_name.split("/")[-1] for s in n.services}
            assert services == params | own[n.get_name()], (n.get_name(), services)
            subs = list(n.subscriptions)
            assert all(not p.event_handlers for p in n.publishers)
            handlers = list(n.waitables)
            assert len(handlers) == sum(len(s.event_handlers) for s in subs) and handlers
            assert len(list(n.timers)) == 1
            wait_set = len(subs) + len(list(n.timers)) + len(services) + len(handlers)
            assert wait_set <= 11, (n.get_name(), wait_set)        # was 15-20
        # The parameter services answer (as `ros2 param set` uses them).
        ex = SingleThreadedExecutor(context=ros_context)
        for n in nodes:
            ex.add_node(n)
        client = nodes[0].create_client(SetParameters, "/skeleton_ingest/set_parameters")
        assert spin_until(ex, client.service_is_ready, 5.0)
        fut = client.call_async(SetParameters.Request(parameters=[ParameterMsg(
            name="max_gap", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.8))]))
        assert spin_until(ex, fut.done, 5.0) and fut.result().results[0].successful
        assert nodes[0].max_gap == 0.8
        ex.shutdown()
        # Asked for: the type description service is there.
        extra = SkeletonIngestNode(context=ros_context, namespace="with_types", parameter_overrides=[
            Parameter("start_type_description_service", value=True)])
        assert "get_type_description" in {s.srv_name.split("/")[-1] for s in extra.services}
        extra.destroy_node()
    finally:
        for n in nodes:
            n.destroy_node()
