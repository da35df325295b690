"""Standard rosbag2 MCAP bags (metadata.yaml + .mcap) of two-person demonstrations.

Written and read with rosbags (no rosbag2 needed); ``ros2 bag info/play`` read them on a stock
Jazzy install. Topic convention:

* ``/human/joint_states`` (sensor_msgs/JointState): the opponent, Kinect-style names
  ``"<KinectJoint>.<axis>"`` (:func:`skeleton.kinect_angle_names`), positions in radians,
  ``header.stamp`` = capture time of the frame.
* ``/demonstrator/joint_states`` (sensor_msgs/JointState): the demonstrator, who plays the
  robot's part, same convention.
* ``/demonstration/info`` (std_msgs/String, one message, offered transient-local so a late
  subscriber of ``ros2 bag play`` gets it): JSON with the behaviour label, roles, rate, sources
  and both skeletons' offsets. The same JSON is the bag's ``custom_data["demonstration"]``.
"""
from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field

import numpy as np

from . import contract as rt
from . import skeleton as sk

__all__ = ["BagError", "Demonstration", "write_demonstration_bag", "read_demonstration_bag",
           "find_bags", "typestore", "OPPONENT_TOPIC", "DEMONSTRATOR_TOPIC", "INFO_TOPIC"]

OPPONENT_TOPIC = rt.bag_topic(rt.HUMAN_JOINT_STATES)
DEMONSTRATOR_TOPIC = rt.bag_topic(rt.DEMONSTRATOR_JOINT_STATES)
INFO_TOPIC = rt.bag_topic(rt.DEMONSTRATION_INFO)
JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"


class BagError(ValueError):
    """A bag that cannot be used; the message names the bag and the problem."""


_TYPESTORE = None


