"""Crash-safe rosbag2 MCAP recording and the repair of a recording that was cut short. No rclpy.

:class:`CrashSafeWriter` is rosbags' MCAP bag writer with a rolling end: every ``flush()`` (the
recorder calls it once a second) closes the pending chunk, writes it, ends the file with a
provisional MCAP DataEnd + Footer (no summary: readers scan the file, as MCAP allows) and
rewrites ``metadata.yaml`` atomically with the counts so far. A process killed with SIGKILL thus
leaves a bag that ``rosbags``/``train``/``bag_replay``/``ros2 bag`` open as it is, missing at
most the messages since the last flush. ``close()`` replaces the provisional end with the full
summary and index, as rosbags writes it.

The MCAP and metadata.yaml are two files, so a kill between the chunk and the metadata leaves
metadata.yaml one flush behind the messages. The writer holds an exclusive lock on its MCAP for as
long as it records (the kernel drops it when the process dies), and every reader of the project
opens a bag through :func:`interaction_learning.bagio.bag_reader`, which calls :func:`settle`: a bag that still ends in the provisional end and whose
writer is gone is reindexed first (once: the rewritten bag is closed), so its metadata.yaml and
its messages agree; a bag that is still being recorded is read as it is.

Killed in the few milliseconds while a chunk is being written, the file ends in a torn record:
:func:`reindex` (the ``bag_reindex`` command, like ``ros2 bag reindex``) reads every complete
record, drops the torn tail, and rewrites the MCAP (indexed) and metadata.yaml from it.
(SIGKILL loses nothing the kernel has; a power cut may lose what the disk has not yet written.)
"""
from __future__ import annotations

import fcntl
import os
import shutil
import struct
from io import BytesIO, StringIO
from pathlib import Path

from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin

__all__ = ["CrashSafeWriter", "reindex", "settle", "RepairError", "mcap_file_of"]

_MAGIC = b"\x89MCAP0\r\n"
_CHUNK_LIMIT = 2**20          # rosbags' McapWriter closes a chunk beyond this size
_FOOTER = 1 + 8 + 20          # opcode, record length, summary start, summary offset start, crc


class RepairError(ValueError):
    """A bag that cannot be repaired; the message names it and the problem."""


class CrashSafeWriter(Writer):
    """A rosbags MCAP Writer (version 9, zstd chunks) whose bag on disk stays readable.

    Use like :class:`rosbags.rosbag2.Writer`: ``open()``, ``add_connection()``, ``write()``,
    ``close()``; call :meth:`flush` periodically. ``metadata.yaml`` exists from ``open()`` on.
    Log times passed to :meth:`write` are made non-decreasing (a stepped system clock would
    otherwise give an unindexed file out of order)."""

    def __init__(self, path, compress: bool = True):
        super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._tail = None        # file offset of the provisional end
        self._last_time = 0

    def open(self) -> None:
        super().open()
        # Held until close() or the process's death: readers leave a live recording alone.
        fcntl.flock(self.storage.bio.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.flush()

    def write(self, connection, timestamp: int, data) -> None:
        self._last_time = max(int(timestamp), self._last_time)
        # rosbags closes a chunk by itself past 1 MiB, at the file position: after the
        # provisional end. Flush first, so the chunk goes where the end was.
        if self.storage.chunk.bio.tell() + len(data) + 64 > _CHUNK_LIMIT:
            self.flush()
        super().write(connection, self._last_time, data)

    def flush(self) -> None:
        """Put everything written so far on disk as a readable bag (chunk, provisional end,
        metadata.yaml)."""
        from rosbags.rosbag2.storage_mcap import PendingChunk, write_record, write_uint32, write_uint64
        storage = self.storage
        bio = storage.bio
        if self._tail is not None:
            bio.seek(self._tail)
            bio.truncate()
        chunk = storage.chunk
        if chunk.msgs:
            storage.close_chunk()
        elif chunk.bio.tell():
            # Schemas and channels only: top-level records (MCAP allows them outside chunks).
            bio.write(chunk.bio.getvalue())
            storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), type(chunk.msgs)(list))
        self._tail = bio.tell()
        rec = BytesIO()
        write_uint32(rec, 0)
        write_record(bio, 0x0F, rec)                 # DataEnd
        rec = BytesIO()
        write_uint64(rec, 0)                         # no summary: readers scan the data
        write_uint64(rec, 0)
        write_uint32(rec, 0)
        write_record(bio, 0x02, rec)                 # Footer
        bio.write(_MAGIC)
        bio.flush()
        _write_metadata_yaml(self)

    def close(self) -> None:
        if self.storage is not None and self._tail is not None:
            self.storage.bio.seek(self._tail)
            self.storage.bio.truncate()
        super().close()


