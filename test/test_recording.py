"""Crash-safe recording (issue 13, defect 5): bag_record killed with SIGKILL loses at most the
last second; the killed recording opens in train and bag_replay; a torn recording is repaired
by bag_reindex."""
import contextlib
import io
import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import MARTIAL_ARTS, driver_and_executor, spin_until
from interaction_bringup.processes import executable
from ros_helpers import Proc

HELD_OUT = MARTIAL_ARTS / "kick_left_low_03"


def _kill(proc):
    os.killpg(proc.popen.pid, signal.SIGKILL)
    proc.popen.wait(timeout=10)
    return proc.popen.stdout.read()


def _wait_for_subscription(ex, pub, timeout=30.0):
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, timeout), "bag_record never subscribed"


def test_sigkill_loses_at_most_the_last_second_and_the_bag_opens(ros_context, installed_env, tmp_path):
    from std_msgs.msg import String
    from interaction_learning.bagio import bag_reader
    out = tmp_path / "rec"
    rec = Proc("bag_record", "/reliab/chatter", "--out", out, "--discovery-timeout", "30", env=installed_env)
    with driver_and_executor(ros_context, name="talker") as (node, ex):
        pub = node.create_publisher(String, "/reliab/chatter", 100)
        try:
            _wait_for_subscription(ex, pub)
            assert (out / "metadata.yaml").is_file()        # written at the start
            sent = []                                       # (monotonic time, index)
            t0 = time.monotonic()
            k = 0
            while time.monotonic() - t0 < 3.5:
                pub.publish(String(data=f"msg {k}"))
                sent.append((time.monotonic(), k))
                k += 1
                ex.spin_once(timeout_sec=0.02)
            t_kill = time.monotonic()
            _kill(rec)
        finally:
            if rec.popen.poll() is None:
                _kill(rec)
    # The bag opens as it is and holds every message older than ~1 s (+ delivery slack).
    with bag_reader(out) as r:
        got = [bytes(raw) for _, _, raw in r.messages()]
        counts = {c.topic: c.msgcount for c in r.connections}
    from rclpy.serialization import deserialize_message
    texts = [deserialize_message(b, String).data for b in got]
    # (The first 0.5 s: the recorder's side of the match may still be in discovery.)
    old = [f"msg {i}" for t, i in sent if t0 + 0.5 < t < t_kill - 1.0 - 0.3]
    assert len(old) > 30
    assert set(old) <= set(texts), f"lost {len(set(old) - set(texts))} messages older than 1 s"
    assert texts == sorted(texts, key=lambda s: int(s.split()[1]))       # in order, no duplicates
    assert counts["/reliab/chatter"] == len(texts)                       # metadata.yaml agrees


def test_killed_recording_opens_in_train_and_bag_replay(ros_context, installed_env, tmp_path):
    """A demonstration played by bag_replay, recorded by bag_record, bag_record killed with
    SIGKILL mid-way: train learns from the killed bag and bag_replay plays it."""
    from sensor_msgs.msg import JointState
    from interaction_learning.cli.train import main as train
    out = tmp_path / "killed"
    rec = Proc("bag_record", "/human/joint_states", "/demonstrator/joint_states", "--out", out,
               "--discovery-timeout", "30", env=installed_env)
    replay = Proc("bag_replay", HELD_OUT, "--topics", "/human/joint_states", "/demonstrator/joint_states",
                  "--wait-for-subscribers", "30", "--delay", "0.5", "--quiet", env=installed_env)
    try:
        deadline = time.monotonic() + 40
        meta = out / "metadata.yaml"
        # Kill once about 3.5 s of the 5 s demonstration are recorded.
        while time.monotonic() < deadline:
            if meta.is_file() and "message_count: 0\n" not in meta.read_text():
                break
            time.sleep(0.05)
        time.sleep(3.0)
        assert replay.popen.poll() is None, "the replay ended before the kill"
        _kill(rec)
    finally:
        if rec.popen.poll() is None:
            _kill(rec)
        replay.stop()
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = train(["--behavior", f"kick_left_low={out}", "--out", str(tmp_path / "m.npz"), "--quiet",
                    "--states", "4", "--iterations", "5"])
    assert rc == 0, err.getvalue()
    from interaction_learning.bagio import read_demonstration_bag
    d = read_demonstration_bag(out, behavior="kick_left_low")
    assert 2.0 < d.opponent_times[-1] - d.opponent_times[0] < 4.9
    # bag_replay plays it.
    with driver_and_executor(ros_context, name="listener") as (node, ex):
        got = []
        node.create_subscription(JointState, "/human/joint_states", got.append, 1000)
        # The recording kept the replay's offered sensor-data QoS; replay it reliable so that the
        # count below is exact on a busy machine.
        play = Proc("bag_replay", out, "--topics", "/human/joint_states", "--wait-for-subscribers", "20",
                    "--reliability", "reliable", env=installed_env)
        try:
            assert spin_until(ex, lambda: play.popen.poll() is not None, 60.0)
            spin_until(ex, lambda: len(got) >= len(d.opponent_times), 2.0)
            assert play.popen.returncode == 0
            assert len(got) == len(d.opponent_times)
        finally:
            play.stop()


