"""Standard rosbag2 MCAP bags (metadata.yaml + .mcap) of two-person demonstrations.

Written and read with rosbags (no rosbag2 needed); ``ros2 bag info/play`` read them on a stock
Jazzy install. Topic convention:

* ``/human/joint_states`` (sensor_msgs/JointState): the opponent, Kinect-style names
  ``"<KinectJoint>.<axis>"`` (:func:`skeleton.kinect_angle_names`), positions in radians,
  ``header.stamp`` = capture time of the frame.
* ``/demonstrator/joint_states`` (sensor_msgs/JointState): the demonstrator, who plays the
  robot's part, same convention.
* ``/human/skeleton`` and ``/demonstrator/skeleton`` (interaction_msgs/Skeleton3D), optional:
  the same two people as 3-D joint positions (metres, z up, any named joint set), as the
  importers of real recordings write them. A bag holds the angle pair, the skeleton pair or both.
* ``/demonstration/info`` (std_msgs/String, one message, offered transient-local so a late
  subscriber of ``ros2 bag play`` gets it): JSON with the behaviour label, roles, rate, sources,
  both skeletons' offsets and, for imported recordings, ``group`` (e.g. the pair or repetition,
  for leave-one-group-out), ``active`` ([start, stop) frames at ``rate``; ``active_s`` the
  same in seconds from the first stamp), ``features`` (the feature kinds the bag carries:
  ``angles`` and/or ``positions``) and ``shared_frame`` (whether both skeletons are in one
  world frame). The same JSON is the bag's ``custom_data["demonstration"]``.
"""
from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field

import numpy as np

from interaction_ros.topics import DEMONSTRATION_INFO, DEMONSTRATOR_JOINT_STATES, DEMONSTRATOR_SKELETON, HUMAN_JOINT_STATES, HUMAN_SKELETON, bag_topic
from interaction_ros.stamps import ns_to_seconds, seconds_to_ns, seconds_to_stamp, stamp_to_ns
from . import skeleton as sk
from .plausibility import MAX_ABS_ANGLE, ImplausibleValue, check_plausible

__all__ = ["BagError", "Demonstration", "SkeletonStream", "write_demonstration_bag", "write_trial_bag",
           "read_demonstration_bag", "find_bags", "typestore", "OPPONENT_TOPIC",
           "DEMONSTRATOR_TOPIC", "OPPONENT_SKELETON_TOPIC", "DEMONSTRATOR_SKELETON_TOPIC",
           "INFO_TOPIC", "SKELETON3D"]

OPPONENT_TOPIC = bag_topic(HUMAN_JOINT_STATES)
DEMONSTRATOR_TOPIC = bag_topic(DEMONSTRATOR_JOINT_STATES)
OPPONENT_SKELETON_TOPIC = bag_topic(HUMAN_SKELETON)
DEMONSTRATOR_SKELETON_TOPIC = bag_topic(DEMONSTRATOR_SKELETON)
INFO_TOPIC = bag_topic(DEMONSTRATION_INFO)
JOINT_STATE = "sensor_msgs/msg/JointState"
SKELETON3D = "interaction_msgs/msg/Skeleton3D"
STRING = "std_msgs/msg/String"
# The package's message sources, for a source checkout without the installed share.
_MSG_SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                           "interaction_msgs", "msg")


REPAIR_HINT = ("; a recording cut short is repaired with "
               "`ros2 run interaction_learning bag_reindex BAG_DIR`")


class BagError(ValueError):
    """A bag that cannot be used; the message names the bag and the problem."""


_TYPESTORE = None


def bag_reader(bag):
    """A rosbags ``Reader`` of ``bag`` (not yet open: ``with bag_reader(p) as r:``) after
    :func:`interaction_learning.recording.settle` (a recording whose writer died is reindexed
    first, so its metadata.yaml counts what it holds): the project's one way to open a bag."""
    from rosbags.rosbag2 import Reader
    from .recording import settle
    settle(bag, typestore())
    return Reader(bag)