def _write_metadata_yaml(writer: Writer) -> None:
    """metadata.yaml for what ``writer`` holds now, written atomically (as rosbags' close())."""
    from rosbags.rosbag2.metadata import dump_qos_v9
    from ruamel.yaml import YAML
    from rosbags.rosbag2.writer import ConnectionExtRosbag2
    count = sum(writer.counts.values())
    start = writer.min_timestamp if count else 0
    duration = max(0, writer.max_timestamp - writer.min_timestamp) if count else 0
    name = writer.storage.path.name
    meta = {"rosbag2_bagfile_information": {
        "version": writer.version, "storage_identifier": "mcap", "relative_file_paths": [name],
        "duration": {"nanoseconds": duration}, "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": c.topic, "type": c.msgtype,
                                "serialization_format": c.ext.serialization_format,
                                "offered_qos_profiles": dump_qos_v9(c.ext.offered_qos_profiles),
                                "type_description_hash": c.digest},
             "message_count": writer.counts[c.id]}
            for c in writer.connections if isinstance(c.ext, ConnectionExtRosbag2)],
        "compression_format": "", "compression_mode": "",
        "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": writer.custom_data or None, "ros_distro": "rosbags"}}
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump(meta, text)
    tmp = writer.metapath.with_suffix(".yaml.tmp")
    tmp.write_text(text.getvalue(), "utf8")
    os.replace(tmp, writer.metapath)


def mcap_file_of(bag) -> Path:
    """The one .mcap file of a bag folder."""
    bag = Path(bag)
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise RepairError(f"{bag}: expected one .mcap file in the bag folder, found {len(files)}")
    return files[0]


def _ends_provisionally(f) -> bool:
    """Whether the open MCAP file ``f`` ends in :class:`CrashSafeWriter`'s provisional end (a
    footer without summary): the writer never closed it."""
    size = f.seek(0, os.SEEK_END)
    if size < len(_MAGIC) * 2 + _FOOTER:
        return False
    f.seek(size - len(_MAGIC) - _FOOTER)
    tail = f.read(_FOOTER + len(_MAGIC))
    if tail[_FOOTER:] != _MAGIC or tail[0] != 0x02:
        return False
    summary_start, = struct.unpack_from("<Q", tail, 9)
    return summary_start == 0


def settle(bag, typestore) -> bool:
    """Reindex a recording whose writer died before closing it (SIGKILL, power cut), so its
    metadata.yaml counts exactly the messages its MCAP holds. Leaves alone a bag that was closed,
    one being recorded (its writer holds the lock), a torn one (``bag_reindex`` repairs it on
    request) and one it may not rewrite (read-only). Returns whether it reindexed."""
    bag = Path(bag)
    try:
        src = mcap_file_of(bag)
        with open(src, "rb") as f:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return False            # a live writer (or another reader settling it)
            if not _ends_provisionally(f):
                return False
            reindex(bag, typestore)     # under the lock
            return True
    except (RepairError, OSError):
        return False


