"""End-to-end latency through the ROS graph, and the highest input rate sustained without drops.

    python -m studies.graph_latency --graph MODEL [--graph-rates HZ ...] [--sustained] [--json F]

(`ros2 run interaction_learning benchmark --markdown F.json` renders the layout table of
doc/speed.md from the JSON.)

The pipeline nodes run as separate processes (as `ros2 run` starts them). This process publishes
a recorded skeleton stream on /human/joint_states at a fixed rate, stamping every frame, and
subscribes to the pipeline's output; latency is the output's arrival time minus the publish
time of the frame it answers (matched by stamp), both on this machine's monotonic clock.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import json
import os
import sys
import time

import numpy as np

from interaction_bringup.processes import ProcessGroup
from interaction_ros.heap import freeze_startup_heap


def _frames(bag):
    from interaction_learning import skeleton as sk
    from interaction_learning.bagio import read_demonstration_bag
    d = read_demonstration_bag(bag)
    return sk.kinect_angle_names(2), d.opponent


def run_stream(node, executor, pub, names, frames, rate, seconds, base_s=1_700_000_000):
    """Publish ``frames`` (looped) at ``rate`` Hz for ``seconds``, stamps from ``base_s``;
    return the publish times by stamp (ns)."""
    from sensor_msgs.msg import JointState
    from interaction_ros.stamps import NS_PER_S, ns_to_stamp, seconds_to_ns
    sent = {}
    period = 1.0 / rate
    n = int(seconds * rate)
    base = NS_PER_S * int(base_s)
    t0 = time.monotonic() + 0.05
    msg = JointState(name=list(names))
    for k in range(n):
        due = t0 + k * period
        while True:
            now = time.monotonic()
            if now >= due:
                break
            executor.spin_once(timeout_sec=min(due - now, 0.005))
        stamp = base + seconds_to_ns(k / rate)
        msg.header.stamp = ns_to_stamp(stamp, type(msg.header.stamp))
        msg.position = frames[k % len(frames)].tolist()
        sent[stamp] = time.monotonic()
        pub.publish(msg)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    return sent


def measure(model, bag, output="response", rates=(30.0,), ingest_rate=None, seconds=5.0,
            sustain_rates=(30.0, 60.0, 120.0, 240.0, 480.0, 960.0), retarget=False):
    """Latency at ``rates`` with the model rate ``ingest_rate`` (default: the model file's), and
    the highest input rate (ingest at the input rate, so every frame is answered) with no frame
    lost."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from interaction_msgs.msg import InteractionResponse
    from interaction_ros.topics import HUMAN_JOINT_STATES, NAO_JOINT_COMMANDS, RESPONSE, qos
    from interaction_ros.stamps import stamp_to_ns
    from interaction_learning.model_io import read_metadata
    if ingest_rate is None:
        ingest_rate = float(read_metadata(model)["sample_rate"])

    names, frames = _frames(bag)
    results = {"latency": [], "sustained": []}
    rclpy.init()
    node = rclpy.create_node("graph_latency")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    freeze_startup_heap()     # the measuring process's own full GC sweeps would show as latency
    arrivals = {}

    def on_out(msg):
        arrivals[stamp_to_ns(msg.header.stamp)] = time.monotonic()
    if retarget:
        topic, mtype = NAO_JOINT_COMMANDS, JointState
    else:
        topic, mtype = RESPONSE, InteractionResponse
    node.create_subscription(mtype, topic, on_out, 1000)
    pub = node.create_publisher(JointState, HUMAN_JOINT_STATES, qos("sensor_data"))

    sessions = [0]

    def session(in_rate, model_rate, secs):
        sessions[0] += 1
        procs = ProcessGroup()
        procs.start("ingest", "interaction_learning", "skeleton_ingest", "--ros-args",
                    "-p", f"rate:={model_rate}", "-p", "max_gap:=5.0")
        procs.start("inference", "interaction_learning", "interaction_inference", "--ros-args",
                    "-p", f"model:={model}")
        if retarget:
            procs.start("retarget", "nao_retarget", "retarget")
        try:
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and (pub.get_subscription_count() == 0 or
                                                   node.count_publishers(topic) == 0):
                ex.spin_once(timeout_sec=0.05)
            # Warm up until the whole chain answers (all subscriptions matched), then measure
            # with later stamps; fresh stamps per session, so nothing earlier can match.
            base = 1_700_000_000 + 1000 * sessions[0]
            arrivals.clear()
            for k in range(20):
                run_stream(node, ex, pub, names, frames, in_rate, 0.5, base + k)
                if arrivals:
                    break
            arrivals.clear()
            sent = run_stream(node, ex, pub, names, frames, in_rate, secs, base + 100)
        finally:
            procs.stop_all(timeout=10)
            # Let the graph forget the stopped nodes before the next session starts.
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline and node.count_publishers(topic) > 0:
                ex.spin_once(timeout_sec=0.05)
        return sent, dict(arrivals)

    try:
        for r in rates:
            sent, got = session(r, ingest_rate, seconds)
            lat = np.array([got[s] - sent[s] for s in got if s in sent]) * 1e3
            expected = len(range(0, len(sent), int(round(r / ingest_rate)))) if r >= ingest_rate else len(sent)
            results["latency"].append({"input_hz": r, "model_hz": ingest_rate, "answered": int(lat.size),
                                       "expected": expected,
                                       "p50_ms": float(np.percentile(lat, 50)) if lat.size else None,
                                       "p99_ms": float(np.percentile(lat, 99)) if lat.size else None})
        for r in sustain_rates:
            for attempt in range(2):   # a second try, so one scheduling hiccup is not the verdict
                sent, got = session(r, r, 3.0)
                answered = sorted(s for s in got if s in sent)
                due = list(sent)
                lost = len(due) - len(answered)
                if lost == 0:
                    break
            lat = np.array([got[s] - sent[s] for s in answered]) * 1e3
            results["sustained"].append({"input_hz": r, "sent": len(due), "lost": lost,
                                         "attempts": attempt + 1,
                                         "p50_ms": float(np.percentile(lat, 50)) if lat.size else None,
                                         "p99_ms": float(np.percentile(lat, 99)) if lat.size else None})
            if lost > 0 or not answered:
                break
    finally:
        node.destroy_node()
        rclpy.shutdown()
    ok = [s["input_hz"] for s in results["sustained"] if s["lost"] == 0 and s["sent"] > 0]
    results["max_sustained_hz"] = max(ok) if ok else None
    return results


def print_results(res, label):
    print(f"\nEnd-to-end latency through the ROS graph ({label}), separate processes")
    print(f"{'input Hz':>9} {'model Hz':>9} {'answered':>9} {'expected':>9} {'p50 ms':>8} {'p99 ms':>8}")
    for r in res["latency"]:
        print(f"{r['input_hz']:9.0f} {r['model_hz']:9.0f} {r['answered']:9d} {r['expected']:9d} "
              f"{r['p50_ms'] or float('nan'):8.2f} {r['p99_ms'] or float('nan'):8.2f}")
    print(f"{'input Hz':>9} {'sent':>9} {'lost':>9} {'p50 ms':>8} {'p99 ms':>8}   (model at input rate)")
    for r in res["sustained"]:
        print(f"{r['input_hz']:9.0f} {r['sent']:9d} {r['lost']:9d} {r['p50_ms'] or float('nan'):8.2f} "
              f"{r['p99_ms'] or float('nan'):8.2f}")
    print(f"highest input rate sustained without drops: {res['max_sustained_hz']} Hz")



LAYOUTS = ("separate", "single", "single_all")


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (Linux /proc)."""
    import os
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure_layouts(model, bag, rates=(30.0, 120.0), model_rate=30.0, seconds=6.0,
                    layouts=LAYOUTS):
    """For each layout ("separate": skeleton_ingest, interaction_inference and retarget as three
    processes; "single": interaction_bringup's `composed_inference` (ingest + inference) and
    retarget in its own process; "single_all": `composed_nao`, all three in one process) and input
    rate: p50/p99
    latency skeleton -> response and skeleton -> NAO command, frames lost (outputs due on the
    model-rate grid that never came) and CPU ms per message of every process (from /proc)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from interaction_msgs.msg import InteractionResponse
    from interaction_ros.topics import HUMAN_JOINT_STATES, NAO_JOINT_COMMANDS, RESPONSE, qos
    from interaction_ros.stamps import stamp_to_ns

    names, frames = _frames(bag)
    rclpy.init()
    node = rclpy.create_node("graph_latency")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    freeze_startup_heap()     # the measuring process's own full GC sweeps would show as latency
    arrivals = {"response": {}, "command": {}}
    node.create_subscription(InteractionResponse, RESPONSE,
                             lambda m: arrivals["response"].__setitem__(stamp_to_ns(m.header.stamp),
                                                                        time.monotonic()), 1000)
    node.create_subscription(JointState, NAO_JOINT_COMMANDS,
                             lambda m: arrivals["command"].__setitem__(stamp_to_ns(m.header.stamp),
                                                                       time.monotonic()), 1000)
    pub = node.create_publisher(JointState, HUMAN_JOINT_STATES, qos("sensor_data"))
    rows = []
    session = 0
    try:
        for layout in layouts:
            for rate in rates:
                session += 1
                procs = ProcessGroup()
                ingest = ["-p", f"skeleton_ingest:rate:={model_rate}", "-p", "skeleton_ingest:max_gap:=5.0"]
                if layout.startswith("single"):
                    # single_all: composed_nao (ingest + inference + retarget)
                    procs.start("composed", "interaction_bringup",
                                "composed_nao" if layout == "single_all" else "composed_inference",
                                "--ros-args", "-p", f"model:={model}", *ingest)
                    if layout == "single":
                        procs.start("retarget", "nao_retarget", "retarget")
                else:
                    procs.start("skeleton_ingest", "interaction_learning", "skeleton_ingest",
                                "--ros-args", "-p", f"model:={model}", *ingest)
                    procs.start("interaction_inference", "interaction_learning",
                                "interaction_inference", "--ros-args", "-p", f"model:={model}")
                    procs.start("retarget", "nao_retarget", "retarget")
                try:
                    deadline = time.monotonic() + 40
                    while time.monotonic() < deadline and (
                            pub.get_subscription_count() == 0
                            or node.count_publishers(NAO_JOINT_COMMANDS) == 0):
                        ex.spin_once(timeout_sec=0.05)
                        procs.check()
                    base = 1_700_000_000 + 1000 * session
                    for k in range(40):          # warm up until the whole chain answers
                        for a in arrivals.values():
                            a.clear()
                        run_stream(node, ex, pub, names, frames, rate, 0.5, base + k)
                        if arrivals["command"]:
                            break
                    for a in arrivals.values():
                        a.clear()
                    cpu0 = {k: _cpu_seconds(p.popen.pid) for k, p in procs.procs.items()}
                    sent = run_stream(node, ex, pub, names, frames, rate, seconds, base + 100)
                    cpu1 = {k: _cpu_seconds(p.popen.pid) for k, p in procs.procs.items()}
                finally:
                    procs.stop_all(timeout=10)
                    deadline = time.monotonic() + 10
                    while time.monotonic() < deadline and node.count_publishers(RESPONSE) > 0:
                        ex.spin_once(timeout_sec=0.05)
                step = max(1, int(round(rate / model_rate)))
                due = sorted(sent)[::step]
                row = {"layout": layout, "input_hz": rate, "model_hz": model_rate, "sent": len(sent),
                       "due": len(due)}
                for key in ("response", "command"):
                    got = arrivals[key]
                    lat = np.array([got[s] - sent[s] for s in due if s in got]) * 1e3
                    row[f"lost_{key}"] = int(len(due) - lat.size)
                    row[f"p50_{key}_ms"] = float(np.percentile(lat, 50)) if lat.size else None
                    row[f"p99_{key}_ms"] = float(np.percentile(lat, 99)) if lat.size else None
                per = {"skeleton_ingest": len(sent), "interaction_inference": len(due),
                       "retarget": len(due), "composed": len(sent)}
                row["cpu_ms_per_msg"] = {k: round(1e3 * (cpu1[k] - cpu0[k]) / max(per[k], 1), 3)
                                         for k in cpu0}
                rows.append(row)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    return rows


def print_layouts(rows):
    print("\nEnd-to-end through the ROS graph: skeleton in -> interaction/response and -> "
          "nao/joint_commands (retarget), by layout")
    print(f"{'layout':>9} {'in Hz':>6} {'out Hz':>6} {'due':>5} {'lost':>5} {'resp p50':>9} {'p99':>7} "
          f"{'NAO p50':>8} {'p99':>7}  CPU ms per message (per input frame for ingest/composed)")
    f = lambda v: float("nan") if v is None else v  # noqa: E731
    for r in rows:
        cpu = ", ".join(f"{k} {v:.2f}" for k, v in r["cpu_ms_per_msg"].items())
        print(f"{r['layout']:>9} {r['input_hz']:6.0f} {r['model_hz']:6.0f} {r['due']:5d} "
              f"{max(r['lost_response'], r['lost_command']):5d} {f(r['p50_response_ms']):9.2f} "
              f"{f(r['p99_response_ms']):7.2f} {f(r['p50_command_ms']):8.2f} {f(r['p99_command_ms']):7.2f}  {cpu}")


def main(argv=None):
    from interaction_learning.cli.args import ArgumentParser, number, output_file
    from interaction_ros import blas_threads as bt
    ap = ArgumentParser(prog="graph_latency", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", metavar="FILE", type=output_file, help="also write the figures as JSON")
    ap.add_argument("--graph", metavar="MODEL",
                    help="also measure end-to-end latency through the ROS graph with this model file")
    ap.add_argument("--graph-bag", metavar="BAG", help="skeleton stream for --graph "
                    "(default: a held-out martial-arts bag of bags/)")
    ap.add_argument("--retarget", action="store_true",
                    help="with --sustained: include the retarget node (latency to /nao/joint_commands)")
    ap.add_argument("--graph-rates", type=float, nargs="+", default=[30.0, 120.0], metavar="HZ",
                    help="with --graph: skeleton input rates (default 30 120)")
    ap.add_argument("--graph-model-rate", type=float, default=30.0, metavar="HZ",
                    help="with --graph: ingest output (model) rate (default 30)")
    ap.add_argument("--graph-seconds", type=number(float, 1.0, 3600, what="--graph-seconds"), default=6.0, metavar="S",
                    help="with --graph: seconds of skeleton stream timed per layout and rate "
                         "(default 6: 180 commands at 30 Hz, so the p99 is the second worst; "
                         "longer gives a steadier p99)")
    ap.add_argument("--sustained", action="store_true",
                    help="with --graph: also search the highest input rate with no frame lost "
                         "(separate processes, model at the input rate)")
    args = ap.parse_args(argv)
    bag = args.graph_bag or os.path.join("bags", "martial_arts", "kick_left_low_03")
    if not args.graph:
        ap.error("--graph MODEL is required")
    if not os.path.isfile(args.graph):
        ap.error(f"--graph {args.graph}: no such model file")
    if not os.path.isdir(bag):
        ap.error(f"--graph-bag {bag}: no such bag folder (the default is relative to the "
                 f"workspace root: run from there or name one)")
    print(f"Measured with {bt.describe()}", flush=True)
    report = {"blas_threads": bt.measured()}
    rows = measure_layouts(args.graph, bag, rates=tuple(args.graph_rates),
                           model_rate=args.graph_model_rate, seconds=args.graph_seconds)
    print_layouts(rows)
    report["graph_layouts"] = rows
    if args.sustained:
        res = measure(args.graph, bag, retarget=args.retarget)
        print_results(res, "to /nao/joint_commands" if args.retarget else "to /interaction/response")
        report["graph"] = res
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