def typestore():
    """The Jazzy typestore with interaction_msgs registered (from the installed .msg files,
    else from the package sources beside this one; JointState bags need neither)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore, get_types_from_msg
        ts = get_typestore(Stores.ROS2_JAZZY)
        folders = []
        try:
            from ament_index_python.packages import get_package_share_directory
            folders.append(os.path.join(get_package_share_directory("interaction_msgs"), "msg"))
        except (ImportError, LookupError, ValueError):
            pass
        folders.append(_MSG_SOURCE)
        for folder in folders:
            if not os.path.isdir(folder):
                continue
            types = {}
            try:
                for fn in sorted(os.listdir(folder)):
                    if fn.endswith(".msg"):
                        with open(os.path.join(folder, fn)) as f:
                            types.update(get_types_from_msg(f.read(), f"interaction_msgs/msg/{fn[:-4]}"))
                ts.register(types)
            except (OSError, KeyError, ValueError):
                continue
            break
        _TYPESTORE = ts
    return _TYPESTORE


@dataclass
class SkeletonStream:
    """One person's position skeleton stream: ``positions`` (T, J, 3) m in ``frame_id``,
    ``names`` (J,), ``stamps_ns`` (T,) header stamps, ``confidences`` (T, J) or None."""
    names: tuple
    positions: np.ndarray
    stamps_ns: np.ndarray
    confidences: np.ndarray | None = None
    frame_id: str = ""

    @property
    def times(self) -> np.ndarray:
        return ns_to_seconds(self.stamps_ns)


@dataclass
class Demonstration:
    path: str
    behavior: str
    opponent_times: np.ndarray        # (T,) s
    opponent: np.ndarray              # (T, 54) canonical order, rad
    demonstrator_times: np.ndarray
    demonstrator: np.ndarray
    info: dict = field(default_factory=dict)
    # The exact header stamps [ns] (float seconds at epoch scale keep only ~0.2 us).
    opponent_stamps_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    demonstrator_stamps_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    # Position skeletons (/human/skeleton, /demonstrator/skeleton) when the bag has them.
    opponent_skeleton: SkeletonStream | None = None
    demonstrator_skeleton: SkeletonStream | None = None

    @property
    def has_angles(self) -> bool:
        return len(self.opponent) > 0 and len(self.demonstrator) > 0

    @property
    def has_positions(self) -> bool:
        return self.opponent_skeleton is not None and self.demonstrator_skeleton is not None

    @property
    def group(self) -> str | None:
        return self.info.get("group")

    def aligned_positions(self, rate: float):
        """Both skeletons resampled onto one uniform grid at ``rate`` Hz over their overlap:
        (times, A = demonstrator (T, K, 3), B = opponent (T, J, 3)), metres."""
        if not self.has_positions:
            raise BagError(f"{self.path}: no position skeletons ({OPPONENT_SKELETON_TOPIC}, "
                           f"{DEMONSTRATOR_SKELETON_TOPIC}) in this bag")
        from .ingest import align_streams
        o, d = self.opponent_skeleton, self.demonstrator_skeleton
        # the online ingestion's grid and resampling, as for the angle streams (aligned)
        t_ns, A, B = align_streams(d.stamps_ns, d.positions.reshape(len(d.stamps_ns), -1),
                                   o.stamps_ns, o.positions.reshape(len(o.stamps_ns), -1), rate)
        if len(t_ns) < 2:
            start, stop = max(o.times[0], d.times[0]), min(o.times[-1], d.times[-1])
            raise BagError(f"{self.path}: the two skeleton streams overlap for "
                           f"{max(stop - start, 0):.3f} s only")
        return ns_to_seconds(t_ns), A.reshape(len(t_ns), -1, 3), B.reshape(len(t_ns), -1, 3)

    def aligned_features(self, rate: float, features: str = "angles"):
        """(times, A, B) at ``rate`` Hz in the model's feature space: ``angles`` (the 54
        canonical angles, rad) or ``positions`` (each person's joints in their own body frame,
        flattened J*3, metres; :mod:`interaction_learning.features`)."""
        if features == "angles":
            if not self.has_angles:
                raise BagError(f"{self.path}: no joint-angle streams ({OPPONENT_TOPIC}, "
                               f"{DEMONSTRATOR_TOPIC}) in this bag; use features 'positions'")
            return self.aligned(rate)
        if features != "positions":
            raise ValueError(f"features must be 'angles' or 'positions', got {features!r}")
        from .features import position_features
        t, A, B = self.aligned_positions(rate)
        shared = bool(self.info.get("shared_frame", True))
        fa, _ = position_features(A, self.demonstrator_skeleton.names, B if shared else None)
        fb, _ = position_features(B, self.opponent_skeleton.names, A if shared else None)
        return t, fa, fb

    def active_frames(self, times) -> tuple:
        """[start, stop) indices into ``times`` (a grid from :meth:`aligned_features`) of the
        interaction's active part (info ``active_s``), or the whole grid."""
        times = np.asarray(times)
        act = self.info.get("active_s")
        if not act:
            return (0, len(times))
        t0 = self.info.get("t0_s")
        if t0 is None:  # the first stamp of the bag's streams
            firsts = [x[0] for x in (self.opponent_times, self.demonstrator_times) if len(x)]
            firsts += [s.times[0] for s in (self.opponent_skeleton, self.demonstrator_skeleton) if s]
            t0 = min(firsts)
        s = int(np.searchsorted(times, t0 + act[0] - 1e-6))
        e = int(np.searchsorted(times, t0 + act[1] - 1e-6))
        s = min(s, max(len(times) - 1, 0))
        return (s, max(e, s + 1))

    def aligned(self, rate: float):
        """Both agents on the model grid at ``rate`` Hz where both streams exist: (times s,
        A = demonstrator (controlled agent), B = opponent). The grid and the resampling are
        the online ingestion's (``ingest.align_streams``): training sees the frames
        skeleton_ingest would publish for this bag."""
        from .ingest import align_streams

        def ns(stamps, times):
            return stamps if len(stamps) == len(times) else np.array(
                [seconds_to_ns(t) for t in times], dtype=np.int64)
        t_ns, A, B = align_streams(ns(self.demonstrator_stamps_ns, self.demonstrator_times),
                                   self.demonstrator, ns(self.opponent_stamps_ns, self.opponent_times),
                                   self.opponent, rate)
        if len(t_ns) < 2:
            start = max(self.opponent_times[0], self.demonstrator_times[0])
            stop = min(self.opponent_times[-1], self.demonstrator_times[-1])
            raise BagError(f"{self.path}: the two streams overlap for {max(stop - start, 0):.3f} s only")
        return ns_to_seconds(t_ns), A, B


