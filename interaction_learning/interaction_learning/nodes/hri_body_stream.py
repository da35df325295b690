"""hri_body_stream: a recording streamed as a ROS4HRI body detector would publish it (a stand-in
for hri_body_detect / hri_fullbody, so the whole path runs without a camera).

usage: ros2 run interaction_learning hri_body_stream RECORDING [options] [--ros-args ...]

RECORDING: an interchange .npz or a Skeleton3D bag (import_skeletons writes both kinds); its
partner is placed --partner-distance m in front of the robot, facing it, in --reference-frame.

Publishes (--output ros4hri, the default), per frame at the recording's rate:
  /tf              body_<id> (hip midpoint, x forward, z up) under --camera-frame and the link
                   frames <link>_<id> (waist, torso, head, {l,r}_{shoulder,elbow,wrist},
                   {l,r}_{hip,knee,ankle}) under body_<id>, placed at the recording's joints
                   (the recording's own geometry, so a consumer reads back the recorded joints)
  /tf_static       the camera's pose in --reference-frame (--camera-pose) and, for a recording
                   without legs, human_description's standing legs (fixed under body_<id>)
  humans/bodies/tracked            hri_msgs/IdsList (reliable, volatile, depth 1)
  humans/bodies/<id>/joint_states  sensor_msgs/JointState, human_description's joints
                   (suffixed _<id>; arm angles estimated from the joints, the others 0)
  with --persons: humans/persons/tracked (IdsList), humans/persons/<pid>/body_id
                   (std_msgs/String, transient local), humans/persons/<pid>/engagement_status
                   (hri_msgs/EngagementLevel: the partner ENGAGED, the others DISENGAGED)
--output skeleton3d instead publishes every tracked body as interaction_msgs/Skeleton3D on
human/skeleton (body_id set, positions in --reference-frame; the partner with all its recorded
joints): the same scene for the Skeleton3D input.

Stamps are the stream's start (node clock) plus k / rate exactly. Scenario options add people
and events (times in s from the stream's start); see --help for the list. Needs hri_msgs and
tf2_msgs for --output ros4hri (one clear error line without them).
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import sys
import time

import numpy as np

from interaction_ros.topics import HUMAN_SKELETON, ROBOT_FRAME, TF, TF_STATIC
from interaction_ros.stamps import ns_to_stamp
from ..contract import MODEL_RATE_HZ
from .. import ros4hri

DESCRIPTION = __doc__


def build_parser():
    from ..cli.args import ArgumentParser, number
    ap = ArgumentParser(prog="hri_body_stream", description=DESCRIPTION,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recording", help="interchange .npz or Skeleton3D bag")
    ap.add_argument("--output", choices=("ros4hri", "skeleton3d"), default="ros4hri",
                    help="publish ROS4HRI bodies (default) or Skeleton3D messages")
    ap.add_argument("--rate", type=number(float, 0, 1000, low_open=True, what="--rate"),
                    default=MODEL_RATE_HZ, help="resampling rate of an .npz, Hz (default 10)")
    ap.add_argument("--reference-frame", default=ROBOT_FRAME,
                    help="the robot's frame the scene is placed in (default torso)")
    ap.add_argument("--camera-frame", default="camera", help="the detector's frame (default camera)")
    ap.add_argument("--camera-pose", type=float, nargs=7, default=[0.05, 0.0, 0.1, 0, 0, 0, 1],
                    metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
                    help="the camera's pose in the reference frame (default 0.05 0 0.1, level)")
    ap.add_argument("--partner-distance", type=number(float, 0.1, 100, what="--partner-distance"), default=1.2, help="m in front (default 1.2)")
    ap.add_argument("--floor-z", type=float, default=0.0,
                    help="the floor's height in the reference frame is -FLOOR_Z (default 0: the "
                         "recording's heights)")
    ap.add_argument("--passer-at", type=float, help="a passer-by starts crossing at this time")
    ap.add_argument("--passer-distance", type=float, default=1.5, help="its line, m (default 1.5)")
    ap.add_argument("--passer-speed", type=number(float, 0, 20, low_open=True, what="--passer-speed"), default=1.2, help="m/s (default 1.2)")
    ap.add_argument("--no-occlusion", action="store_true",
                    help="the passer-by does not hide the partner")
    ap.add_argument("--bystander-offset", type=float,
                    help="a person standing this far beside the partner, m (e.g. 1.0)")
    ap.add_argument("--id-change-at", type=float, action="append", default=[],
                    help="the partner's id changes at this time (repeatable)")
    ap.add_argument("--occlude", type=float, nargs=2, action="append", default=[],
                    metavar=("START", "DURATION"), help="the partner untracked (repeatable)")
    ap.add_argument("--leave-at", type=float, help="the partner leaves (untracked from then)")
    ap.add_argument("--new-partner-at", type=float, help="a new partner steps in")
    ap.add_argument("--new-partner-offset", type=float, default=-0.6,
                    help="its place beside the partner's, m (default -0.6)")
    ap.add_argument("--swap-at", type=float, help="the partner's and the bystander's ids swap")
    ap.add_argument("--flicker", action="store_true",
                    help="the partner's id alternates with another every frame")
    ap.add_argument("--extra-bodies", type=number(int, 0, 1000, what="--extra-bodies"), default=0, help="this many people standing 1-4 m away")
    ap.add_argument("--far-body", type=float, help="a person this far straight ahead, m (e.g. 20)")
    ap.add_argument("--missing-link", action="append", default=[], choices=ros4hri.LINKS[1:],
                    help="never publish this link frame (repeatable)")
    ap.add_argument("--nan-from", type=float, nargs=2, metavar=("START", "DURATION"),
                    help="the partner's link frames carry NaN in this window")
    ap.add_argument("--persons", action="store_true", help="publish the persons and engagement")
    ap.add_argument("--loops", type=number(int, 1, 10**6, what="--loops"), default=1, help="play the recording this many times")
    ap.add_argument("--duration", type=number(float, 0, low_open=True, what="--duration"), help="stop after this many seconds of stream")
    ap.add_argument("--seed", type=int, default=0, help="seed of the body ids (default 0)")
    ap.add_argument("--wait-subscribers", type=number(float, 0, what="--wait-subscribers"), default=10.0,
                    help="wait up to this long for a subscriber of the output, s (default 10)")
    ap.add_argument("--settle", type=number(float, 0, what="--settle"), default=1.0,
                    help="then wait this long before the first frame, s (default 1)")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    return ap


def _tf(TransformStamped, parent, child, stamp, t, R=None):
    ts = TransformStamped()
    ts.header.stamp = stamp
    ts.header.frame_id = parent
    ts.child_frame_id = child
    ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z = map(float, t)
    q = _quat(np.eye(3) if R is None else R)
    (ts.transform.rotation.x, ts.transform.rotation.y, ts.transform.rotation.z,
     ts.transform.rotation.w) = q
    return ts


def _quat(R) -> tuple:
    """Rotation matrix -> (x, y, z, w), unit."""
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    if w > 1e-6:
        x, y, z = (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        v = np.zeros(3)
        v[i] = np.sqrt(max(0.0, 1.0 + R[i, i] - R[j, j] - R[k, k])) / 2
        v[j] = (R[j, i] + R[i, j]) / (4 * v[i])
        v[k] = (R[k, i] + R[i, k]) / (4 * v[i])
        w = (R[k, j] - R[j, k]) / (4 * v[i])
        x, y, z = v
    q = np.array([x, y, z, w])
    return tuple(float(c) for c in q / np.linalg.norm(q))


class Streamer:
    """The publishers and one frame's messages (see the module docstring)."""

    def __init__(self, node, scene, args):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from ..tf_tree import Transform
        self.node, self.scene, self.args = node, scene, args
        self.reliable1 = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self.latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.ros4hri = args.output == "ros4hri"
        p = args.camera_pose
        self.camera = Transform.from_xyz_quat(p[:3], p[3:], "--camera-pose")
        self.to_camera = self.camera.inverse()
        self.joint_pubs, self.person_pubs = {}, {}
        self.static = {}
        if self.ros4hri:
            from hri_msgs.msg import IdsList
            from tf2_msgs.msg import TFMessage
            self.TFMessage, self.IdsList = TFMessage, IdsList
            from geometry_msgs.msg import TransformStamped
            self.TransformStamped = TransformStamped
            self.tf_pub = node.create_publisher(TFMessage, TF, 100)
            self.static_pub = node.create_publisher(TFMessage, TF_STATIC, QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL))
            self.tracked_pub = node.create_publisher(IdsList, ros4hri.TRACKED_BODIES, self.reliable1)
            if args.persons:
                self.persons_pub = node.create_publisher(IdsList, ros4hri.TRACKED_PERSONS,
                                                         self.reliable1)
            self.output = self.tracked_pub
            stamp = node.get_clock().now().to_msg()
            self.static["camera"] = _tf(TransformStamped, args.reference_frame, args.camera_frame,
                                        stamp, self.camera.t, self.camera.R)
            self.static_pub.publish(TFMessage(transforms=list(self.static.values())))
            self.legs = ros4hri.standing_legs() if not any(
                link in scene.links for link in ("l_hip", "r_hip")) else {}
        else:
            from interaction_msgs.msg import Skeleton3D
            self.Skeleton3D = Skeleton3D
            self.output = node.create_publisher(Skeleton3D, HUMAN_SKELETON, 50)

    def publish(self, k, stamp):
        t = k * self.scene.period
        bodies = self.scene.frame(k)
        if not self.ros4hri:
            self._skeletons(k, bodies, stamp)
            return bodies
        a = self.args
        transforms, static_changed = [], False
        for b in bodies:
            # body_<id> in the camera frame; the links in body_<id>
            o = self.to_camera.apply(b.origin)
            R = self.to_camera.R @ b.rotation
            transforms.append(_tf(self.TransformStamped, a.camera_frame, f"body_{b.id}", stamp, o, R))
            nan = (b.role == "partner" and a.nan_from is not None
                   and a.nan_from[0] <= t < a.nan_from[0] + a.nan_from[1])
            for link, p in b.joints.items():
                if link == "body" or link in a.missing_link:
                    continue
                local = b.rotation.T @ (p - b.origin)
                if nan:
                    local = np.full(3, np.nan)
                transforms.append(_tf(self.TransformStamped, f"body_{b.id}",
                                      ros4hri.frame_of(link, b.id), stamp, local))
            for link, p in self.legs.items():
                key = ros4hri.frame_of(link, b.id)
                if key not in self.static and link not in a.missing_link:
                    self.static[key] = _tf(self.TransformStamped, f"body_{b.id}", key, stamp, p)
                    static_changed = True
            self._joint_states(b, stamp)
        self.tf_pub.publish(self.TFMessage(transforms=transforms))
        if static_changed:
            self.static_pub.publish(self.TFMessage(transforms=list(self.static.values())))
        ids = self.IdsList()
        ids.header.stamp = stamp
        ids.header.frame_id = a.camera_frame
        ids.ids = [b.id for b in bodies]
        self.tracked_pub.publish(ids)
        if a.persons:
            self._persons(bodies, stamp)
        return bodies

    def _skeletons(self, k, bodies, stamp):
        from geometry_msgs.msg import Point
        for b in bodies:
            msg = self.Skeleton3D()
            msg.header.stamp = stamp
            msg.header.frame_id = self.args.reference_frame
            msg.body_id = b.id
            if b.role in ("partner", "new_partner"):
                kk = k if b.role == "partner" else int(round(
                    (k * self.scene.period - self.args.new_partner_at) / self.scene.period))
                P = self.scene.partner_positions(kk)
                if b.role == "new_partner":
                    P = P + [0.0, self.scene.new_partner_offset, 0.0]
                names = list(self.scene.track.names)
            else:
                names, P = list(b.joints), np.array(list(b.joints.values()))
            msg.joint_names = names
            msg.positions = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in P]
            self.output.publish(msg)

    def _joint_states(self, b, stamp):
        from sensor_msgs.msg import JointState
        pub = self.joint_pubs.get(b.id)
        if pub is None:
            if len(self.joint_pubs) > 64:      # ids come and go: keep the publishers bounded
                self.node.destroy_publisher(self.joint_pubs.pop(next(iter(self.joint_pubs))))
            pub = self.joint_pubs[b.id] = self.node.create_publisher(
                JointState, ros4hri.body_topic(b.id, "joint_states"), 10)
        angles = dict.fromkeys(ros4hri.URDF_JOINTS, 0.0)
        local = {n: b.rotation.T @ (p - b.origin) for n, p in b.joints.items()}
        for side in ("l", "r"):
            names = [f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist"]
            if all(n in local for n in names):
                y, p, r, e = ros4hri.arm_joint_angles(*(local[n] for n in names), side)
                angles.update({f"{side}_y_shoulder": y, f"{side}_p_shoulder": p,
                               f"{side}_r_shoulder": r, f"{side}_elbow": e})
        js = JointState()
        js.header.stamp = stamp
        js.name = [f"{n}_{b.id}" for n in angles]
        js.position = [float(v) if np.isfinite(v) else 0.0 for v in angles.values()]
        pub.publish(js)

    def _persons(self, bodies, stamp):
        from hri_msgs.msg import EngagementLevel
        from std_msgs.msg import String
        pids = []
        for b in bodies:
            pid = f"person_{b.role}"
            pids.append(pid)
            pubs = self.person_pubs.get(pid)
            if pubs is None:
                pubs = self.person_pubs[pid] = [
                    self.node.create_publisher(String, ros4hri.person_topic(pid, "body_id"),
                                               self.latched),
                    self.node.create_publisher(EngagementLevel, ros4hri.person_topic(
                        pid, "engagement_status"), 10), None]
            if pubs[2] != b.id:
                pubs[0].publish(String(data=b.id))
                pubs[2] = b.id
            level = EngagementLevel()
            level.header.stamp = stamp
            level.level = (EngagementLevel.ENGAGED if b.role in ("partner", "new_partner")
                           else EngagementLevel.DISENGAGED)
            pubs[1].publish(level)
        msg = self.IdsList()
        msg.header.stamp = stamp
        msg.ids = pids
        self.persons_pub.publish(msg)


def main(argv=None):
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from ..hri_scene import Scene, load_partner
    from interaction_ros.node import finish, request_stop_on_signals
    entry = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    args = build_parser().parse_args(argv)
    try:
        scene = Scene(load_partner(args.recording, args.rate), args.partner_distance,
                      args.floor_z, args.passer_at, args.passer_distance, args.passer_speed,
                      not args.no_occlusion, bystander_offset=args.bystander_offset,
                      id_changes=tuple(args.id_change_at), occlusions=tuple(map(tuple, args.occlude)),
                      leave_at=args.leave_at, new_partner_at=args.new_partner_at,
                      new_partner_offset=args.new_partner_offset, swap_at=args.swap_at,
                      flicker=args.flicker, extra_bodies=args.extra_bodies,
                      far_body=args.far_body, loops=args.loops, seed=args.seed)
    except (ValueError, OSError) as exc:
        print(f"hri_body_stream: error: {exc}", file=sys.stderr)
        return 2
    if args.output == "ros4hri":
        try:
            import hri_msgs.msg  # noqa: F401
            import tf2_msgs.msg  # noqa: F401
        except ImportError as exc:
            print(f"hri_body_stream: error: --output ros4hri needs the {exc.name.split('.')[0]} package, "
                  f"which is not installed here (source $ROS2_TOOLS_SETUP, built from "
                  f"../shared/ros2_tools; or --output skeleton3d)", file=sys.stderr)
            return 2
    rclpy.init(args=["hri_body_stream"] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    stop = request_stop_on_signals()
    node = rclpy.create_node("hri_body_stream")
    code = 0
    try:
        streamer = Streamer(node, scene, args)
        end = time.monotonic() + args.wait_subscribers
        while streamer.output.get_subscription_count() == 0 and time.monotonic() < end \
                and not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.05)
        end = time.monotonic() + args.settle
        while time.monotonic() < end and not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.05)
        n = scene.n_frames
        if args.duration is not None:
            n = min(n, int(args.duration / scene.period) + 1)
        t0_ns = node.get_clock().now().nanoseconds
        start = time.monotonic()
        if not args.quiet:
            print(f"hri_body_stream: {n} frames at {1 / scene.period:g} Hz ({args.output}); partner "
                  f"{scene.partner_id(0)}, passer-by {scene.passer_id}, bystander "
                  f"{scene.bystander_id()}, new partner {scene.new_partner_id}", flush=True)
        for k in range(n):
            if stop.is_set():
                break
            ns = t0_ns + int(round(k * scene.period * 1e9))
            streamer.publish(k, ns_to_stamp(ns, type(node.get_clock().now().to_msg())))
            while not stop.is_set():
                left = start + (k + 1) * scene.period - time.monotonic()
                if left <= 0:
                    break
                rclpy.spin_once(node, timeout_sec=min(left, 0.02))
        if not args.quiet:
            print(f"hri_body_stream: done ({n} frames)", flush=True)
    except (ValueError, RuntimeError) as exc:
        print(f"hri_body_stream: error: {exc}", file=sys.stderr)
        code = 1
    return finish([node], code, entry)


if __name__ == "__main__":
    sys.exit(main())
