"""The node graph as separate processes (as `ros2 run` starts them): skeleton_ingest ->
interaction_inference -> retarget -> nao_sim, a recorder, and bag replays into it. Used by the
main job; plain Python over :mod:`interaction_bringup.processes` (rclpy only to wait for the
graph)."""
from __future__ import annotations

import os
import time

from interaction_ros.topics import (BEHAVIORS, HUMAN_JOINT_STATES, NAOQI_JOINT_ANGLES, NAOQI_JOINT_STATES,
                                   NAO_JOINT_COMMANDS, NAO_JOINT_STATES, NAO_ODOM, OBSERVED,
                                   PIPELINE_TOPICS, RESPONSE, TF, TF_STATIC, VISUALISATION_TOPICS,
                                   bag_topic)

from .processes import CAPTURE, Process, ProcessGroup

__all__ = ["ProcessGraph", "wait_for_graph", "replay"]


def _graph_counts(topics, timeout: float, condition):
    """Poll (publisher counts, subscriber counts) of ``topics`` until ``condition(pubs, subs)``
    holds (True) or ``timeout`` s pass (False)."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("process_graph_probe", context=ctx)
    try:
        end = time.monotonic() + timeout
        while True:
            names = [bag_topic(t) for t in topics]
            pubs = [node.count_publishers(t) for t in names]
            subs = [node.count_subscribers(t) for t in names]
            if condition(pubs, subs):
                return True, subs
            if time.monotonic() > end:
                return False, subs
            time.sleep(0.1)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def wait_for_graph(publishers, subscribers, timeout: float = 60.0) -> bool:
    """True once every topic in ``publishers`` has a publisher and every one in ``subscribers``
    a subscriber (names resolved in the root namespace), False after ``timeout`` s."""
    topics = list(publishers) + list(subscribers)
    n = len(publishers)
    ok, _ = _graph_counts(topics, timeout, lambda p, s: all(x > 0 for x in p[:n]) and all(x > 0 for x in s[n:]))
    return ok


def replay(bag, topics=(HUMAN_JOINT_STATES,), delay: float = 1.0, timeout: float = 120.0):
    """Play ``topics`` of a bag at real speed through bag_replay (waits for subscribers);
    returns (wall start, wall end) in time.time() seconds; RuntimeError with its output if it
    fails.

    ``delay``: after bag_replay's writer has matched a subscriber. That match is one-sided: the
    subscriber's reader matches the new writer on its own discovery, and a volatile reader that
    matches after the first sample never gets it (the main job once counted 49 of a trial's 50
    frames, the first one missing, with 0.3 s). 1 s covers two of the discovery profile's 0.5 s
    announcement periods, so one lost announcement on a loaded machine is repeated in time."""
    t0 = time.time()
    # Reliable, like the job's ingest subscription: the bags offer sensor-data QoS (best effort),
    # and the job measures the models, so no frame may be dropped on a busy machine.
    p = Process("interaction_learning", "bag_replay", bag, "--topics", *[bag_topic(t) for t in topics],
                "--wait-for-subscribers", "20", "--delay", str(delay), "--reliability", "reliable",
                "--quiet", log=CAPTURE)
    try:
        p.popen.wait(timeout=timeout)
    finally:
        output = p.stop()
    if p.returncode != 0:
        raise RuntimeError(f"bag_replay {bag} failed ({p.returncode}): {output}")
    return t0, time.time()


def visualisation_topics():
    """What Foxglove / RViz need to show the partner and the robot: the URDF, the skeleton
    markers and, where tf2_msgs exists (nao_sim publishes tf only then), tf and tf_static."""
    try:
        import tf2_msgs.msg  # noqa: F401
        return (*VISUALISATION_TOPICS, TF, TF_STATIC)
    except ImportError:
        return VISUALISATION_TOPICS


class ProcessGraph(ProcessGroup):
    """The node graph's processes; logs in ``out/logs``."""

    def __init__(self, logdir: str):
        os.makedirs(logdir, exist_ok=True)
        super().__init__(logdir)

    def start_nodes(self, model: str, snapshot_dir: str | None = None, retarget_timeout: float = 0.5,
                    floating: bool = False, inference_params=(), delay_monitor: bool = False,
                    interface: str = "sim", retarget_params=()):
        """skeleton_ingest (rate and joint set from the model), interaction_inference (plus
        ``inference_params``, e.g. ["lookahead:=0.18"]), retarget (plus ``retarget_params``), nao_sim (standing free on the
        floor if ``floating``, else a fixed torso), and delay_monitor if asked; waits until the
        graph is connected. ``interface="naoqi"``: retarget and nao_sim speak
        naoqi_driver2's interface (joint_angles / joint_states; needs naoqi_bridge_msgs)."""
        self.start("ingest", "interaction_learning", "skeleton_ingest", "--ros-args",
                   "-p", "input_qos:=reliable", "-p", f"model:={model}")
        self.start("inference", "interaction_learning", "interaction_inference", "--ros-args",
                   "-p", f"model:={model}", *[a for p in inference_params for a in ("-p", p)])
        if delay_monitor:
            self.start("delay", "interaction_learning", "delay_monitor")
        self.start("retarget", "nao_retarget", "retarget", "--ros-args", "-p", f"timeout:={retarget_timeout}",
                   "-p", f"interface:={interface}", *[a for p in retarget_params for a in ("-p", p)])
        sim = ["--ros-args", "-p", f"floating:={str(bool(floating)).lower()}", "-p", f"interface:={interface}"]
        if snapshot_dir:
            sim += ["-p", f"snapshot_dir:={snapshot_dir}"]
        self.start("sim", "nao_sim_bridge", "nao_sim", *sim)
        self.start("markers", "interaction_learning", "interaction_markers")
        naoqi = interface == "naoqi"
        commands = NAOQI_JOINT_ANGLES if naoqi else NAO_JOINT_COMMANDS
        published = (OBSERVED, RESPONSE, BEHAVIORS, commands,
                     NAOQI_JOINT_STATES if naoqi else NAO_JOINT_STATES) + ((NAO_ODOM,) if floating else ())
        if not wait_for_graph(published, (HUMAN_JOINT_STATES, OBSERVED, RESPONSE, commands)):
            self.check()
            raise RuntimeError("the node processes did not come up within 60 s")
        if not wait_for_graph(visualisation_topics(), ()):
            self.check()
            raise RuntimeError("the visualisation topics did not come up within 60 s")

    def start_recorder(self, out: str, topics=PIPELINE_TOPICS, timeout: float = 30.0):
        """bag_record of ``topics`` into ``out``; returns once it subscribes to every one of
        them (under load discovery takes seconds: frames before that would be lost)."""
        _, before = _graph_counts(topics, 0.0, lambda p, s: True)
        self.start("record", "interaction_learning", "bag_record", *[bag_topic(t) for t in topics],
                   "--out", out)
        ok, _ = _graph_counts(topics, timeout, lambda p, s: all(a > b for a, b in zip(s, before)))
        time.sleep(1.0)         # the publishers match the new subscriptions
        self.check()
        if not ok:
            raise RuntimeError(f"bag_record did not subscribe to {list(topics)} within {timeout:g} s")
