"""The one launcher of node processes, as `ros2 run` starts them (main job, benchmarks, tests).

Each child runs an installed executable in its own session (process group), so stopping it
(SIGINT to the group, as Ctrl-C would, then SIGKILL after a timeout) also stops anything it
started. Output goes to a log file, is captured, or is discarded.
"""
from __future__ import annotations

import os
import signal
import subprocess

__all__ = ["executable", "Process", "ProcessGroup", "CAPTURE"]

CAPTURE = "capture"     # log= value: keep the output in memory, returned by stop()


def executable(pkg: str, name: str) -> str:
    """Path of an installed executable ``name`` of package ``pkg`` (the `ros2 run` layout)."""
    prefix = None
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
        try:
            prefix = get_package_prefix(pkg)
        except PackageNotFoundError:
            prefix = None
    except ImportError:
        pass
    if prefix is None:
        colcon = os.environ.get("COLCON_PREFIX_PATH", "").split(os.pathsep)[0] or "install"
        prefix = os.path.join(colcon, pkg)
    path = os.path.join(prefix, "lib", pkg, name)
    if not os.path.exists(path):
        raise FileNotFoundError(f"no executable {name} of package {pkg} at {path} (built? sourced "
                                f"scripts/env.sh?)")
    return path


class Process:
    """One child process of an installed executable. ``log``: a file path, :data:`CAPTURE`, or
    None (discarded). ``argv``: this command line instead (e.g. ``ros2 launch ...``; ``pkg``
    and ``args`` unused, ``name`` names it)."""

    def __init__(self, pkg: str | None, name: str, *args, env=None, log=None, argv=None):
        self.name = name
        if log == CAPTURE:
            out = subprocess.PIPE
        elif log:
            os.makedirs(os.path.dirname(os.path.abspath(log)), exist_ok=True)
            out = open(log, "w")
        else:
            out = subprocess.DEVNULL
        cmd = list(map(str, argv)) if argv is not None else [executable(pkg, name), *map(str, args)]
        self.popen = subprocess.Popen(cmd, env=env, stdout=out,
                                      stderr=subprocess.STDOUT, text=True, start_new_session=True)
        if out not in (subprocess.PIPE, subprocess.DEVNULL):
            out.close()     # the child has its own copy

    @property
    def returncode(self):
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, timeout: float = 10.0):
        """Ctrl-C the process group, SIGKILL after ``timeout`` s; returns the captured output
        (or None)."""
        p = self.popen
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGINT)
                p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
            except ProcessLookupError:
                pass
        return p.stdout.read() if p.stdout is not None else None


class ProcessGroup:
    """Named child processes; logs in ``logdir/<key>.log`` if given. A context manager that
    stops them all on exit."""

    def __init__(self, logdir: str | None = None, env=None):
        self.logdir, self.env = logdir, env
        self.procs: dict[str, Process] = {}

    def start(self, key: str, pkg: str, name: str, *args) -> Process:
        log = os.path.join(self.logdir, f"{key}.log") if self.logdir else None
        self.procs[key] = Process(pkg, name, *args, env=self.env, log=log)
        return self.procs[key]

    def stop(self, key: str, timeout: float = 15.0) -> None:
        p = self.procs.pop(key, None)
        if p is not None:
            p.stop(timeout)

    def stop_all(self, timeout: float = 15.0) -> None:
        for key in list(self.procs):
            self.stop(key, timeout)

    def check(self) -> None:
        """RuntimeError naming the processes that have exited."""
        dead = {k: p.returncode for k, p in self.procs.items() if not p.alive()}
        if dead:
            where = f" (see {self.logdir})" if self.logdir else ""
            raise RuntimeError(f"pipeline processes exited early: {dead}{where}")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop_all()
        return False
