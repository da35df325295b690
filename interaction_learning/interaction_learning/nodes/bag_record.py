"""bag_record: record live topics into a rosbag2 MCAP bag (like `ros2 bag record`).

usage: ros2 run interaction_learning bag_record (TOPIC [TOPIC ...] | --all) --out BAG_DIR
       [--duration S] [--discovery-timeout S] [--polling-interval MS] [--no-discovery]
       [--qos auto|reliable|sensor_data]

Subscribes to each topic with its advertised type (found on the graph) and stores the serialized
messages untouched with receive timestamps. Discovery keeps going, as `ros2 bag record` does: the
graph is polled every --polling-interval ms (100), and a topic of the list (or, with --all, any
topic that is not hidden, i.e. has no path element starting with '_') that gets its first
publisher later is recorded from then on, with the QoS its publishers offer then. A topic counts
once it has a publisher (one seen only through a subscriber has no offered QoS). Topics of the
list still absent after --discovery-timeout S (10) are named in a warning; they are still
recorded if they appear. --no-discovery: only what appeared within --discovery-timeout is
recorded. Stopped before any topic appeared: no bag, exit code 1.

Crash-safe: metadata.yaml is written when the first topic is found, and every --flush-period
seconds (1) the data so far goes to disk as a readable bag, so a SIGKILL or power-less stop
loses at most that last period; a clean stop (end of --duration, SIGINT or SIGTERM) writes the
full MCAP index. The bag is readable by `ros2 bag info/play`, train and bag_replay. A recording
killed in the middle of a write is repaired with `ros2 run interaction_learning bag_reindex
BAG_DIR`. metadata.yaml records each topic's offered QoS (the publishers'), so a replay offers it
again (sensor-data JointState streams stay best effort, latched topics such as
robot_description and tf_static stay transient local); --qos auto (default) subscribes
compatibly with the publishers.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import sys
import time


def build_parser():
    from ..cli.args import ArgumentParser, number, output_folder
    ap = ArgumentParser(prog="bag_record", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("topics", nargs="*", help="topics to record (or --all)")
    ap.add_argument("--all", "-a", action="store_true",
                    help="record every topic with a publisher (not hidden ones), also those that appear later")
    ap.add_argument("--out", "-o", required=True, type=output_folder, help="bag folder to create (must not exist)")
    ap.add_argument("--duration", type=number(float, 0, 1e7, what="--duration"), default=0.0, help="stop after S seconds (0: until Ctrl-C)")
    ap.add_argument("--discovery-timeout", type=number(float, 0, 3600, what="--discovery-timeout"), default=10.0,
                    help="warn about the topics still absent after S seconds (default 10); with "
                         "--no-discovery, record only what appeared by then")
    ap.add_argument("--polling-interval", type=number(float, 1, 60000, what="--polling-interval"), default=100.0,
                    metavar="MS", help="look for new topics on the graph every MS milliseconds (default 100)")
    ap.add_argument("--no-discovery", action="store_true",
                    help="stop looking for new topics after --discovery-timeout")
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


def _is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/"))


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if args.all == bool(args.topics):
        ap.error("give the topics to record, or --all (not both)")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ..bagio import typestore
    from ..recording import CrashSafeWriter
    from .bag_replay import _msg_class
    from interaction_ros.topics import qos
    from interaction_ros.node import finish, request_stop_on_signals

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
    log = node.get_logger()
    writer = None
    code = 0
    conns, counts, refused = {}, {}, set()

    def make_cb(topic):
        conn = conns[topic]

        def cb(raw):
            writer.write(conn, node.get_clock().now().nanoseconds, bytes(raw))
            counts[topic] += 1
        return cb

    def candidates():
        """{topic: type} of the wanted topics that have a publisher now and are not recorded."""
        if args.all:
            found = {t: types[0] for t, types in node.get_topic_names_and_types()
                     if not _is_hidden(t) and t not in conns and t not in refused}
            return {t: ty for t, ty in found.items() if node.count_publishers(t) > 0}
        found = {}
        for name in args.topics:
            if name not in conns and name not in refused:
                infos = node.get_publishers_info_by_topic(name)
                if infos:
                    found[name] = infos[0].topic_type
        return found

    def add(found):
        """Subscribe to and record the newly found topics (from now on)."""
        nonlocal writer
        for t, ty in sorted(found.items()):
            if ty not in ts.types:
                log.error(f"cannot record {t}: type {ty} has no definition here")
                refused.add(t)
                continue
            if writer is None:
                writer = CrashSafeWriter(args.out)
                writer.open()
            records, sub_qos = _offered(node, t)
            conns[t] = writer.add_connection(t, ty, typestore=ts, offered_qos_profiles=records)
            counts[t] = 0
            node.create_subscription(_msg_class(ty), t, make_cb(t),
                                     sub_qos if args.qos == "auto" else qos(args.qos), raw=True)
            log.info(f"recording {t} ({ty}) to {args.out}")
        if writer is not None and found:
            writer.flush()            # metadata.yaml names the new topics at once

    try:
        start = time.monotonic()
        deadline = start + args.discovery_timeout
        t_end = start + args.duration if args.duration > 0 else None
        poll = args.polling_interval / 1000.0
        next_poll = start
        next_flush = start + args.flush_period
        discovering, warned = True, False
        while not stop.is_set() and (t_end is None or time.monotonic() < t_end):
            now = time.monotonic()
            if discovering and now >= next_poll:
                add(candidates())
                next_poll = now + poll
            if not warned and now >= deadline:
                warned = True
                missing = [t for t in args.topics if t not in conns and t not in refused]
                if missing:
                    more = "" if args.no_discovery else "; recording them if they appear"
                    log.warning(f"no publisher of {missing} appeared within {args.discovery_timeout:g} s{more}")
                elif args.all and not conns:
                    log.warning(f"no topic appeared within {args.discovery_timeout:g} s")
                if args.no_discovery:
                    discovering = False
                    if not conns:
                        break
            executor.spin_once(timeout_sec=min(0.05, poll))
            if writer is not None and time.monotonic() >= next_flush:
                writer.flush()
                next_flush = time.monotonic() + args.flush_period
        if writer is None:
            wanted = "any topic" if args.all else str(args.topics)
            log.error(f"no publisher of {wanted} appeared: no bag written")
            code = 1
            return code
        print(f"bag_record: wrote {args.out}: " + ", ".join(f"{t} {n}" for t, n in counts.items()),
              flush=True)
    finally:
        if writer is not None:
            writer.close()
        finish([node], code, argv is None)
    return code


if __name__ == "__main__":
    sys.exit(main())
