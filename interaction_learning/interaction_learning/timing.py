"""Small timing and table helpers shared by ``benchmark`` and the algorithms' speed studies
(plain Python and numpy, no rclpy)."""
from __future__ import annotations

import time

from interaction_ros.heap import freeze_startup_heap  # re-exported: its home is the ROS layer

__all__ = ["median_ms", "percentiles_ms", "median_over", "cell", "freeze_startup_heap"]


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
