"""interaction_msgs: every message and the service round-trip through rclpy over DDS."""
import subprocess
import sys
import textwrap

import pytest
from builtin_interfaces.msg import Duration, Time
from rclpy.qos import QoSProfile, ReliabilityPolicy

from conftest import driver_and_executor, spin_until
from interaction_msgs.msg import AgentPosture, BehaviorLikelihoods, InteractionResponse
from interaction_msgs.srv import LoadModel


def _posture():
    m = AgentPosture()
    m.header.stamp = Time(sec=12, nanosec=345_000_000)
    m.header.frame_id = "kinect"
    m.agent_id = "human"
    m.role = AgentPosture.ROLE_OPPONENT
    m.tracking_state = AgentPosture.TRACKING_TRACKED
    m.joint_names = ["Hips.z", "Hips.y", "Hips.x"]
    m.angles = [0.1, -0.2, 3.0]
    return m


def _response():
    m = InteractionResponse()
    m.header.stamp = Time(sec=7, nanosec=1)
    m.header.frame_id = "kinect"
    m.algorithm = "pm_im"
    m.behavior = "punch_right_high"
    m.joint_names = ["RightArm.z", "RightArm.y"]
    m.positions = [0.5, -1.25]
    m.variances = [0.01, 0.02]
    m.processing_time = Duration(sec=0, nanosec=250_000)
    return m


def _likelihoods():
    m = BehaviorLikelihoods()
    m.header.stamp = Time(sec=1, nanosec=2)
    m.behaviors = ["high_five", "handover"]
    m.log_likelihoods = [-10.5, -99.0]
    m.selected_behavior = "high_five"
    m.selected_index = 0
    m.window_frames = 10
    return m


CASES = [(AgentPosture, _posture), (InteractionResponse, _response),
         (BehaviorLikelihoods, _likelihoods)]


@pytest.mark.parametrize("msg_type,make", CASES, ids=[c[0].__name__ for c in CASES])
def test_message_round_trip_in_process(ros_context, msg_type, make):
    with driver_and_executor(ros_context, name="roundtrip") as (node, executor):
        got = []
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(msg_type, "/roundtrip", got.append, qos)
        pub = node.create_publisher(msg_type, "/roundtrip", qos)
        sent = make()

        def publish_and_check():
            if not got:
                pub.publish(sent)
            return bool(got)

        assert spin_until(executor, publish_and_check, timeout=5.0), "no message received"
        assert got[0] == sent


def test_load_model_service_round_trip(ros_context):
    import rclpy
    server = rclpy.create_node("load_model_server", context=ros_context)

    def handle(req, resp):
        resp.success = req.path.endswith(".npz")
        resp.message = f"loaded {req.path}"
        resp.behaviors = ["punch", "kick"]
        return resp

    server.create_service(LoadModel, "/load_model", handle)
    with driver_and_executor(ros_context, server, name="load_model_client") as (client_node, executor):
        client = client_node.create_client(LoadModel, "/load_model")
        assert spin_until(executor, lambda: client.service_is_ready(), timeout=5.0)
        future = client.call_async(LoadModel.Request(path="/tmp/model.npz"))
        assert spin_until(executor, future.done, timeout=5.0)
        resp = future.result()
    assert resp.success is True
    assert resp.message == "loaded /tmp/model.npz"
    assert list(resp.behaviors) == ["punch", "kick"]


PUBLISHER = textwrap.dedent("""
    import sys, time
    import rclpy
    from interaction_msgs.msg import InteractionResponse
    rclpy.init()
    node = rclpy.create_node("xproc_publisher")
    pub = node.create_publisher(InteractionResponse, "/xproc/response", 10)
    deadline = time.monotonic() + 20.0
    i = 0
    while time.monotonic() < deadline:
        m = InteractionResponse(algorithm="ppca_im", behavior="high_five",
                                joint_names=["a", "b"], positions=[float(i), 2.0])
        m.header.stamp.sec = i
        pub.publish(m)
        i += 1
        rclpy.spin_once(node, timeout_sec=0.05)
    rclpy.shutdown()
""")


def test_cross_process_over_dds(ros_context, installed_env):
    """A publisher in a child process; this process subscribes with a plain rclpy node."""
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER], env=installed_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        with driver_and_executor(ros_context, name="xproc_subscriber") as (node, executor):
            got = []
            node.create_subscription(InteractionResponse, "/xproc/response", got.append, 10)
            assert spin_until(executor, lambda: len(got) >= 3, timeout=15.0), (
                "no messages from the other process: " + (proc.stdout.read1().decode() if proc.poll() is not None else "still running"))
        m = got[-1]
        assert m.algorithm == "ppca_im" and m.behavior == "high_five"
        assert list(m.joint_names) == ["a", "b"]
        assert m.positions[0] == float(m.header.stamp.sec) and m.positions[1] == 2.0
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_teach_action_and_forget_service_round_trip(ros_context):
    """interaction_msgs' TeachBehavior action (goal, feedback, result) and ForgetBehavior
    service over DDS between two nodes."""
    import rclpy
    from rclpy.action import ActionClient, ActionServer
    from interaction_msgs.action import TeachBehavior
    from interaction_msgs.srv import ForgetBehavior
    server = rclpy.create_node("teach_server", context=ros_context)

    def execute(handle):
        handle.publish_feedback(TeachBehavior.Feedback(phase=TeachBehavior.Feedback.PHASE_TRAINING,
                                                       repetitions=5, lengths=[5.0] * 5, progress=0.5))
        handle.succeed()
        return TeachBehavior.Result(success=True, message=f"learned {handle.request.behavior}",
                                    repetitions=5, lengths=[5.0] * 5, model_path="/tmp/m.npz",
                                    behaviors=["rocket"])

    ActionServer(server, TeachBehavior, "/teach", execute)
    server.create_service(ForgetBehavior, "/forget", lambda req, resp: (
        setattr(resp, "success", False) or setattr(resp, "message", f"no {req.behavior}") or resp))
    feedback = []
    with driver_and_executor(ros_context, server, name="teach_client") as (client_node, executor):
        client = ActionClient(client_node, TeachBehavior, "/teach")
        assert client.wait_for_server(timeout_sec=5.0)
        goal = client.send_goal_async(TeachBehavior.Goal(behavior="rocket", replace=True,
                                                         min_repetitions=3),
                                      feedback_callback=lambda f: feedback.append(f.feedback))
        assert spin_until(executor, goal.done, 5.0) and goal.result().accepted
        result = goal.result().get_result_async()
        assert spin_until(executor, result.done, 5.0)
        forget = client_node.create_client(ForgetBehavior, "/forget")
        assert spin_until(executor, forget.service_is_ready, 5.0)
        answer = forget.call_async(ForgetBehavior.Request(behavior="wave"))
        assert spin_until(executor, answer.done, 5.0)
    r = result.result().result
    assert r.success and r.message == "learned rocket" and list(r.behaviors) == ["rocket"]
    assert feedback and feedback[0].phase == "training" and feedback[0].repetitions == 5
    assert not answer.result().success and answer.result().message == "no wave"
