"""Simulator figures: real-time factor of the NAO model and command-to-state latency through
the nao_sim node (run as a separate process, as `ros2 run` starts it).

    python -m studies.sim_benchmark [--seconds S]

Real-time factor: simulated seconds per wall second of mj_step at the model's timestep, one core.
Latency: a step command is published; reported are the time to the first /nao/joint_states
message in which the commanded joint has started to move (transport + physics tick + publish
period), and the time until it has moved 90 % of the way (the actuator's response).
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import sys
import time


def main(argv=None):
    from interaction_learning.cli.args import ArgumentParser, number
    ap = ArgumentParser(prog="sim_benchmark", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=number(float, 0, 3600, low_open=True, what="--seconds"), default=10.0, help="simulated seconds for the RTF")
    ap.add_argument("--trials", type=number(int, 1, 10000, what="--trials"), default=10, help="step commands for the latency")
    args = ap.parse_args(argv)
    import numpy as np
    from nao_sim_bridge.sim import NaoSim
    for floating in (True, False):
        s = NaoSim(floating=floating)
        n = int(args.seconds / s.model.opt.timestep)
        t0 = time.perf_counter()
        s.step(n)
        dt = time.perf_counter() - t0
        print(f"{'floating base' if floating else 'fixed torso  '}: timestep {s.model.opt.timestep * 1e3:.1f} ms, "
              f"{n / dt:,.0f} steps/s, real-time factor {args.seconds / dt:.1f}, stable {s.stable()}")
        s.close()

    import rclpy
    from sensor_msgs.msg import JointState
    from interaction_ros.topics import NAO_JOINT_COMMANDS, NAO_JOINT_STATES
    from nao_retarget import nao_model as nm
    from interaction_bringup.processes import Process
    proc = Process("nao_sim_bridge", "nao_sim", "--ros-args", "-p", "floating:=false",
                   "-p", "publish_rate:=100.0")
    rclpy.init()
    node = rclpy.create_node("sim_benchmark")
    states = []
    node.create_subscription(JointState, NAO_JOINT_STATES,
                             lambda m: states.append((time.monotonic(), dict(zip(m.name, m.position)))), 100)
    pub = node.create_publisher(JointState, NAO_JOINT_COMMANDS, 10)
    try:
        end = time.monotonic() + 30
        while time.monotonic() < end and (pub.get_subscription_count() == 0 or not states):
            rclpy.spin_once(node, timeout_sec=0.05)
        first, settle = [], []
        base = dict(nm.REST_POSTURE)
        for k in range(args.trials):
            target = 0.6 if k % 2 == 0 else -0.6
            cmd = dict(base, HeadYaw=target)
            start_q = states[-1][1]["HeadYaw"]
            states.clear()
            t_pub = time.monotonic()
            pub.publish(JointState(name=list(cmd), position=list(cmd.values())))
            t_first = t_settle = None
            while time.monotonic() < t_pub + 3.0 and t_settle is None:
                rclpy.spin_once(node, timeout_sec=0.002)
                if states and t_first is None and abs(states[-1][1]["HeadYaw"] - start_q) > 0.005:
                    t_first = states[-1][0]
                if states and abs(states[-1][1]["HeadYaw"] - start_q) >= 0.9 * abs(target - start_q):
                    t_settle = states[-1][0]
            if t_first:
                first.append((t_first - t_pub) * 1e3)
            if t_settle:
                settle.append((t_settle - t_pub) * 1e3)
            time.sleep(0.3)
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f"command -> first joint state showing the motion (> 0.005 rad; 100 Hz publishing): "
              f"median {np.median(first):.1f} ms, max {np.max(first):.1f} ms")
        print(f"command -> HeadYaw 90 % of a 1.2 rad step: median {np.median(settle):.0f} ms "
              f"({len(settle)}/{args.trials} reached)")
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.stop(timeout=10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
