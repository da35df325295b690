"""bag_replay: play a rosbag2 bag's topics with their recorded timing (like `ros2 bag play`).

usage: ros2 run interaction_learning bag_replay BAG_DIR [--rate R] [--loop] [--start-offset S]
       [--topics T ...] [--remap FROM:=TO ...] [--clock [HZ]] [--delay S] [--quiet]

Publishes every selected topic with its recorded type and offered QoS (transient-local topics
stay latched), paced by the bag's receive timestamps scaled by --rate; exits at the end unless
--loop. --clock publishes /clock (rosgraph_msgs/Clock) with the bag time. Messages are passed
through as recorded (serialized CDR), never re-encoded.
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import importlib
import sys
import time

from .. import contract as rt


def _msg_class(msgtype: str):
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _qos_from_offered(conn):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    profiles = getattr(conn.ext, "offered_qos_profiles", None) or []
    qos = QoSProfile(depth=10)
    if profiles:
        p = profiles[0]
        dur = getattr(p, "durability", None)
        rel = getattr(p, "reliability", None)
        if dur is not None and "TRANSIENT_LOCAL" in str(dur).upper():
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            qos.depth = max(1, int(getattr(p, "depth", 1) or 1))
        if rel is not None and "BEST_EFFORT" in str(rel).upper():
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
    return qos


def build_parser():
    from ..cli.args import ArgumentParser, number
    ap = ArgumentParser(prog="bag_replay", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="rosbag2 bag folder (metadata.yaml + .mcap or .db3)")
    ap.add_argument("--rate", "-r", type=number(float, 0, 1000, low_open=True, what="--rate"), default=1.0, help="playback rate factor (default 1)")
    ap.add_argument("--loop", "-l", action="store_true", help="play again from the start at the end")
    ap.add_argument("--start-offset", type=number(float, 0, what="--start-offset"), default=0.0, metavar="S",
                    help="skip the first S seconds of the bag")
    ap.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    ap.add_argument("--remap", "-m", nargs="+", default=[], metavar="FROM:=TO",
                    help="publish a topic under another name")
    ap.add_argument("--clock", nargs="?", type=number(float, 0, 10000, low_open=True, what="--clock"), const=100.0, default=None, metavar="HZ",
                    help="publish /clock at HZ (default 100 when given)")
    ap.add_argument("--delay", type=number(float, 0, 3600, what="--delay"), default=0.5, metavar="S",
                    help="wait before playing so subscribers are discovered (default 0.5)")
    ap.add_argument("--wait-for-subscribers", type=number(float, 0, 3600, what="--wait-for-subscribers"), default=0.0, metavar="S",
                    help="before playing, wait up to S seconds until every topic has a subscriber")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    return ap


def main(argv=None):
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    if not args.rate > 0:
        print("bag_replay: error: --rate must be positive", file=sys.stderr)
        return 2
    remap = {}
    for item in args.remap:
        if ":=" not in item:
            print(f"bag_replay: error: --remap takes FROM:=TO, got {item!r}", file=sys.stderr)
            return 2
        a, b = item.split(":=", 1)
        remap[a] = b
    import rclpy
    from rosbags.rosbag2 import Reader
    from rosgraph_msgs.msg import Clock

    try:
        reader = Reader(args.bag)
        reader.open()
    except Exception as exc:
        from ..bagio import REPAIR_HINT
        text = " ".join(str(exc).split())
        print(f"bag_replay: error: {args.bag}: cannot open bag: {text}{REPAIR_HINT}", file=sys.stderr)
        return 2
    conns = [c for c in reader.connections if not args.topics or c.topic in args.topics]
    if args.topics:
        missing = set(args.topics) - {c.topic for c in conns}
        if missing:
            print(f"bag_replay: error: {args.bag}: no topics {sorted(missing)} in the bag", file=sys.stderr)
            return 2
    rclpy.init()
    node = rclpy.create_node("bag_replay")
    try:
        pubs = {}
        for c in conns:
            try:
                cls = _msg_class(c.msgtype)
            except (ImportError, AttributeError, ValueError):
                node.get_logger().warning(f"skipping {c.topic}: message type {c.msgtype} is not installed")
                continue
            pubs[c.id] = node.create_publisher(cls, remap.get(c.topic, c.topic), _qos_from_offered(c))
        if not pubs:
            print(f"bag_replay: error: {args.bag}: no playable topic", file=sys.stderr)
            return 2
        clock_pub = node.create_publisher(Clock, "/clock", 10) if args.clock else None
        if args.wait_for_subscribers > 0:
            end = time.monotonic() + args.wait_for_subscribers
            while time.monotonic() < end and any(p.get_subscription_count() == 0 for p in pubs.values()):
                rclpy.spin_once(node, timeout_sec=0.02)
            lonely = [c.topic for c in conns if c.id in pubs and pubs[c.id].get_subscription_count() == 0]
            if lonely and not args.quiet:
                print(f"bag_replay: no subscriber yet on {lonely}; playing anyway", flush=True)
        if args.delay > 0:
            end = time.monotonic() + args.delay
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.02)
        t_start_bag = reader.start_time + rt.seconds_to_ns(args.start_offset)
        count = 0
        while True:
            wall0 = time.monotonic()
            last_clock = 0.0
            for conn, t_ns, raw in reader.messages(connections=[c for c in conns if c.id in pubs],
                                                   start=t_start_bag):
                due = wall0 + (t_ns - t_start_bag) * 1e-9 / args.rate
                while True:
                    now = time.monotonic()
                    if clock_pub is not None and now - last_clock >= 1.0 / args.clock:
                        bag_now = t_start_bag + rt.seconds_to_ns((now - wall0) * args.rate)
                        clock_pub.publish(Clock(clock=_time(bag_now)))
                        last_clock = now
                    if now >= due:
                        break
                    time.sleep(min(due - now, 0.002 if clock_pub is None else 1.0 / args.clock))
                pubs[conn.id].publish(bytes(raw))
                count += 1
            if not args.quiet:
                print(f"bag_replay: played {count} messages from {args.bag}", flush=True)
            if not args.loop:
                break
        # Give reliable subscribers a moment to take the last messages before we go.
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
    except KeyboardInterrupt:
        pass
    finally:
        reader.close()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def _time(ns):
    from builtin_interfaces.msg import Time
    return rt.ns_to_stamp(ns, Time)


if __name__ == "__main__":
    sys.exit(main())
