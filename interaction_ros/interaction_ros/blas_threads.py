"""Pin the math libraries' thread pools before numpy loads: import this module first.

Every node and command-line tool of the project imports it as its first import (``from
interaction_ros import blas_threads``), so OpenBLAS/MKL/OpenMP start with one thread per
process. Unpinned, OpenBLAS starts one thread per core in every process: the nodes' small
matrix-vector products then pay for thread hand-offs and the processes fight over the cores
(the CPU per message it costs: doc/speed.md).

Configuration (environment, read once when this module is first imported):

* ``INTERACTION_LEARNING_BLAS_THREADS`` (default 1): threads for every math library;
* a library's own variable (``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``,
  ...) set by the user wins for that library.

When numpy was already imported (e.g. this module is imported late in an interactive session)
the environment comes too late; then ``threadpoolctl`` (if installed) limits the loaded
libraries at run time. ``measured()`` reports the threads the loaded BLAS really uses.

This module imports no numpy (it must run before it).
"""
from __future__ import annotations

import os
import sys

__all__ = ["ENV", "LIBRARY_VARS", "requested_threads", "pin", "measured", "describe"]

ENV = "INTERACTION_LEARNING_BLAS_THREADS"
LIBRARY_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def requested_threads() -> int:
    """The thread count asked for by ``INTERACTION_LEARNING_BLAS_THREADS`` (default 1)."""
    raw = os.environ.get(ENV, "1").strip()
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise SystemExit(f"error: environment variable {ENV}={raw!r} must be a positive integer "
                         f"(threads of the math libraries per process)")
    return n


def pin(threads: int | None = None) -> int:
    """Set the libraries' variables (unless the user set them) and, if numpy is loaded already,
    limit the loaded libraries with threadpoolctl. Returns the thread count asked for."""
    n = requested_threads() if threads is None else int(threads)
    for var in LIBRARY_VARS:
        os.environ.setdefault(var, str(n))
    if "numpy" in sys.modules:   # too late for the environment: limit at run time if we can
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            pass
        else:
            threadpool_limits(limits=n)
    return n


def measured() -> dict:
    """Threads the process's BLAS really uses: ``{"threads": int or None, "source": str,
    "library": str}``, from threadpoolctl if installed, else from OpenBLAS itself (found through
    numpy's build configuration), else the environment."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        threadpool_info = None
    if threadpool_info is not None:
        import numpy  # noqa: F401  (so that its BLAS is loaded and listed)
        blas = [i for i in threadpool_info() if i.get("user_api") == "blas"]
        if blas:
            return {"threads": int(max(i["num_threads"] for i in blas)), "source": "threadpoolctl",
                    "library": ", ".join(sorted({f"{i['internal_api']} {i.get('version') or ''}".strip()
                                                 for i in blas}))}
    threads, library = _openblas_from_numpy_config()
    if threads is not None:
        return {"threads": threads, "source": "numpy config + OpenBLAS", "library": library}
    env = os.environ.get("OPENBLAS_NUM_THREADS") or os.environ.get("OMP_NUM_THREADS")
    return {"threads": int(env) if env and env.isdigit() else None, "source": "environment",
            "library": library or "unknown"}


def _openblas_from_numpy_config():
    """Ask the OpenBLAS that numpy was built with (numpy's show_config data) for its threads."""
    import ctypes
    import glob
    try:
        import numpy
        cfg = numpy.show_config(mode="dicts")["Build Dependencies"]["blas"]
    except Exception:  # old numpy or no such section
        return None, None
    name = str(cfg.get("name", ""))
    if "openblas" not in name.lower():
        return None, name or None
    libdirs = [str(cfg.get("lib directory", ""))]
    libdirs.append(os.path.join(os.path.dirname(os.path.dirname(numpy.__file__)), "numpy.libs"))
    for d in libdirs:
        for path in glob.glob(os.path.join(d, "*openblas*.so*")):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for sym in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_",
                        "openblas_get_num_threads"):
                fn = getattr(lib, sym, None)
                if fn is not None:
                    fn.restype = ctypes.c_int
                    return int(fn()), f"{name} {cfg.get('version', '')}".strip()
    return None, name


def describe() -> str:
    """One line for logs: e.g. ``1 BLAS thread (openblas 0.3.31, threadpoolctl)``."""
    m = measured()
    n = m["threads"]
    count = "unknown number of BLAS threads" if n is None else f"{n} BLAS thread{'s' if n != 1 else ''}"
    return f"{count} ({m['library']}, {m['source']}; set {ENV} to change)"


pin()
