"""Atomic file writes that leave no temporary files behind, and exclusive new files.

:func:`atomic_write` writes to ``.tmp-<pid>-XXXX<suffix>`` in the target's folder, fsyncs, then
renames over the target: readers never see half a file. The temporary file is removed when the
write fails, on Ctrl-C, and on SIGINT/SIGTERM/SIGHUP once :func:`cleanup_on_signals` is installed; a
process killed with SIGKILL cannot clean up, so every write first removes the temporaries of
writers that are no longer running (their pid is in the name). No rclpy.
"""
from __future__ import annotations

import os
import re
import signal
import tempfile
import time

from interaction_ros.files import create_new_file  # noqa: F401  (re-exported)

__all__ = ["atomic_write", "remove_stale_temporaries", "cleanup_on_signals", "create_new_file"]

_TMP = re.compile(r"^\.tmp-(?:(\d+)-)?.*$")
_LEGACY_AGE_S = 3600.0      # temporaries without a pid (older versions): stale after an hour


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(folder, suffix: str = "") -> list:
    """Remove ``.tmp-*<suffix>`` files in ``folder`` left by writers that died; returns them."""
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    now = time.time()
    for name in names:
        m = _TMP.match(name)
        if not m or not name.endswith(suffix):
            continue
        path = os.path.join(folder, name)
        try:
            if m.group(1) is not None:
                stale = int(m.group(1)) != os.getpid() and not _alive(int(m.group(1)))
            else:
                stale = now - os.lstat(path).st_mtime > _LEGACY_AGE_S
            if stale and not os.path.isdir(path):
                os.unlink(path)
                removed.append(path)
        except OSError:
            pass
    return removed


def atomic_write(path, write, suffix: str = "") -> None:
    """Call ``write(binary file)`` on a temporary file beside ``path``, then rename it over
    ``path``. Nothing is left behind when ``write`` raises or the process is interrupted."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    remove_stale_temporaries(folder, suffix)
    fd, tmp = tempfile.mkstemp(prefix=f".tmp-{os.getpid()}-", suffix=suffix, dir=folder)
    try:
        # mkstemp creates 0600; the file is an ordinary one: 0666 less the umask (0644 usually).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _exit_on_signal(signum, frame):
    raise SystemExit(128 + signum)


def cleanup_on_signals() -> None:
    """Install the handlers the clean-up relies on, whatever dispositions the process inherited:
    SIGINT raises KeyboardInterrupt (Python's own Ctrl-C) and SIGTERM raises SystemExit, so that
    ``finally`` blocks, and :func:`atomic_write`'s clean-up, run when a tool is stopped.

    Both are installed even when the process was started with them *ignored* (a background job
    of a non-interactive shell inherits an ignored SIGINT, and Python then installs no
    KeyboardInterrupt handler): a tool that promises a clean stop on SIGINT/SIGTERM stops cleanly
    on them, as ``ros2 bag record`` (rclcpp installs its handlers unconditionally) and this
    project's nodes (``nodes.common.request_stop_on_signals``) do. A handler the program set
    itself (a Python callable) is kept. SIGHUP raises SystemExit only where it has its default
    disposition: ``nohup`` ignores it on purpose, and that is respected."""
    for sig, handler in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, _exit_on_signal)):
        if signal.getsignal(sig) in (signal.SIG_DFL, signal.SIG_IGN, None):
            signal.signal(sig, handler)
    if signal.getsignal(signal.SIGHUP) in (signal.SIG_DFL, None):
        signal.signal(signal.SIGHUP, _exit_on_signal)