def typestore():
    """The Jazzy typestore with interaction_msgs registered (from the installed .msg files
    when available)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore, get_types_from_msg
        ts = get_typestore(Stores.ROS2_JAZZY)
        try:
            from ament_index_python.packages import get_package_share_directory
            share = get_package_share_directory("interaction_msgs")
            types = {}
            for kind in ("msg",):
                folder = os.path.join(share, kind)
                for fn in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
                    if fn.endswith(".msg"):
                        with open(os.path.join(folder, fn)) as f:
                            types.update(get_types_from_msg(f.read(), f"interaction_msgs/msg/{fn[:-4]}"))
            ts.register(types)
        except (ImportError, LookupError, OSError, KeyError):
            pass  # plain JointState bags need no custom types
        _TYPESTORE = ts
    return _TYPESTORE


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

    def aligned(self, rate: float):
        """Both agents on the model grid at ``rate`` Hz where both streams exist: (times s,
        A = demonstrator (controlled agent), B = opponent). The grid and the resampling are
        the online ingestion's (``ingest.align_streams``): training sees the frames
        skeleton_ingest would publish for this bag."""
        from .ingest import align_streams

        def ns(stamps, times):
            return stamps if len(stamps) == len(times) else np.array(
                [rt.seconds_to_ns(t) for t in times], dtype=np.int64)
        t_ns, A, B = align_streams(ns(self.demonstrator_stamps_ns, self.demonstrator_times),
                                   self.demonstrator, ns(self.opponent_stamps_ns, self.opponent_times),
                                   self.opponent, rate)
        if len(t_ns) < 2:
            start = max(self.opponent_times[0], self.demonstrator_times[0])
            stop = min(self.opponent_times[-1], self.demonstrator_times[-1])
            raise BagError(f"{self.path}: the two streams overlap for {max(stop - start, 0):.3f} s only")
        return rt.ns_to_seconds(t_ns), A, B


def _stamp(ts, t: float):
    return rt.seconds_to_stamp(t, ts.types["builtin_interfaces/msg/Time"])


def write_demonstration_bag(out_dir, behavior: str, rate: float, opponent: np.ndarray,
                            demonstrator: np.ndarray, info: dict | None = None,
                            start_time: float = 1_750_000_000.0, names: str = "kinect_v2",
                            opponent_times=None, demonstrator_times=None, overwrite=False) -> str:
    """Write one demonstration (both agents' canonical angles (T, 54), rad) as a rosbag2 MCAP
    bag folder. Written to a temporary folder and renamed, so no half bag is left behind."""
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
    ts = typestore()
    out_dir = os.path.abspath(os.fspath(out_dir))
    if os.path.exists(out_dir):
        if not overwrite:
            raise FileExistsError(f"{out_dir} exists (use --overwrite to replace it)")
    joint_names = sk.kinect_angle_names(2) if names == "kinect_v2" else list(sk.ANGLE_NAMES)
    info = dict(info or {})
    info.update({"behavior": behavior, "rate": float(rate), "names": names, "angle_unit": "rad",
                 "opponent_topic": OPPONENT_TOPIC, "demonstrator_topic": DEMONSTRATOR_TOPIC,
                 "roles": {"opponent": OPPONENT_TOPIC, "controlled_agent": DEMONSTRATOR_TOPIC}})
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
        c_opp = writer.add_connection(OPPONENT_TOPIC, JOINT_STATE, typestore=ts)
        c_dem = writer.add_connection(DEMONSTRATOR_TOPIC, JOINT_STATE, typestore=ts)
        t_opp = start_time + (np.arange(len(opponent)) / rate if opponent_times is None
                              else np.asarray(opponent_times) - opponent_times[0])
        t_dem = start_time + (np.arange(len(demonstrator)) / rate if demonstrator_times is None
                              else np.asarray(demonstrator_times) - demonstrator_times[0])
        writer.write(c_info, rt.seconds_to_ns(min(t_opp[0], t_dem[0])),
                     ts.serialize_cdr(String(data=text), STRING))
        events = [(t, 0, i) for i, t in enumerate(t_opp)] + [(t, 1, i) for i, t in enumerate(t_dem)]
        for t, who, i in sorted(events):
            values = opponent[i] if who == 0 else demonstrator[i]
            msg = JointState(header=Header(stamp=_stamp(ts, t), frame_id="mocap"), name=joint_names,
                             position=np.ascontiguousarray(values, dtype=np.float64),
                             velocity=empty, effort=empty)
            writer.write(c_opp if who == 0 else c_dem, rt.seconds_to_ns(t),
                         ts.serialize_cdr(msg, JOINT_STATE))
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


def _latched_qos():
    from rosbags.rosbag2.metadata import (Qos, QosDurability, QosHistory, QosLiveliness,
                                          QosReliability, QosTime)
    inf = QosTime(sec=9223372036, nsec=854775807)
    return [Qos(history=QosHistory.KEEP_LAST, depth=1, reliability=QosReliability.RELIABLE,
                durability=QosDurability.TRANSIENT_LOCAL, deadline=inf, lifespan=inf,
                liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=inf,
                avoid_ros_namespace_conventions=False)]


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
                raise BagError(f"{p}: no rosbag2 bag (metadata.yaml) in this folder")
            out += found
        else:
            raise BagError(f"{p}: not a bag folder (no metadata.yaml) and not a folder of bags")
    return out


def _joint_state_stream(path, reader, connections, topic, ts):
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
        rows.append(pos[idx])
        stamps.append(rt.stamp_to_ns(msg.header.stamp))
    if not rows:
        raise BagError(f"{path}: topic {topic} has no messages")
    stamps = np.asarray(stamps, dtype=np.int64)
    if np.any(np.diff(stamps) <= 0):
        k = int(np.flatnonzero(np.diff(stamps) <= 0)[0]) + 1
        raise BagError(f"{path}: {topic} message {k}: header stamps do not increase")
    return stamps, sk.continuous_angles(np.asarray(rows))


def read_demonstration_bag(path, opponent_topic=OPPONENT_TOPIC,
                           demonstrator_topic=DEMONSTRATOR_TOPIC, behavior=None) -> Demonstration:
    """Read a demonstration bag; raises BagError naming the bag and the problem."""
    from rosbags.rosbag2 import Reader
    path = os.fspath(path)
    ts = typestore()
    try:
        with Reader(path) as reader:
            conns = list(reader.connections)
            info = {}
            info_conns = [c for c in conns if c.topic == INFO_TOPIC]
            # (rosbags reads every topic when given no connection: only ask when there is one)
            for conn, _, raw in (reader.messages(connections=info_conns) if info_conns else ()):
                try:
                    info = json.loads(ts.deserialize_cdr(raw, conn.msgtype).data)
                except (json.JSONDecodeError, AttributeError):
                    raise BagError(f"{path}: {INFO_TOPIC} is not JSON") from None
                break
            ns_b, B = _joint_state_stream(path, reader, conns, opponent_topic, ts)
            ns_a, A = _joint_state_stream(path, reader, conns, demonstrator_topic, ts)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises many types for corrupt or truncated files
        raise BagError(f"{path}: cannot read the bag (corrupt or truncated?): "
                       f"{type(exc).__name__}: {exc}") from None
    name = behavior or info.get("behavior")
    if not name:
        raise BagError(f"{path}: no behaviour label ({INFO_TOPIC} missing); give it with "
                       f"--behavior NAME=BAG")
    return Demonstration(path=path, behavior=name, opponent_times=rt.ns_to_seconds(ns_b), opponent=B,
                         demonstrator_times=rt.ns_to_seconds(ns_a), demonstrator=A, info=info,
                         opponent_stamps_ns=ns_b, demonstrator_stamps_ns=ns_a)