def _stamp(ts, t: float):
    return seconds_to_stamp(t, ts.types["builtin_interfaces/msg/Time"])


def write_demonstration_bag(out_dir, behavior: str, rate: float, opponent: np.ndarray | None,
                            demonstrator: np.ndarray | None, info: dict | None = None,
                            start_time: float = 1_750_000_000.0, names: str = "kinect_v2",
                            opponent_times=None, demonstrator_times=None, overwrite=False,
                            skeletons: dict | None = None) -> str:
    """Write one demonstration as a rosbag2 MCAP bag folder: both agents' canonical angles
    (T, 54) rad, and/or (``skeletons``) both agents' position skeletons
    ``{"opponent": SkeletonStream, "demonstrator": SkeletonStream}`` (stamps relative to each
    other; the bag's first frame is stamped ``start_time``). Angles may be None when skeletons
    are given. Written to a temporary folder and renamed, so no half bag is left behind."""
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
    ts = typestore()
    out_dir = os.path.abspath(os.fspath(out_dir))
    if os.path.exists(out_dir):
        if not overwrite:
            raise FileExistsError(f"{out_dir} exists (use --overwrite to replace it)")
    has_angles = opponent is not None and demonstrator is not None
    if not has_angles and not skeletons:
        raise ValueError("write_demonstration_bag needs the angle pair or the skeleton pair")
    if skeletons and SKELETON3D not in ts.types:
        raise BagError(f"the typestore lacks {SKELETON3D}: build interaction_msgs "
                       f"(scripts/setup.sh) or run from a source checkout")
    joint_names = sk.kinect_angle_names(2) if names == "kinect_v2" else list(sk.ANGLE_NAMES)
    info = dict(info or {})
    info.update({"behavior": behavior, "rate": float(rate), "names": names, "angle_unit": "rad",
                 "opponent_topic": OPPONENT_TOPIC, "demonstrator_topic": DEMONSTRATOR_TOPIC,
                 "roles": {"opponent": OPPONENT_TOPIC, "controlled_agent": DEMONSTRATOR_TOPIC}})
    info["features"] = (["angles"] if has_angles else []) + (["positions"] if skeletons else [])
    sk_times = {}
    if skeletons:
        t_first = min(float(skeletons[r].times[0]) for r in ("opponent", "demonstrator"))
        sk_times = {r: start_time + (skeletons[r].times - t_first) for r in ("opponent", "demonstrator")}
        info.update({"opponent_skeleton_topic": OPPONENT_SKELETON_TOPIC,
                     "demonstrator_skeleton_topic": DEMONSTRATOR_SKELETON_TOPIC,
                     "length_unit_positions": "m", "t0_s": float(start_time)})
        info["roles"].update({"opponent_skeleton": OPPONENT_SKELETON_TOPIC,
                              "controlled_agent_skeleton": DEMONSTRATOR_SKELETON_TOPIC})
    text = json.dumps(info, sort_keys=True)
    JointState = ts.types[JOINT_STATE]
    Header = ts.types["std_msgs/msg/Header"]
    String = ts.types[STRING]
    empty = np.zeros(0)
    tmp = out_dir + ".partial"
    if os.path.exists(tmp):
        shutil.rmtree(tmp)
    # rosbags names the .mcap after the folder: write into tmp/<final name>, move it up after.
    inner = os.path.join(tmp, os.path.basename(out_dir))
    os.makedirs(tmp)
    writer = Writer(inner, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.set_custom_data("demonstration", text)
    writer.open()
    try:
        latched = _latched_qos()
        c_info = writer.add_connection(INFO_TOPIC, STRING, typestore=ts, offered_qos_profiles=latched)
        events = []   # (time s, connection, serialised message thunk)
        # Skeleton streams are offered with sensor-data QoS, as a tracker's driver offers them
        # (recorded in metadata.yaml, so `ros2 bag play` and bag_replay offer it again).
        sensor = _sensor_data_qos()
        if has_angles:
            c_opp = writer.add_connection(OPPONENT_TOPIC, JOINT_STATE, typestore=ts,
                                          offered_qos_profiles=sensor)
            c_dem = writer.add_connection(DEMONSTRATOR_TOPIC, JOINT_STATE, typestore=ts,
                                          offered_qos_profiles=sensor)
            t_opp = start_time + (np.arange(len(opponent)) / rate if opponent_times is None
                                  else np.asarray(opponent_times) - opponent_times[0])
            t_dem = start_time + (np.arange(len(demonstrator)) / rate if demonstrator_times is None
                                  else np.asarray(demonstrator_times) - demonstrator_times[0])

            def joint_state(t, values):
                msg = JointState(header=Header(stamp=_stamp(ts, t), frame_id="mocap"),
                                 name=joint_names,
                                 position=np.ascontiguousarray(values, dtype=np.float64),
                                 velocity=empty, effort=empty)
                return ts.serialize_cdr(msg, JOINT_STATE)
            events += [(t, 0, i, c_opp, opponent, joint_state) for i, t in enumerate(t_opp)]
            events += [(t, 1, i, c_dem, demonstrator, joint_state) for i, t in enumerate(t_dem)]
        if skeletons:
            for k, (role, topic) in enumerate((("opponent", OPPONENT_SKELETON_TOPIC),
                                               ("demonstrator", DEMONSTRATOR_SKELETON_TOPIC))):
                c = writer.add_connection(topic, SKELETON3D, typestore=ts, offered_qos_profiles=sensor)
                stream = skeletons[role]
                events += [(t, 2 + k, i, c, stream, _skeleton_serializer(ts, Header))
                           for i, t in enumerate(sk_times[role])]
        t_first = min(e[0] for e in events)
        writer.write(c_info, seconds_to_ns(t_first), ts.serialize_cdr(String(data=text), STRING))
        for t, _, i, conn, data, make in sorted(events, key=lambda e: e[:3]):
            writer.write(conn, seconds_to_ns(t), make(t, data[i] if isinstance(data, np.ndarray)
                                                          else (data, i)))
    except BaseException:
        writer.close()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    writer.close()
    if os.path.exists(out_dir):
        shutil.rmtree(out_dir)
    os.replace(inner, out_dir)
    shutil.rmtree(tmp, ignore_errors=True)
    return out_dir


def _skeleton_serializer(ts, Header):
    Skeleton3D = ts.types[SKELETON3D]
    Point = ts.types["geometry_msgs/msg/Point"]

    def make(t, item):
        stream, i = item
        p = stream.positions[i]
        conf = (np.zeros(0, np.float32) if stream.confidences is None
                else np.ascontiguousarray(stream.confidences[i], dtype=np.float32))
        msg = Skeleton3D(header=Header(stamp=_stamp(ts, t), frame_id=stream.frame_id or "world"),
                         body_id="", joint_names=list(stream.names),
                         positions=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in p],
                         orientations=[], confidences=conf)
        return ts.serialize_cdr(msg, SKELETON3D)
    return make


