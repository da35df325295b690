"""bag_record: record live topics into a rosbag2 MCAP bag (like `ros2 bag record`).

usage: ros2 run interaction_learning bag_record TOPIC [TOPIC ...] --out BAG_DIR
       [--duration S] [--discovery-timeout S] [--qos reliable|sensor_data]

Subscribes to each topic with its advertised type (found on the graph) and stores the serialized
messages untouched with receive timestamps. Crash-safe: metadata.yaml is written at the start,
and every --flush-period seconds (1) the data so far goes to disk as a readable bag, so a
SIGKILL or power-less stop loses at most that last period; a clean stop (end of --duration,
SIGINT or SIGTERM) writes the full MCAP index. The bag is readable by `ros2 bag info/play`,
train and bag_replay. A recording killed in the middle of a write is repaired with
`ros2 run interaction_learning bag_reindex BAG_DIR`. metadata.yaml records each topic's offered
QoS (the publishers'), so a replay offers it again (sensor-data JointState streams stay best
effort, latched topics such as robot_description and tf_static stay transient local); --qos auto
(default) subscribes compatibly with the publishers.
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import sys
import time


def build_parser():
    from ..cli.args import ArgumentParser, number, output_folder
    ap = ArgumentParser(prog="bag_record", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("topics", nargs="+", help="topics to record")
    ap.add_argument("--out", "-o", required=True, type=output_folder, help="bag folder to create (must not exist)")
    ap.add_argument("--duration", type=number(float, 0, 1e7, what="--duration"), default=0.0, help="stop after S seconds (0: until Ctrl-C)")
    ap.add_argument("--discovery-timeout", type=number(float, 0, 3600, what="--discovery-timeout"), default=10.0,
                    help="wait up to S seconds for each topic's type to appear (default 10)")
    ap.add_argument("--flush-period", type=number(float, 0.01, 60, what="--flush-period"), default=1.0, metavar="S",
                    help="put the data on disk every S seconds (default 1): a crash loses at most S")
    ap.add_argument("--qos", choices=["auto", "reliable", "sensor_data"], default="auto",
                    help="subscription QoS (default auto: matches the publishers' offered QoS)")
    return ap


def _offered(node, topic):
    """The publishers' offered QoS of ``topic`` as rosbags Qos records (for metadata.yaml) and
    a subscription QoS that matches all of them (best effort if one is, transient local only if
    all are)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2.metadata import (Qos, QosDurability, QosHistory, QosLiveliness,
                                          QosReliability, QosTime)
    infos = node.get_publishers_info_by_topic(topic)
    records = []
    for i in infos:
        q = i.qos_profile

        def t(d):
            ns = d.nanoseconds
            return QosTime(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)
        records.append(Qos(
            history=QosHistory(int(q.history)), depth=int(q.depth),
            reliability=QosReliability(int(q.reliability)), durability=QosDurability(int(q.durability)),
            deadline=t(q.deadline), lifespan=t(q.lifespan), liveliness=QosLiveliness(int(q.liveliness)),
            liveliness_lease_duration=t(q.liveliness_lease_duration),
            avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions)))
    best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                  for i in infos)
    sub = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    return records, sub


def main(argv=None):
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ..bagio import typestore
    from ..recording import CrashSafeWriter
    from .bag_replay import _msg_class
    from ..contract import qos
    from .common import finish, request_stop_on_signals

    import os
    if os.path.exists(args.out):
        print(f"bag_record: error: {args.out} exists", file=sys.stderr)
        return 2
    ts = typestore()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("bag_record")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = request_stop_on_signals()
    writer = None
    code = 0
    try:
        types = {}
        deadline = time.monotonic() + args.discovery_timeout
        while len(types) < len(args.topics) and time.monotonic() < deadline and not stop.is_set():
            # A topic counts once it has a publisher: one seen only through a subscriber has no
            # offered QoS yet, and a reliable guess would never match a best-effort publisher.
            for name in args.topics:
                infos = [] if name in types else node.get_publishers_info_by_topic(name)
                if infos:
                    types[name] = infos[0].topic_type
            executor.spin_once(timeout_sec=0.05)
        missing = [t for t in args.topics if t not in types]
        if missing and stop.is_set():
            node.get_logger().warning(f"stopped before a publisher of {missing} appeared")
        elif missing:
            node.get_logger().error(f"no publisher of {missing} appeared within "
                                    f"{args.discovery_timeout:g} s; recording the others")
        unknown = [t for t in types if types[t] not in ts.types]
        for t in unknown:
            node.get_logger().error(f"cannot record {t}: type {types[t]} has no definition here")
            types.pop(t)
        if not types:
            code = 1
            return code
        writer = CrashSafeWriter(args.out)
        writer.open()
        offered = {t: _offered(node, t) for t in types}
        conns = {t: writer.add_connection(t, ty, typestore=ts, offered_qos_profiles=offered[t][0])
                 for t, ty in types.items()}
        writer.flush()                # metadata.yaml with the topics from the start
        counts = {t: 0 for t in types}

        def make_cb(topic):
            conn = conns[topic]

            def cb(raw):
                writer.write(conn, node.get_clock().now().nanoseconds, bytes(raw))
                counts[topic] += 1
            return cb
        for t, ty in types.items():
            sub_qos = offered[t][1] if args.qos == "auto" else qos(args.qos)
            node.create_subscription(_msg_class(ty), t, make_cb(t), sub_qos, raw=True)
        node.get_logger().info(f"recording {sorted(types)} to {args.out}")
        t_end = time.monotonic() + args.duration if args.duration > 0 else None
        next_flush = time.monotonic() + args.flush_period
        while not stop.is_set() and (t_end is None or time.monotonic() < t_end):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() >= next_flush:
                writer.flush()
                next_flush = time.monotonic() + args.flush_period
        print(f"bag_record: wrote {args.out}: " + ", ".join(f"{t} {n}" for t, n in counts.items()),
              flush=True)
    finally:
        if writer is not None:
            writer.close()
        finish([node], code, argv is None)
    return code


if __name__ == "__main__":
    sys.exit(main())