def _write_bag(path, n, flush_every=None):
    from interaction_learning.bagio import typestore
    from interaction_learning.recording import CrashSafeWriter
    ts = typestore()
    w = CrashSafeWriter(path)
    w.open()
    c = w.add_connection("/x", "std_msgs/msg/String", typestore=ts)
    S = ts.types["std_msgs/msg/String"]
    for i in range(n):
        w.write(c, 10 ** 9 + i, ts.serialize_cdr(S(data=f"m{i}"), "std_msgs/msg/String"))
        if flush_every and (i + 1) % flush_every == 0:
            w.flush()
    return w


def test_bag_reindex_repairs_a_torn_recording(tmp_path):
    """Killed in the middle of writing a chunk: readers refuse the file; bag_reindex keeps the
    complete chunks and rewrites the MCAP and metadata.yaml, and is a no-op on a good bag."""
    from rosbags.rosbag2 import Reader
    w = _write_bag(tmp_path / "b", 300, flush_every=100)
    w.storage.bio.flush()
    shutil.copytree(tmp_path / "b", tmp_path / "torn")
    w.close()
    mcap = tmp_path / "torn" / "b.mcap"
    # A torn third chunk: the provisional end is gone, half a chunk record is there.
    size = mcap.stat().st_size
    with open(mcap, "r+b") as f:
        f.truncate(size - 37 - 13)                  # drop the provisional Footer + DataEnd
        f.seek(0, 2)
        f.write(b"\x06" + (5000).to_bytes(8, "little") + b"\x00" * 100)   # torn chunk
    with pytest.raises(Exception, match="magic"):
        with Reader(tmp_path / "torn") as r:
            list(r.messages())
    exe = executable("interaction_learning", "bag_reindex")
    res = subprocess.run([exe, str(tmp_path / "torn")], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "300 messages" in res.stdout and "torn tail" in res.stdout
    with Reader(tmp_path / "torn") as r:
        assert [c.msgcount for c in r.connections] == [300]
        assert len(list(r.messages())) == 300
    res = subprocess.run([exe, str(tmp_path / "b")], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and "300 messages" in res.stdout and "torn" not in res.stdout
    # Not a bag: one clear line, exit 2.
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk.mcap").write_bytes(b"\x00" * 10)
    res = subprocess.run([exe, str(tmp_path / "junk")], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "not an MCAP file" in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_a_kill_between_chunk_and_metadata_leaves_a_bag_whose_counts_agree(tmp_path, monkeypatch):
    """The window the SIGKILL test can hit under load, made deterministic: the chunk is on disk,
    metadata.yaml is still the previous flush's. While the writer lives, readers leave the bag
    alone; once it is gone (its lock with it), bag_reader reindexes it: counts == messages."""
    from rosbags.rosbag2 import Reader
    from interaction_learning import recording
    from interaction_learning.bagio import bag_reader, typestore
    from interaction_learning.recording import settle
    w = _write_bag(tmp_path / "b", 150, flush_every=100)      # 100 flushed, 50 pending
    assert settle(tmp_path / "b", typestore()) is False                    # live: the writer holds the lock
    monkeypatch.setattr(recording, "_write_metadata_yaml", lambda writer: None)
    w.flush()                                                 # the chunk lands, the metadata not
    with Reader(tmp_path / "b") as r:                         # what a plain reader saw
        assert [c.msgcount for c in r.connections] == [100]
        assert len(list(r.messages())) == 150
    monkeypatch.undo()
    w.storage.bio.close()                                     # the process dies: the lock goes
    with bag_reader(tmp_path / "b") as r:
        assert [c.msgcount for c in r.connections] == [150]
        assert len(list(r.messages())) == 150
    assert settle(tmp_path / "b", typestore()) is False                    # closed now: nothing more to do
