#!/usr/bin/env python3
"""The contact model at the simulated NAO through the whole ROS graph.

`ros2 launch interaction_bringup pipeline.launch.py sim:=true input_type:=skeleton3d
contact_radius:=R contact_source:=model partner_to_robot:="1.0 0.2 0.6 0 0 1 0"` starts
skeleton_ingest (the partner-relative channels from partner_to_robot), interaction_inference (a
model trained with `train --contact-adapt`, publishing interaction/contact), retarget (its hand
target pulled to the partner's hand by that p(contact), balance IK, safety filter) and nao_sim
(the free-standing MuJoCo NAO) under one namespace. This script is the partner's sensor: a
`meet` partner (interaction_learning.synthetic.contact_pairs, the right hands meet half-way),
scaled to face the 58 cm NAO and seen from a sensor 1 m ahead of it
(studies.contact_replay.meet_scene), published as interaction_msgs/Skeleton3D on
<ns>/human/skeleton at the model's rate: standing at rest until the graph answers and the robot
stands, then the recording (3 s). It records nao/joint_states, nao/odom and
interaction/contact and measures them (studies.contact_graph.measure): the NAO's hand
(the simulator's measured state, the same MuJoCo model) against its contact target and the
partner's hand on the contact frames, the fall flag and support margin.

--data kth: the KTH handover's giver (a real recording, the taker is the robot's part; contact:
the right hands within 45 cm, the closest the markers come) instead, 6.7 s.
Without --model it trains one first (`train --features positions --algorithm ppca_im --tau 3
--latent-dims 2 --contact-adapt --contact-threshold 0.05` on the 8 `meet` recordings the contact
tests use, or 0.45 on the KTH recording, written as bags into --out). Writes --out/contact_sim.json and contact_sim.png.
Needs the ros2 command line and launch (source $ROS2_TOOLS_SETUP; ../shared/ros2_tools).

usage: python -m studies.contact_sim [--data meet|kth] [--model NPZ] [--out DIR] [--namespace NS]
                             [--distance M] [--shared DIR]
  (run inside the workspace environment: source scripts/env.sh && source $ROS2_TOOLS_SETUP)
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import json
import os
import shutil
import sys
import time

import numpy as np

from interaction_ros.topics import CONTACT_PHASE, HUMAN_SKELETON, NAO_JOINT_STATES, NAO_ODOM, RESPONSE, qos
from interaction_ros.stamps import ns_to_stamp, seconds_to_ns, stamp_to_ns
from interaction_learning.cli.args import number
from interaction_bringup.processes import Process

SENSOR = (1.0, 0.2, 0.6, 0.0, 0.0, 1.0, 0.0)      # a sensor 1 m ahead of NAO's torso, facing it
TRAIN_DISTANCES = (0.75, 0.9, 1.05, 1.2, 0.82, 0.97, 1.12, 1.27)   # test_contact_live's
RATE = 10.0
from studies.paths import SHARED  # noqa: E402


def say(*a):
    print("[contact_sim]", *a, flush=True)


# the contact model's radius per data set (human scale): the meet hands touch; the KTH hand
# markers never come closer than 41 cm (the baton is between them), doc/contact.md
RADII = {"meet": 0.05, "kth": 0.45}


def train_model(folder, data="meet", shared=None):
    """The data set's bags (``meet``: the 8 recordings the contact tests use; ``kth``: the KTH
    handover) and a ppca_im contact model trained on them by ``train``."""
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.cli import train
    from interaction_learning.importers import PairRecording
    from interaction_learning.synthetic import CONTACT_JOINTS, contact_pairs
    from studies.contact_replay import kth_recording
    bags = os.path.join(folder, f"{data}_bags")
    shutil.rmtree(bags, ignore_errors=True)
    if data == "kth":
        write_trial_bag(os.path.join(bags, "kth0"), kth_recording(shared, RATE))
    else:
        for k, (A, B) in enumerate(contact_pairs(TRAIN_DISTANCES, seed=0)):
            write_trial_bag(os.path.join(bags, f"m{k}"), PairRecording(
                B, A, CONTACT_JOINTS, CONTACT_JOINTS, "meet", f"m{k}", (0, len(A)),
                np.arange(len(A)) / RATE, RATE, shared_frame=True))
    model = os.path.join(folder, f"{data}_contact.npz")
    if train.main([bags, "--features", "positions", "--algorithm", "ppca_im", "--tau", "3",
                   "--latent-dims", "2", "--contact-adapt", "--contact-threshold", str(RADII[data]),
                   "--quiet", "--out", model]) != 0:
        raise RuntimeError("train --contact-adapt failed")
    return model


def launch_command(model, namespace, override_radius_m, sensor=SENSOR, lookahead_s=0.0):
    return ["ros2", "launch", "interaction_bringup", "pipeline.launch.py", f"model:={model}",
            f"namespace:={namespace}", "sim:=true", "floating:=true", "markers:=false",
            "delay_monitor:=false", "input_type:=skeleton3d", f"contact_radius:={override_radius_m}",
            "contact_source:=model", "partner_to_robot:=" + " ".join(f"{v:g}" for v in sensor),
            f"lookahead:={lookahead_s:g}"]


class Partner:
    """The partner's sensor and the recorder: an rclpy node in its own context under the
    pipeline's namespace."""

    def __init__(self, namespace):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState
        from interaction_msgs.msg import ContactPhase, InteractionResponse, Skeleton3D
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("contact_sim_partner", namespace=namespace, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.Skeleton3D = Skeleton3D
        self.pub = self.node.create_publisher(Skeleton3D, HUMAN_SKELETON, qos("sensor_data"))
        self.states, self.odoms, self.phases, self.responses = [], [], [], []
        sub = self.node.create_subscription
        sub(JointState, NAO_JOINT_STATES, self.states.append, qos("reliable", 1000))
        sub(Odometry, NAO_ODOM, self.odoms.append, qos("reliable", 1000))
        sub(ContactPhase, CONTACT_PHASE, self.phases.append, qos("reliable", 100))
        sub(InteractionResponse, RESPONSE, lambda m: self.responses.append((time.time(), m)),
            qos("reliable", 100))

    def spin_until(self, predicate, timeout, step=0.01):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.ex.spin_once(timeout_sec=step)
        return predicate()

    def publish(self, joints, frame, stamp_ns):
        from geometry_msgs.msg import Point
        m = self.Skeleton3D(joint_names=list(joints), confidences=[1.0] * len(joints),
                            positions=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in frame])
        m.header.stamp = ns_to_stamp(stamp_ns, type(m.header.stamp))
        m.header.frame_id = "camera"
        self.pub.publish(m)

    def stream(self, joints, frames, rate):
        """``frames`` at ``rate`` on one schedule over every call, stamped as a sensor with a
        steady clock stamps them (first frame's wall time + k periods) and published at that
        wall-clock time; returns their stamps (s)."""
        period = seconds_to_ns(1.0 / rate)
        if getattr(self, "_next_ns", None) is None:
            self._next_ns = time.time_ns()
        times = []
        for frame in frames:
            due = self._next_ns
            self.spin_until(lambda: time.time_ns() >= due, 1.0, 0.002)
            self.publish(joints, frame, due)
            times.append(due * 1e-9)
            self._next_ns = due + period
        return np.array(times)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def run(model, out, namespace="/contact_sim", data="meet", shared=None, distance=1.0, seed=9,
        override_radius_m=0.05, settle=1.5, startup=120.0, render=True, lookahead_s=0.0):
    """Launch the graph, stream the partner, measure; returns the measure's dict."""
    from studies.contact_graph import measure
    from studies.contact_replay import kth_scene, meet_scene
    scene = kth_scene(model, shared, RATE, SENSOR) if data == "kth" else \
        meet_scene(model, distance, seed, SENSOR)
    joints, frames = scene["joints"], scene["partner_sensor"]
    log_path = os.path.join(out, "launch.log")
    cmd = launch_command(model, namespace, override_radius_m, lookahead_s=lookahead_s)
    say("starting", " ".join(cmd))
    launch = Process(None, "ros2 launch", argv=cmd, log=log_path)
    partner = Partner(namespace)
    try:
        t_start = time.monotonic()
        # Discovery: both readers of the skeleton (skeleton_ingest, retarget) matched and the
        # simulator publishing. Then the partner stands at rest (frame 0) until the graph
        # answers and the robot has stood for `settle` s: no frame of the recording is lost to
        # a reader that has not matched yet.
        if not partner.spin_until(lambda: partner.pub.get_subscription_count() >= 2
                                  and len(partner.states) > 0, startup, 0.05):
            raise RuntimeError(f"the graph did not come up in {startup:.0f} s (see {log_path})")
        t_up = time.monotonic()
        while len(partner.responses) < 3:
            partner.stream(joints, frames[:1], RATE)
            if time.monotonic() > t_up + startup:
                raise RuntimeError(f"no interaction/response to the partner (see {log_path})")
        partner.stream(joints, np.repeat(frames[:1], int(settle * RATE), axis=0), RATE)
        say(f"graph up in {time.monotonic() - t_start:.1f} s; streaming {len(frames)} frames")
        times = partner.stream(joints, frames, RATE)
        partner.stream(joints, frames[-1:].repeat(5, axis=0), RATE)       # the last period
        partner.spin_until(lambda: False, 0.3)
        states, odoms, phases = list(partner.states), list(partner.odoms), list(partner.phases)
        responses = list(partner.responses)
    finally:
        partner.close()
        launch.stop(timeout=30)       # Ctrl-C: ros2 launch stops the nodes
    with open(log_path) as f:
        text = f.read()
    if "Traceback" in text:
        raise RuntimeError(f"a node failed (see {log_path}):\n{text[-3000:]}")
    res = measure(scene, times, states, odoms, phases, rate=RATE, render=render)
    # the graph's answer time: frame published -> its response received here
    lags = []
    for t_rx, m in responses:      # stamped with the observation's (model-rate grid) time
        s = stamp_to_ns(m.header.stamp) * 1e-9
        k = int(np.argmin(np.abs(times - s)))
        if abs(times[k] - s) <= 0.5 / RATE:
            lags.append(t_rx - times[k])
    res["response_lag_ms"] = float(np.median(lags) * 1e3) if lags else None
    res["responses"] = len(lags)
    res["launch_returncode"] = launch.returncode
    return res


