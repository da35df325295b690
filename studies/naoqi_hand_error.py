#!/usr/bin/env python3
"""The main job's hand error through both robot interfaces: JointState (nao_sim's own) and
naoqi_driver2's (retarget and nao_sim with interface:=naoqi: JointAnglesWithSpeed with
setAngles semantics, the robot's joint_states read back).

For each interface: the pipeline's nodes as separate processes (interaction_bringup.process_graph,
as the main job starts them; the free-standing NAO on the floor), replays of held-out trials
at real speed, a recording of the responses, the robot's joint states and odometry, and the
main job's measure of it (studies.balance_report.recorded_balance: median world-frame
distance of the hands to their targets, per trial). Prints both and their ratio; the issue's
target is naoqi within 10 % of JointState.

Needs naoqi_bridge_msgs (source the standard tools' setup.bash: ../shared/ros2_tools/install.sh).

usage: python -m studies.naoqi_hand_error [--model FILE] [--out DIR] [--trial REL ...]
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

from interaction_learning import analysis
from interaction_ros.topics import NAOQI_JOINT_ANGLES, NAOQI_JOINT_STATES, NAO_JOINT_STATES, NAO_ODOM, RESPONSE, bag_topic
from interaction_learning.cli.train import train_from_bags
from interaction_bringup.process_graph import ProcessGraph, replay
from studies import balance_report as br

from studies.paths import BAGS, ROOT  # noqa: E402
# The main job's quick set: trained on high fives, handovers and low left kicks, trial 03 held out.
TRAIN = ["high_five", "handover"] + [f"martial_arts/kick_left_low_{k:02d}" for k in range(3)]
TRIALS = ["high_five/high_five_03", "handover/handover_03", "martial_arts/kick_left_low_03"]


class AnglesChecker:
    """Every /joint_angles message of the run, checked: NAO names, URDF limits (after float32),
    0 < speed <= velocity_scale, absolute. Spins its own rclpy context in a thread."""

    def __init__(self, velocity_scale=0.5):
        import threading
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from nao_retarget import naoqi as nq
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("joint_angles_checker", context=self.ctx)
        self.n, self.bad, self.scale = 0, [], velocity_scale
        self.node.create_subscription(nq.joint_angles_type(), bag_topic(NAOQI_JOINT_ANGLES), self.check, 1000)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def check(self, m):
        import numpy as np
        from nao_retarget import nao_model as nm
        self.n += 1
        names = list(m.joint_names)
        lo, hi, _ = nm.limits(names) if set(names) <= set(nm.JOINT_NAMES) else (None, None, None)
        a = np.array(m.joint_angles, dtype=np.float64)
        ok = (lo is not None and len(names) == len(a) == len(set(names)) and np.all(a >= lo)
              and np.all(a <= hi) and 0 < m.speed <= self.scale + 1e-6 and m.relative == 0)
        if not ok:
            self.bad.append((names, a.tolist(), m.speed, m.relative))

    def close(self):
        import rclpy
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def run(interface, model, trials, out):
    """{trial: recorded_balance summary} of one pass through the pipeline on ``interface``."""
    rec = os.path.join(out, f"bag_{interface}")
    shutil.rmtree(rec, ignore_errors=True)
    states = NAOQI_JOINT_STATES if interface == "naoqi" else NAO_JOINT_STATES
    segments = []
    checker = AnglesChecker() if interface == "naoqi" else None
    with ProcessGraph(os.path.join(out, f"logs_{interface}")) as g:
        g.start_nodes(model, floating=True, interface=interface)
        g.start_recorder(rec, (RESPONSE, states, NAO_ODOM))
        for rel in trials:
            print(f"  {interface}: replaying {rel}", flush=True)
            segments.append((rel, rel, *replay(os.path.join(BAGS, rel))))
            time.sleep(1.0)
            g.check()
        g.stop("record")
    if checker is not None:
        checker.close()
        print(f"  naoqi: {checker.n} /joint_angles messages, {len(checker.bad)} invalid"
              + (f" (first: {checker.bad[0]})" if checker.bad else " (names, limits, 0 < speed <= 0.5, "
                 "absolute)"), flush=True)
    data = analysis.read_topics(rec)
    if interface == "naoqi":         # the robot's joint_states: where the main job reads them
        data[bag_topic(NAO_JOINT_STATES)] = data.pop(bag_topic(NAOQI_JOINT_STATES), [])
    return br.recorded_balance(data, segments)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", help="model file (default: PM-IM trained on the main job's quick set)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "naoqi_hand_error"), help="output folder")
    ap.add_argument("--trial", action="append", help=f"bag under bags/ to replay (default: {TRIALS})")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    model = args.model
    if model is None:
        model = os.path.join(args.out, "pm_im.npz")
        print(f"training PM-IM (12 states) on {TRAIN} -> {model}", flush=True)
        train_from_bags([os.path.join(BAGS, b) for b in TRAIN], model, "pm_im", {"n_states": 12},
                        command="naoqi_hand_error")
    trials = args.trial or TRIALS
    res = {i: run(i, model, trials, args.out) for i in ("sim", "naoqi")}
    print(f"\n{'trial':34s} {'JointState cm':>14s} {'naoqi cm':>9s} {'ratio':>6s}   (median hand error; "
          "fell?)")
    ratios = []
    for t in trials:
        a, b = res["sim"][t], res["naoqi"][t]
        ha, hb = a.get("hand_error_cm"), b.get("hand_error_cm")
        r = hb / ha if ha and hb is not None else float("nan")
        ratios.append(r)
        print(f"{t:34s} {ha!s:>14s} {hb!s:>9s} {r:6.2f}   {a.get('fell')} / {b.get('fell')}")
    hs = [res["sim"][t]["hand_error_cm"] for t in trials]
    hn = [res["naoqi"][t]["hand_error_cm"] for t in trials]
    mean_s, mean_n = sum(hs) / len(hs), sum(hn) / len(hn)
    print(f"{'mean':34s} {mean_s:14.2f} {mean_n:9.2f} {mean_n / mean_s:6.2f}   target: naoqi within 10 % "
          f"of JointState ({'met' if mean_n <= 1.1 * mean_s else 'NOT met'})")
    with open(os.path.join(args.out, "hand_error.json"), "w") as f:
        json.dump(res, f, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
