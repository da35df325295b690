"""Helpers for the node tests: bag frames as JointState messages, child processes."""
import os
import signal
import subprocess
import sys
import time

import numpy as np

from conftest import INSTALL

LIB = INSTALL / "interaction_learning" / "lib" / "interaction_learning"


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


class Proc:
    """A child process running an installed executable, killed at exit."""

    def __init__(self, exe, *args, env=None):
        self.log = open(os.devnull, "w")
        self.p = subprocess.Popen([str(LIB / exe), *map(str, args)], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  start_new_session=True)

    def stop(self, timeout=10.0):
        if self.p.poll() is None:
            os.killpg(self.p.pid, signal.SIGINT)
            try:
                self.p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait()
        return self.p.stdout.read()
