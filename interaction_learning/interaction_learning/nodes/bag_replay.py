"""bag_replay: play a rosbag2 bag's topics with their recorded timing (like `ros2 bag play`).

usage: ros2 run interaction_learning bag_replay BAG_DIR [--rate R] [--loop] [--start-offset S]
       [--topics T ...] [--remap FROM:=TO ...] [--clock [HZ]] [--delay S]
       [--reliability recorded|reliable|best_effort] [--quiet]
       [--ros-args -r __ns:=/robot1]

Publishes every selected topic with its recorded type and offered QoS (transient-local topics
stay latched; --reliability overrides the reliability of the others), paced by the bag's receive timestamps scaled by --rate; exits at the end unless
--loop. Messages are passed through as recorded (serialized CDR), never re-encoded.

Names: a bag's topics (/human/joint_states) are published relative to the node's namespace:
without one they keep their names, with `--ros-args -r __ns:=/robot1` they become
/robot1/human/joint_states. --remap renames first (FROM is the bag's name).

Time: the messages keep their recorded header stamps (the capture time). --clock publishes
/clock with the bag time; run the nodes with `-p use_sim_time:=true` so that their clocks (and
the latencies a subscriber computes from the stamps) follow the bag. --loop shifts the header
stamps, the receive times and /clock by the bag's length (plus one message period) on every
loop, so time never runs backwards and the pipeline sees one continuous stream, no restart.
SIGINT / SIGTERM stop it at once (exit code 0).
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import importlib
import sys
import time

from interaction_ros.stamps import ns_to_stamp, seconds_to_ns
from ..timing import freeze_startup_heap


def _msg_class(msgtype: str):
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _qos_from_offered(conn, reliability: str = "recorded"):
    """The publisher QoS for one recorded connection: its offered QoS (reliable by default, as
    `ros2 bag play` does for a bag without it); ``reliability`` reliable|best_effort overrides
    the reliability of every volatile topic (latched topics stay reliable transient local)."""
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
    if reliability != "recorded" and qos.durability != DurabilityPolicy.TRANSIENT_LOCAL:
        qos.reliability = (ReliabilityPolicy.RELIABLE if reliability == "reliable"
                           else ReliabilityPolicy.BEST_EFFORT)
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
    ap.add_argument("--reliability", choices=("recorded", "reliable", "best_effort"), default="recorded",
                    help="publisher reliability of the (volatile) topics: as the bag's offered QoS "
                         "says (default; the sample bags' skeleton streams are sensor data, best "
                         "effort), or reliable, e.g. for a subscriber that must not lose a frame")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    return ap


def _header_offset(cls):
    """True when the message's first field is a std_msgs/Header: its stamp is then the first
    8 bytes after the 4-byte CDR encapsulation, so a loop can shift it without re-encoding."""
    fields = list(cls.get_fields_and_field_types().items())
    return bool(fields) and fields[0][1] == "std_msgs/Header"


def _shift_stamp(raw: bytes, shift_ns: int) -> bytes:
    """The serialized message with its header stamp moved by ``shift_ns`` (CDR: int32 sec,
    uint32 nanosec, byte order from the encapsulation header)."""
    import struct
    fmt = "<iI" if raw[1] & 1 else ">iI"
    sec, nsec = struct.unpack_from(fmt, raw, 4)
    t = sec * 1_000_000_000 + nsec + shift_ns
    out = bytearray(raw)
    struct.pack_into(fmt, out, 4, t // 1_000_000_000, t % 1_000_000_000)
    return bytes(out)


def main(argv=None):
    from rclpy.utilities import remove_ros_args
    full = sys.argv if argv is None else ["bag_replay", *argv]
    args = build_parser().parse_args(remove_ros_args(full)[1:])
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
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from interaction_ros.node import finish, request_stop_on_signals

    try:
        from ..bagio import bag_reader
        reader = bag_reader(args.bag)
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
    rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)
    stop = request_stop_on_signals()
    node = rclpy.create_node("bag_replay")
    code = 0
    try:
        pubs, stamped = {}, set()
        for c in conns:
            try:
                cls = _msg_class(c.msgtype)
            except (ImportError, AttributeError, ValueError):
                node.get_logger().warning(f"skipping {c.topic}: message type {c.msgtype} is not installed")
                continue
            # Relative: the node's namespace applies (none: the bag's own absolute names).
            name = remap.get(c.topic, c.topic).lstrip("/")
            pubs[c.id] = node.create_publisher(cls, name, _qos_from_offered(c, args.reliability))
            if _header_offset(cls):
                stamped.add(c.id)
        if not pubs:
            print(f"bag_replay: error: {args.bag}: no playable topic", file=sys.stderr)
            code = 2
            return code
        if not args.quiet:
            print("bag_replay: publishing " + ", ".join(p.topic_name for p in pubs.values()), flush=True)
        clock_pub = node.create_publisher(Clock, "/clock", 10) if args.clock else None
        freeze_startup_heap()      # no 10 ms full GC sweep between two frames of the replay

        def pause(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end and not stop.is_set():
                rclpy.spin_once(node, timeout_sec=0.02)

        if args.wait_for_subscribers > 0:
            end = time.monotonic() + args.wait_for_subscribers
            while time.monotonic() < end and not stop.is_set() and \
                    any(p.get_subscription_count() == 0 for p in pubs.values()):
                rclpy.spin_once(node, timeout_sec=0.02)
            lonely = [c.topic for c in conns if c.id in pubs and pubs[c.id].get_subscription_count() == 0]
            if lonely and not args.quiet:
                print(f"bag_replay: no subscriber yet on {lonely}; playing anyway", flush=True)
        if args.delay > 0:
            pause(args.delay)
        played = [c for c in conns if c.id in pubs]
        t_start_bag = reader.start_time + seconds_to_ns(args.start_offset)
        span = max(reader.end_time - t_start_bag, 0)
        # One loop lasts the span plus one period of the densest topic: the next loop's first
        # message then follows the last one as the bag's own messages follow each other.
        densest = max((c.msgcount for c in played), default=1)
        loop_ns = span + (span // (densest - 1) if densest > 1 else 1_000_000)
        count = 0
        loop = 0
        wall0 = time.monotonic()
        last_clock = 0.0
        while not stop.is_set():
            shift = loop * loop_ns
            for conn, t_ns, raw in reader.messages(connections=played, start=t_start_bag):
                due = wall0 + (t_ns + shift - t_start_bag) * 1e-9 / args.rate
                while not stop.is_set():
                    now = time.monotonic()
                    if clock_pub is not None and now - last_clock >= 1.0 / args.clock:
                        bag_now = t_start_bag + seconds_to_ns((now - wall0) * args.rate)
                        clock_pub.publish(Clock(clock=_time(bag_now)))
                        last_clock = now
                    if now >= due:
                        break
                    time.sleep(min(due - now, 0.002 if clock_pub is None else 1.0 / args.clock))
                if stop.is_set():
                    break
                data = bytes(raw)
                if shift and conn.id in stamped:
                    data = _shift_stamp(data, shift)
                pubs[conn.id].publish(data)
                count += 1
            if not args.quiet and not stop.is_set():
                print(f"bag_replay: played {count} messages from {args.bag}"
                      + (f" (loop {loop + 1})" if args.loop else ""), flush=True)
            if not args.loop:
                break
            loop += 1
        # Give reliable subscribers a moment to take the last messages before we go.
        if not stop.is_set():
            pause(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        reader.close()
        finish([node], code, argv is None)
    return code


def _time(ns):
    from builtin_interfaces.msg import Time
    return ns_to_stamp(ns, Time)


if __name__ == "__main__":
    sys.exit(main())
