"""Helpers for the node tests: bag frames as JointState messages, child processes."""
from interaction_bringup.processes import CAPTURE, Process


def bag_messages(bag, topic="/human/joint_states"):
    """[(log time ns, sensor_msgs JointState)] of one topic of a bag, deserialized by rclpy."""
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import JointState
    out = []
    with Reader(bag) as r:
        conns = [c for c in r.connections if c.topic == topic]
        for _, t, raw in r.messages(connections=conns):
            out.append((t, deserialize_message(bytes(raw), JointState)))
    return out


class Proc(Process):
    """A child process running an installed interaction_learning executable, its output
    captured (returned by ``stop()``)."""

    def __init__(self, exe, *args, env=None):
        super().__init__("interaction_learning", exe, *args, env=env, log=CAPTURE)



def started_with(cmd, disposition="SIG_IGN", signals=("SIGINT", "SIGTERM")):
    """``cmd`` started with ``signals`` set to ``disposition`` ("SIG_IGN": as a background job of
    a script or nohup starts it; "SIG_DFL": the defaults, whatever this process inherited). A
    tiny Python exec's into ``cmd`` (dispositions other than handlers survive exec; no
    preexec_fn, which is not safe in a process with DDS threads). A process that passes a stop
    test started with SIG_IGN installs its own handlers."""
    import sys
    code = ("import os, signal, sys\n"
            f"for s in {list(signals)!r}: signal.signal(getattr(signal, s), signal.{disposition})\n"
            "os.execvp(sys.argv[1], sys.argv[1:])")
    return [sys.executable, "-c", code, *map(str, cmd)]
