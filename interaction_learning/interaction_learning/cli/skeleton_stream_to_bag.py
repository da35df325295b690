"""Convert a recorded live skeleton stream of two people into a training bag.

    ros2 run interaction_learning skeleton_stream_to_bag IN_BAG --input-type azure_kinect \\
        --partner-body 3 --controlled-body 7 --behavior NAME --out BAG_DIR
    ros2 run interaction_learning skeleton_stream_to_bag IN_BAG --input-type skeleton3d \\
        --partner-topic /tracker/a --controlled-topic /tracker/b --behavior NAME --out BAG_DIR

The same code as skeleton_ingest reads the stream (interaction_learning.body_tracking: k4abt
markers grouped into bodies, the up_rotation to z up, low-confidence joints held at their last
position); the two people go to /human/skeleton (the partner) and /demonstrator/skeleton (the
controlled person) at their recorded stamps, ready for `train --features positions`.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import os
import sys

import numpy as np


def _read(path, topics, ts):
    from ..bagio import bag_reader
    with bag_reader(path) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        have = sorted({c.topic for c in reader.connections})
        missing = [t for t in topics if t not in {c.topic for c in conns}]
        if missing:
            raise ValueError(f"{path}: topic {missing[0]} is missing (the bag has {have})")
        for conn, _, raw in reader.messages(connections=conns):
            yield conn.topic, ts.deserialize_cdr(raw, conn.msgtype)


def _stamp_ns(header):
    from interaction_ros.stamps import stamp_to_ns
    return stamp_to_ns(header.stamp)


def convert_stream(path, input_type, rate=None, topic=None, partner_body=None, controlled_body=None,
                   partner_topic=None, controlled_topic=None, up_rotation=None,
                   min_confidence=0.5):
    """Both people's position streams of a recorded bag as SkeletonStreams (z up, held joints):
    {"opponent": ..., "demonstrator": ...} plus a dict of what was dropped."""
    from interaction_ros.topics import BODY_TRACKING_DATA, bag_topic
    from .. import skeleton as sk
    from ..bagio import SkeletonStream, typestore
    from ..body_tracking import JointHold, bodies_from_markers, check_rotation
    from ..ingest import FrameRejected
    R = check_rotation(up_rotation)
    ts = typestore()
    frames = {"opponent": [], "demonstrator": []}
    dropped = {"opponent": 0, "demonstrator": 0}
    names = {}
    holds = {r: JointHold(min_confidence) for r in frames}
    frame_id = ""

    def add(role, stamp, joint_names, P, conf):
        names.setdefault(role, tuple(joint_names))
        if tuple(joint_names) != names[role]:
            raise ValueError(f"{path}: the {role}'s joint names change within the stream")
        if frames[role] and stamp <= frames[role][-1][0]:
            dropped[role] += 1
            return
        holds[role].names = names[role]
        try:
            held, _ = holds[role].update(P @ R.T, conf)
        except FrameRejected:
            dropped[role] += 1
            return
        frames[role].append((stamp, held))

    carried = {}
    if input_type == "azure_kinect":
        if partner_body is None or controlled_body is None:
            raise ValueError("--input-type azure_kinect needs --partner-body and --controlled-body")
        topic = topic or bag_topic(BODY_TRACKING_DATA)
        for _, msg in _read(path, [topic], ts):
            markers = [m for m in msg.markers if m.action == 0]
            if not markers:
                continue
            frame_id = markers[0].header.frame_id
            ids = np.array([m.id for m in markers], dtype=np.int64)
            pos = np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z)
                            for m in markers])
            bodies = bodies_from_markers(ids, pos)
            stamp = _stamp_ns(markers[0].header)
            for role, body in (("opponent", partner_body), ("demonstrator", controlled_body)):
                if body in bodies:
                    P, present = bodies[body]
                    # the joints the stream carries: those of the body's first frame
                    cols = carried.setdefault(role, np.flatnonzero(present))
                    add(role, stamp, [sk.K4ABT_JOINTS[j] for j in cols], P[cols],
                        present[cols].astype(np.float64))
    elif input_type == "skeleton3d":
        if not partner_topic or not controlled_topic:
            raise ValueError("--input-type skeleton3d needs --partner-topic and --controlled-topic")
        roles = {partner_topic: "opponent", controlled_topic: "demonstrator"}
        for t, msg in _read(path, [partner_topic, controlled_topic], ts):
            frame_id = msg.header.frame_id
            P = np.array([(q.x, q.y, q.z) for q in msg.positions]).reshape(-1, 3)
            conf = np.asarray(msg.confidences, dtype=np.float64)
            if len(P) != len(msg.joint_names) or conf.size not in (0, len(P)):
                dropped[roles[t]] += 1
                continue
            add(roles[t], _stamp_ns(msg.header), msg.joint_names, P,
                conf if conf.size else np.ones(len(P)))
    else:
        raise ValueError(f"input type must be azure_kinect or skeleton3d, got {input_type!r}")
    out = {}
    for role, fr in frames.items():
        if len(fr) < 2:
            who = "partner" if role == "opponent" else "controlled person"
            raise ValueError(f"{path}: the {who} has {len(fr)} usable frames (need 2)")
        out[role] = SkeletonStream(names=names[role], positions=np.stack([p for _, p in fr]),
                                   stamps_ns=np.array([s for s, _ in fr], dtype=np.int64),
                                   frame_id=frame_id)
    return out, dropped


def build_parser():
    ap = argparse.ArgumentParser(prog="skeleton_stream_to_bag", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="recorded bag with the live stream")
    ap.add_argument("--input-type", required=True, choices=("azure_kinect", "skeleton3d"))
    ap.add_argument("--out", required=True, help="training bag folder to create")
    ap.add_argument("--behavior", required=True, help="behaviour label")
    ap.add_argument("--group", help="group label (e.g. the pair)")
    ap.add_argument("--topic", help="azure_kinect: the MarkerArray topic (default /body_tracking_data)")
    ap.add_argument("--partner-body", type=int, help="azure_kinect: the partner's body id")
    ap.add_argument("--controlled-body", type=int, help="azure_kinect: the controlled person's body id")
    ap.add_argument("--partner-topic", help="skeleton3d: the partner's Skeleton3D topic")
    ap.add_argument("--controlled-topic", help="skeleton3d: the controlled person's topic")
    ap.add_argument("--up-rotation", type=float, nargs=9, metavar="R",
                    help="rotation from the stream's frame to z up, row-major (default identity)")
    ap.add_argument("--min-confidence", type=float, default=0.5,
                    help="joints below this confidence are held at their last position")
    ap.add_argument("--body-x", choices=("partner", "forward"), default="partner",
                    help="body frame x: towards the other person (both seen by one sensor, the "
                         "default) or each body's forward direction")
    ap.add_argument("--overwrite", action="store_true")
    return ap


def main(argv=None):
    args = build_parser().parse_args(argv)
    from ..bagio import BagError, write_demonstration_bag
    try:
        streams, dropped = convert_stream(
            args.bag, args.input_type, topic=args.topic, partner_body=args.partner_body,
            controlled_body=args.controlled_body, partner_topic=args.partner_topic,
            controlled_topic=args.controlled_topic, up_rotation=args.up_rotation,
            min_confidence=args.min_confidence)
        o = streams["opponent"]
        rate = float(1e9 / np.median(np.diff(o.stamps_ns)))
        info = {"group": args.group or os.path.basename(os.path.normpath(args.out)),
                "shared_frame": args.body_x == "partner",
                "source": {"format": f"stream-{args.input_type}", "bag": os.path.abspath(args.bag),
                           "dropped_frames": dropped}}
        out = write_demonstration_bag(args.out, args.behavior, rate, None, None, info=info,
                                      overwrite=args.overwrite, skeletons=streams)
    except (ValueError, BagError, FileExistsError, OSError) as exc:
        print(f"skeleton_stream_to_bag: error: {exc}", file=sys.stderr)
        return 2
    print(f"skeleton_stream_to_bag: wrote {out} ({len(o.stamps_ns)} partner frames, "
          f"{len(streams['demonstrator'].stamps_ns)} controlled; dropped {dropped})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