def _offered_qos(reliability: str, durability: str, depth: int):
    """One offered-QoS record of rosbag2's metadata (infinite deadline, lifespan and lease)."""
    from rosbags.rosbag2.metadata import (Qos, QosDurability, QosHistory, QosLiveliness,
                                          QosReliability, QosTime)
    inf = QosTime(sec=9223372036, nsec=854775807)
    return [Qos(history=QosHistory.KEEP_LAST, depth=depth,
                reliability=getattr(QosReliability, reliability),
                durability=getattr(QosDurability, durability), deadline=inf, lifespan=inf,
                liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=inf,
                avoid_ros_namespace_conventions=False)]


def _latched_qos():
    return _offered_qos("RELIABLE", "TRANSIENT_LOCAL", 1)


def _sensor_data_qos():
    """rclpy's qos_profile_sensor_data as a rosbag2 offered-QoS record."""
    return _offered_qos("BEST_EFFORT", "VOLATILE", 5)


def find_bags(paths):
    """Expand bag folders and folders of bags (recursively) into sorted bag folders."""
    out = []
    for p in paths:
        p = os.fspath(p)
        if os.path.isfile(os.path.join(p, "metadata.yaml")):
            out.append(p)
        elif os.path.isdir(p):
            found = sorted(root for root, _, files in os.walk(p) if "metadata.yaml" in files)
            if not found:
                lone = any(f.endswith(".mcap") for f in os.listdir(p))
                raise BagError(f"{p}: no rosbag2 bag (metadata.yaml) in this folder"
                               + (REPAIR_HINT if lone else ""))
            out += found
        else:
            raise BagError(f"{p}: not a bag folder (no metadata.yaml) and not a folder of bags")
    return out