def figure(res, data, path):
    """The side view at contact and the hand distances over time (contact_replay.plot)."""
    from studies.contact_replay import plot
    res.update(label=f"partner ({'KTH giver' if data == 'kth' else 'meet'}, scaled to NAO)",
               title="through the ROS graph: skeleton_ingest -> interaction_inference -> "
                     "retarget (contact_source model) -> nao_sim")
    return plot(res, path)


def describe(res):
    """One line of :func:`run`'s figures."""
    return (f"{res['frames']} contact frames: NAO hand within 3 cm of its contact target on "
            f"{100 * res['within_3cm']:.0f} % (median {res['median_to_target_cm']:.1f} cm, max "
            f"{res['max_to_target_cm']:.1f}); to the partner's hand median "
            f"{res['median_to_partner_cm']:.1f} cm (within the scaled radius "
            f"{100 * res['radius_robot']:.1f} cm on {100 * res['within_radius']:.0f} %, reachable "
            f"{100 * res['reachable']:.0f} %); p(contact) {res['mean_weight_contact']:.2f} on them; "
            f"fell {res['fell']}, min support margin {res['balance']['min_support_margin_cm']} cm; "
            f"{res['responses']} responses, median {res['response_lag_ms']:.0f} ms after their frame")


SUMMARY_KEYS = ("frames", "within_3cm", "median_to_target_cm", "max_to_target_cm",
                "median_to_partner_cm", "within_radius", "reachable", "radius_robot",
                "mean_weight_contact", "max_weight_rest", "fell", "min_torso_height_m",
                "response_lag_ms", "responses", "states", "launch_returncode")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", choices=("meet", "kth"), default="meet",
                    help="the partner: meet (synthetic, the hands touch) or kth (the KTH "
                         "handover's giver, a real recording; needs --shared) (default meet)")
    ap.add_argument("--shared", default=SHARED,
                    help="the project's shared data (default ../shared)")
    ap.add_argument("--model", help="a contact model (train --contact-adapt) on the --data joints "
                    "(default: train one into --out)")
    ap.add_argument("--out", default="contact_sim", help="output folder (default contact_sim/)")
    ap.add_argument("--namespace", default="/contact_sim", help="the graph's namespace")
    ap.add_argument("--distance", type=number(float, 0.5, 1.5, what="--distance"), default=1.0,
                    metavar="M", help="the partner's distance at human scale, m (default 1.0)")
    ap.add_argument("--contact-radius", type=number(float, 0.001, 1.0, what="--contact-radius"),
                    default=0.05, metavar="M",
                    help="retarget's contact_radius: its contact override radius, m (default 0.05)")
    ap.add_argument("--lookahead", type=number(float, 0.0, 1.0, what="--lookahead"), default=0.0,
                    metavar="S", help="interaction_inference's lookahead, s (default 0): the "
                    "response and the contact model's partner that far ahead")
    ap.add_argument("--no-plot", action="store_true", help="no figure")
    args = ap.parse_args(argv)
    if shutil.which("ros2") is None:
        ap.error("the ros2 command line is not on PATH: source $ROS2_TOOLS_SETUP "
                 "(../shared/ros2_tools/install.sh builds it)")
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    if args.data == "kth" and not os.path.isdir(os.path.join(args.shared, "mocap", "kth_handover")):
        ap.error(f"--data kth: no KTH handover under {args.shared}/mocap/kth_handover (--shared)")
    model = os.path.abspath(args.model) if args.model else train_model(out, args.data, args.shared)
    res = run(model, out, args.namespace, args.data, args.shared, args.distance,
              override_radius_m=args.contact_radius, render=not args.no_plot,
              lookahead_s=args.lookahead)
    summary = {k: res[k] for k in SUMMARY_KEYS}
    summary.update(model=model, min_support_margin_cm=res["balance"]["min_support_margin_cm"],
                   wall_time_s=round(time.perf_counter() - t0, 1),
                   to_target_cm=np.round(100 * res["to_target"], 2).tolist(),
                   to_partner_cm=np.round(100 * res["to_partner"], 2).tolist(),
                   contact=res["contact"].astype(int).tolist(),
                   weight=[None if not np.isfinite(w) else round(float(w), 3) for w in res["weight"]])
    if not args.no_plot:
        summary["figure"] = figure(res, args.data, os.path.join(out, "contact_sim.png"))
    with open(os.path.join(out, "contact_sim.json"), "w") as f:
        json.dump(summary, f, indent=1)
    say(describe(res) + f"; {summary['wall_time_s']} s")
    say("wrote", os.path.join(out, "contact_sim.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
