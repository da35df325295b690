"""Stamps: integer nanoseconds inside the code (float seconds at epoch scale only resolve
~0.2 us), converted at the message boundary. No rclpy at import."""
from __future__ import annotations

import math

__all__ = ["NS_PER_S", "stamp_to_ns", "ns_to_stamp", "seconds_to_stamp", "seconds_to_ns",
           "ns_to_seconds", "duration_msg"]

# -- stamps ---------------------------------------------------------------------------------------
NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time (or anything with sec/nanosec) -> integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int, cls):
    """Integer nanoseconds -> an instance of the Time class ``cls`` (message or rosbags type)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return cls(sec=sec, nanosec=nanosec)


def seconds_to_stamp(seconds: float, cls):
    """Float seconds (e.g. epoch times of generated bags) -> Time class ``cls``, splitting off
    the whole seconds first so the nanoseconds keep their precision at epoch scale."""
    sec = math.floor(seconds)
    nanosec = int(round((seconds - sec) * NS_PER_S))
    if nanosec >= NS_PER_S:
        sec, nanosec = sec + 1, nanosec - NS_PER_S
    return cls(sec=sec, nanosec=nanosec)


def seconds_to_ns(seconds: float) -> int:
    return int(round(float(seconds) * NS_PER_S))


def ns_to_seconds(ns) -> float:
    return ns * 1e-9


def duration_msg(seconds: float):
    """builtin_interfaces/Duration of ``seconds`` (>= 0)."""
    from builtin_interfaces.msg import Duration
    return ns_to_stamp(max(seconds_to_ns(seconds), 0), Duration)