def _checked_stamps(path, topic, stamps) -> np.ndarray:
    """A stream's header stamps (ns) as int64; BagError when there are none or they do not
    increase."""
    if not stamps:
        raise BagError(f"{path}: topic {topic} has no messages")
    stamps = np.asarray(stamps, dtype=np.int64)
    if np.any(np.diff(stamps) <= 0):
        k = int(np.flatnonzero(np.diff(stamps) <= 0)[0]) + 1
        raise BagError(f"{path}: {topic} message {k}: header stamps do not increase")
    return stamps


def _joint_state_stream(path, reader, connections, topic, ts, max_abs_angle=MAX_ABS_ANGLE):
    conns = [c for c in connections if c.topic == topic]
    if not conns:
        have = sorted({c.topic for c in connections})
        raise BagError(f"{path}: topic {topic} is missing (the bag has {have})")
    if conns[0].msgtype != JOINT_STATE:
        raise BagError(f"{path}: topic {topic} is {conns[0].msgtype}, expected {JOINT_STATE}")
    stamps, rows = [], []
    idx = None
    names0 = None
    for k, (conn, _, raw) in enumerate(reader.messages(connections=conns)):
        msg = ts.deserialize_cdr(raw, conn.msgtype)
        names = list(msg.name)
        if idx is None:
            try:
                idx = sk.mapping_for_names(names)
            except ValueError as exc:
                raise BagError(f"{path}: {topic} message 0: {exc}") from None
            names0 = names
        elif names != names0:
            raise BagError(f"{path}: {topic} message {k}: joint names change within the stream")
        pos = np.asarray(msg.position, dtype=np.float64)
        if pos.shape != (len(names),):
            raise BagError(f"{path}: {topic} message {k}: {len(names)} names but {pos.size} positions")
        if not np.all(np.isfinite(pos)):
            raise BagError(f"{path}: {topic} message {k}: position has NaN or inf")
        try:
            check_plausible(pos, names, max_abs_angle, "rad", "position")
        except ImplausibleValue as exc:
            raise BagError(f"{path}: {topic} message {k}: {exc}; positions must be radians "
                           f"(--max-abs-angle to change the limit)") from None
        rows.append(pos[idx])
        stamps.append(stamp_to_ns(msg.header.stamp))
    stamps = _checked_stamps(path, topic, stamps)
    return stamps, sk.continuous_angles(np.asarray(rows))


