"""Files and stamps (issue 13, defect 7): ~/snapshot never follows a symlink nor overwrites an
earlier snapshot after a restart; a killed writer leaves no .tmp-* files; a frame stamped 1 s in
the future does not blind ingestion."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from conftest import MARTIAL_ARTS, driver_and_executor, spin_until
from interaction_learning import skeleton as sk
from interaction_learning.ingest import FrameRejected, SkeletonIngestor


def test_snapshot_takes_a_new_name_and_never_writes_through_a_symlink(ros_context, tmp_path):
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger
    from nao_sim_bridge.nodes.nao_sim import NaoSimNode
    snaps = tmp_path / "snaps"
    snaps.mkdir()
    earlier = snaps / "nao_0000.png"
    earlier.write_bytes(b"an earlier run's snapshot")
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    os.symlink(victim, snaps / "nao_0002.png")            # planted where a later number goes
    node = NaoSimNode(context=ros_context, parameter_overrides=[
        Parameter("floating", value=False), Parameter("realtime", value=False),
        Parameter("snapshot_dir", value=str(snaps)), Parameter("snapshot_width", value=64),
        Parameter("snapshot_height", value=48)])
    with driver_and_executor(ros_context, node, name="snap_driver") as (test, ex):
        cli = test.create_client(Trigger, "/nao_sim/snapshot")
        assert spin_until(ex, cli.service_is_ready, 10.0)
        paths = []
        for _ in range(2):
            fut = cli.call_async(Trigger.Request())
            assert spin_until(ex, fut.done, 20.0) and fut.result().success, fut.result().message
            paths.append(fut.result().message)
    assert earlier.read_bytes() == b"an earlier run's snapshot"
    assert victim.read_text() == "precious" and os.path.islink(snaps / "nao_0002.png")
    # Numbers after every name already there (the planted link included), none reused.
    assert [os.path.basename(p) for p in paths] == ["nao_0003.png", "nao_0004.png"]
    for p in paths:
        assert not os.path.islink(p) and open(p, "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def test_create_new_file_refuses_links_and_existing_files(tmp_path):
    from interaction_learning.atomic import create_new_file
    victim = tmp_path / "victim"
    victim.write_text("precious")
    os.symlink(victim, tmp_path / "link")
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    for name in ("link", "dangling", "victim"):
        with pytest.raises(FileExistsError):
            create_new_file(tmp_path / name)
    assert victim.read_text() == "precious" and not (tmp_path / "nowhere").exists()
    with create_new_file(tmp_path / "new") as f:
        f.write(b"ok")
    assert (tmp_path / "new").read_bytes() == b"ok"


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_write_removes_the_temporaries_of_killed_writers(tmp_path):
    from interaction_learning.atomic import atomic_write
    dead = tmp_path / f".tmp-{_dead_pid()}-abcd.npz"
    live = tmp_path / f".tmp-{os.getppid()}-efgh.npz"        # a writer still running: kept
    legacy = tmp_path / ".tmp-oldformat.npz"                  # no pid, hours old: stale
    for f in (dead, live, legacy):
        f.write_bytes(b"half a model")
    os.utime(legacy, (time.time() - 7200, time.time() - 7200))
    atomic_write(tmp_path / "m.npz", lambda f: f.write(b"model"), suffix=".npz")
    assert (tmp_path / "m.npz").read_bytes() == b"model"
    assert not dead.exists() and not legacy.exists() and live.exists()


def test_save_library_leaves_no_temporaries_of_a_killed_training(tmp_path):
    """The model writer used by train: stale temporaries of a training killed with SIGKILL
    vanish at the next save."""
    from interaction_learning.dataset import load_training_set
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import save_library
    from conftest import MARTIAL_ARTS
    stale = tmp_path / f".tmp-{_dead_pid()}-x1y2.npz"
    stale.write_bytes(b"PK\x03\x04 torn")
    data = load_training_set(labelled=[("k", MARTIAL_ARTS / "kick_left_low_00")])
    lib = InteractionLibrary("pm_im", n_states=3, n_iter=2).fit(data.demos)
    save_library(tmp_path / "m.npz", lib, sk.ANGLE_NAMES, sk.ANGLE_NAMES, 10.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]


@pytest.mark.parametrize("inherited", ["default", "ignored"])
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_write_leaves_no_temporary(tmp_path, sig, inherited):
    """SIGINT / SIGTERM mid-write: the writer exits non-zero and leaves no temporary, whether
    the process inherited the signal's default disposition or an ignored one (a background job
    of a script): :func:`cleanup_on_signals` installs the handlers it relies on. The test sets
    the child's inherited disposition itself, so it does not depend on how pytest was started."""
    from ros_helpers import started_with
    expect = "(signal.SIG_IGN, signal.SIG_IGN)" if inherited == "ignored" else \
        "(signal.default_int_handler, signal.SIG_DFL)"
    script = textwrap.dedent(f"""
        import signal, time
        inherited = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
        assert inherited == {expect}, inherited
        from interaction_learning.atomic import atomic_write, cleanup_on_signals
        cleanup_on_signals()
        def slow(f):
            f.write(b"x" * 1000)
            print("writing", flush=True)
            time.sleep(30)
        atomic_write({str(tmp_path / 'm.npz')!r}, slow, suffix=".npz")
    """)
    cmd = started_with([sys.executable, "-c", script], "SIG_IGN" if inherited == "ignored" else "SIG_DFL")
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline().strip()
    assert line == "writing", (line, p.poll() is not None and p.stderr.read())
    assert any(n.startswith(".tmp-") for n in os.listdir(tmp_path))
    p.send_signal(sig)
    p.wait(timeout=20)
    assert p.returncode != 0
    assert os.listdir(tmp_path) == [], os.listdir(tmp_path)


