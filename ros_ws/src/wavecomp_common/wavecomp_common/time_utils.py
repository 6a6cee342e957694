"""Stamps as integer nanoseconds: the lockstep protocol compares stamps exactly."""

from __future__ import annotations

from builtin_interfaces.msg import Time

NS = 1_000_000_000


def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> int ns."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def ns_to_stamp(ns: int, stamp: Time | None = None) -> Time:
    """int ns -> builtin_interfaces/Time (fills ``stamp`` if given)."""
    stamp = stamp or Time()
    stamp.sec, stamp.nanosec = divmod(int(ns), NS)
    return stamp


def ns_to_s(ns: int) -> float:
    """int ns -> float seconds."""
    return ns / NS


def s_to_ns(s: float) -> int:
    """float seconds -> int ns (rounded to the nearest ns)."""
    return int(round(s * NS))