def _skeleton_stream(path, reader, connections, topic, ts) -> SkeletonStream:
    conns = [c for c in connections if c.topic == topic]
    if conns[0].msgtype != SKELETON3D:
        raise BagError(f"{path}: topic {topic} is {conns[0].msgtype}, expected {SKELETON3D}")
    stamps, rows, confs = [], [], []
    names0 = frame0 = None
    for k, (conn, _, raw) in enumerate(reader.messages(connections=conns)):
        msg = ts.deserialize_cdr(raw, conn.msgtype)
        names = tuple(msg.joint_names)
        if names0 is None:
            if len(set(names)) != len(names) or not names:
                raise BagError(f"{path}: {topic} message 0: joint_names empty or not unique")
            names0, frame0 = names, msg.header.frame_id
        elif names != names0:
            raise BagError(f"{path}: {topic} message {k}: joint names change within the stream")
        if len(msg.positions) != len(names):
            raise BagError(f"{path}: {topic} message {k}: {len(names)} joint_names but "
                           f"{len(msg.positions)} positions")
        pos = np.array([(q.x, q.y, q.z) for q in msg.positions], dtype=np.float64)
        if not np.all(np.isfinite(pos)):
            raise BagError(f"{path}: {topic} message {k}: positions have NaN or inf")
        conf = np.asarray(msg.confidences, dtype=np.float64)
        if conf.size not in (0, len(names)):
            raise BagError(f"{path}: {topic} message {k}: {conf.size} confidences for "
                           f"{len(names)} joints (give none or one per joint)")
        rows.append(pos)
        confs.append(conf if conf.size else np.ones(len(names)))
        stamps.append(stamp_to_ns(msg.header.stamp))
    stamps = _checked_stamps(path, topic, stamps)
    return SkeletonStream(names=names0, positions=np.stack(rows), stamps_ns=stamps,
                          confidences=np.stack(confs), frame_id=frame0)