NAMES = sk.kinect_angle_names(2)
T0 = 1_750_000_000 * 10 ** 9
PERIOD = 33_333_333


def test_a_frame_stamped_one_second_ahead_does_not_blind_ingestion():
    ing = SkeletonIngestor(rate=10.0)
    rng = np.random.default_rng(0)
    vals = np.cumsum(rng.normal(0, 0.01, size=(90, 54)), axis=0)
    latency = 5_000_000                                       # arrival 5 ms after the stamp
    rejected, outputs = [], []
    for k in range(90):
        stamp = T0 + k * PERIOD
        now = stamp + latency
        if k == 30:
            stamp += 1_000_000_000                              # one frame 1 s in the future
        try:
            outputs += [t for t, _ in ing.push(NAMES, vals[k], stamp, now)]
        except FrameRejected as exc:
            rejected.append((k, exc.reason))
    assert rejected == [], rejected
    # The stream goes on at 10 Hz right after the outlier (the outlier's own posture aside).
    normal = [t for t in outputs if t != T0 + 30 * PERIOD + 1_000_000_000]
    after = [t for t in normal if t > T0 + 30 * PERIOD]
    assert len(after) >= 18 and np.all(np.diff(after) == 3 * PERIOD)


def test_a_late_stale_frame_is_still_refused():
    ing = SkeletonIngestor(rate=10.0)
    v = np.zeros(54)
    for k in range(10):
        ing.push(NAMES, v, T0 + k * PERIOD, T0 + k * PERIOD + 5_000_000)
    # A frame from 0.2 s ago arrives now: its stamp lags the stream; it is the bad one.
    with pytest.raises(FrameRejected) as exc:
        ing.push(NAMES, v, T0 + 3 * PERIOD, T0 + 10 * PERIOD + 5_000_000)
    assert exc.value.reason == "stamp_order"
    assert len(ing.push(NAMES, v, T0 + 10 * PERIOD, T0 + 10 * PERIOD + 5_000_000)) <= 1
