"""The garbage collector and a long-running node process. No rclpy, no numpy."""
from __future__ import annotations

__all__ = ["freeze_startup_heap"]


def freeze_startup_heap() -> int:
    """Collect once, then move every object alive now (modules, the robot model, the loaded
    interaction model) out of the cyclic garbage collector's reach (``gc.freeze``).

    Why: a node process holds tens of thousands of tracked objects after start-up, and each full
    (oldest generation) collection walks all of them, milliseconds that land on one message as
    its latency tail. Afterwards a full collection walks only what was allocated since. Objects
    frozen here are never freed by the collector (reference counting still frees them); call it
    once a process has built its long-lived state. Returns the number of objects frozen."""
    import gc
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