def read_demonstration_bag(path, opponent_topic=OPPONENT_TOPIC,
                           demonstrator_topic=DEMONSTRATOR_TOPIC, behavior=None,
                           opponent_skeleton_topic=OPPONENT_SKELETON_TOPIC,
                           demonstrator_skeleton_topic=DEMONSTRATOR_SKELETON_TOPIC,
                           max_abs_angle=MAX_ABS_ANGLE) -> Demonstration:
    """Read a demonstration bag (the angle pair, the skeleton pair, or both); raises BagError
    naming the bag and the problem (also for finite but absurd angles beyond
    ``max_abs_angle`` rad, e.g. degrees; 0: no limit)."""
    path = os.fspath(path)
    ts = typestore()
    try:
        with bag_reader(path) as reader:
            conns = list(reader.connections)
            topics = {c.topic for c in conns}
            info = {}
            info_conns = [c for c in conns if c.topic == INFO_TOPIC]
            # (rosbags reads every topic when given no connection: only ask when there is one)
            for conn, _, raw in (reader.messages(connections=info_conns) if info_conns else ()):
                try:
                    info = json.loads(ts.deserialize_cdr(raw, conn.msgtype).data)
                except (json.JSONDecodeError, AttributeError):
                    raise BagError(f"{path}: {INFO_TOPIC} is not JSON") from None
                break
            skel = {opponent_skeleton_topic, demonstrator_skeleton_topic} <= topics
            angles = {opponent_topic, demonstrator_topic} <= topics
            if angles or not skel:  # (the angle pair's error names the missing topic)
                ns_b, B = _joint_state_stream(path, reader, conns, opponent_topic, ts, max_abs_angle)
                ns_a, A = _joint_state_stream(path, reader, conns, demonstrator_topic, ts, max_abs_angle)
            else:
                ns_a = ns_b = np.zeros(0, dtype=np.int64)
                A = B = np.zeros((0, len(sk.ANGLE_NAMES)))
            s_b = s_a = None
            if skel:
                s_b = _skeleton_stream(path, reader, conns, opponent_skeleton_topic, ts)
                s_a = _skeleton_stream(path, reader, conns, demonstrator_skeleton_topic, ts)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises many types for corrupt or truncated files
        text = " ".join(str(exc).split())      # one line (YAML errors span several)
        raise BagError(f"{path}: cannot read the bag (corrupt or truncated?): "
                       f"{type(exc).__name__}: {text}{REPAIR_HINT}") from None
    name = behavior or info.get("behavior")
    if not name:
        raise BagError(f"{path}: no behaviour label ({INFO_TOPIC} missing); give it with "
                       f"--behavior NAME=BAG")
    return Demonstration(path=path, behavior=name, opponent_times=ns_to_seconds(ns_b), opponent=B,
                         demonstrator_times=ns_to_seconds(ns_a), demonstrator=A, info=info,
                         opponent_stamps_ns=ns_b, demonstrator_stamps_ns=ns_a,
                         opponent_skeleton=s_b, demonstrator_skeleton=s_a)


def write_trial_bag(out_dir, trial, start_time: float = 1_750_000_000.0, overwrite=False,
                    info: dict | None = None, frame_id: str | None = None) -> str:
    """Write an imported trial (:class:`importers.PairRecording`) as a bag: both skeletons on
    /human/skeleton (the partner) and /demonstrator/skeleton (the controlled person), plus the
    angle pair when ``trial.source["angles"]`` has it (BVH); info carries group, active and
    shared_frame."""
    times = np.asarray(trial.times, dtype=np.float64)
    ns = np.round((times - times[0]) * 1e9).astype(np.int64)
    fid = frame_id or ("world" if trial.shared_frame else "person")
    streams = {"opponent": SkeletonStream(tuple(trial.partner_joints), trial.partner, ns,
                                          frame_id=fid),
               "demonstrator": SkeletonStream(tuple(trial.controlled_joints), trial.controlled, ns,
                                              frame_id=fid)}
    src = {k: v for k, v in trial.source.items() if k != "angles"}
    meta = {"group": trial.group, "active": [int(trial.active[0]), int(trial.active[1])],
            "active_s": [trial.active[0] / trial.rate, trial.active[1] / trial.rate],
            "shared_frame": bool(trial.shared_frame), "source": src,
            "roles_description": {"opponent": "partner (observed, initiates)",
                                  "demonstrator": "controlled (the robot's part)"}}
    meta.update(info or {})
    angles = trial.source.get("angles")
    return write_demonstration_bag(
        out_dir, trial.behavior, trial.rate,
        None if angles is None else angles["partner"],
        None if angles is None else angles["controlled"], info=meta, start_time=start_time,
        opponent_times=None if angles is None else times,
        demonstrator_times=None if angles is None else times, overwrite=overwrite,
        skeletons=streams)
