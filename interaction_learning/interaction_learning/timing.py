"""Small timing and table helpers shared by ``benchmark`` and the algorithms' speed studies
(plain Python and numpy, no rclpy)."""
from __future__ import annotations

import time

__all__ = ["median_ms", "percentiles_ms", "median_over", "cell", "freeze_startup_heap"]


def freeze_startup_heap() -> int:
    """Collect once, then move every object alive now (modules, the robot model, the loaded
    interaction model) out of the cyclic garbage collector's reach (``gc.freeze``).

    Why: a node process holds ~44 000 tracked objects after start-up, and each full (oldest
    generation) collection walks all of them: 10 ms in the retarget process, one every few
    hundred messages, which is the p99 of the skeleton -> NAO command latency. Afterwards a
    full collection walks only what was allocated since (0.002 ms measured right after). Objects
    frozen here are never freed by the collector (reference counting still frees them); call it
    once a process has built its long-lived state. Returns the number of objects frozen."""
    import gc
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def median_ms(fn, n: int) -> float:
    """Median wall time of ``n`` calls of ``fn()``, in milliseconds."""
    import numpy as np
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts) * 1e3)


def percentiles_ms(samples) -> tuple[float, float]:
    """(median, 99th percentile) of durations in seconds, in milliseconds."""
    import numpy as np
    s = np.asarray(samples) * 1e3
    return float(np.median(s)), float(np.percentile(s, 99))


def median_over(rows, key):
    """The median of ``row[key]`` over rows that have it (None when none has): one figure of
    several ``benchmark --json`` runs."""
    import numpy as np
    vals = [r[key] for r in rows if r.get(key) is not None]
    return float(np.median(vals)) if vals else None


def cell(value, nd: int = 2) -> str:
    """A table cell: ``value`` with ``nd`` decimals, "-" for None."""
    return "-" if value is None else f"{value:.{nd}f}"