def _scan(path: Path):
    """Schemas, channels and messages of every complete record of an MCAP file, stopping at a
    torn or corrupt tail. Returns (schemas, channels, messages, complete: bool, problem)."""
    from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk
    schemas, channels, messages = {}, {}, []
    complete, problem = False, ""
    with open(path, "rb") as f:
        reader = StreamReader(f, validate_crcs=True, emit_chunks=True)
        try:
            for record in reader.records:
                items = [record]
                if isinstance(record, Chunk):
                    items = breakup_chunk(record, validate_crc=True)
                for r in items:
                    if isinstance(r, Schema):
                        schemas[r.id] = r
                    elif isinstance(r, Channel):
                        channels[r.id] = r
                    elif isinstance(r, Message):
                        messages.append((r.channel_id, r.log_time, r.data))
                    elif isinstance(r, (DataEnd, Footer)):
                        complete = True
        except Exception as exc:  # truncation, CRC mismatch, zstd error...: a torn tail
            problem = f"{type(exc).__name__}: {exc}"
    return schemas, channels, messages, complete and not problem, problem


def reindex(bag, typestore) -> dict:
    """Repair a rosbag2 MCAP bag folder in place: keep every complete record, rewrite the MCAP
    (indexed, zstd) and metadata.yaml from them. Returns {"messages": n, "topics": {topic: n},
    "dropped_tail": problem or ""}. The original MCAP is replaced only once the new one is
    complete (a crash during the repair leaves the bag as it was)."""
    from rosbags.rosbag2.metadata import parse_qos
    bag = Path(bag)
    if not bag.is_dir():
        raise RepairError(f"{bag}: not a bag folder")
    src = mcap_file_of(bag)
    with open(src, "rb") as f:
        if f.read(8) != _MAGIC:
            raise RepairError(f"{src}: not an MCAP file (no MCAP magic at its start)")
    schemas, channels, messages, _, problem = _scan(src)
    if not channels:
        raise RepairError(f"{src}: no complete channel record: nothing to recover")
    custom = {}
    old_meta = bag / "metadata.yaml"
    hashes = {}
    if old_meta.is_file():
        try:
            from ruamel.yaml import YAML
            info = YAML(typ="safe").load(old_meta.read_text())["rosbag2_bagfile_information"]
            custom = info.get("custom_data") or {}
            for t in info.get("topics_with_message_count", []):
                tm = t["topic_metadata"]
                hashes[(tm["name"], tm["type"])] = tm.get("type_description_hash", "")
        except Exception:   # a broken metadata.yaml is what we are here to replace
            pass
    work = bag.parent / f".{bag.name}.reindex-tmp"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    inner = work / src.stem          # rosbags names the .mcap after its folder
    try:
        w = Writer(inner, version=9, storage_plugin=StoragePlugin.MCAP)
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for k, v in custom.items():
            w.set_custom_data(str(k), str(v))
        w.open()
        conns = {}
        for cid, ch in sorted(channels.items()):
            schema = schemas.get(ch.schema_id)
            msgtype = schema.name if schema else ""
            digest = hashes.get((ch.topic, msgtype)) or (
                typestore.hash_rihs01(msgtype) if msgtype in typestore.types else "")
            qos = parse_qos(ch.metadata.get("offered_qos_profiles", "[]") or "[]")
            kw = {"msgdef": schema.data.decode() if schema else "", "rihs01": digest} if digest else \
                {"typestore": typestore}
            conns[cid] = w.add_connection(ch.topic, msgtype, serialization_format=ch.message_encoding,
                                          offered_qos_profiles=qos, **kw)
        counts = {}
        for cid, t, data in messages:
            if cid in conns:
                w.write(conns[cid], t, data)
                counts[conns[cid].topic] = counts.get(conns[cid].topic, 0) + 1
        w.close()
        os.replace(inner / src.name, src)
        os.replace(inner / "metadata.yaml", bag / "metadata.yaml")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {"messages": sum(counts.values()), "topics": counts, "dropped_tail": problem}
