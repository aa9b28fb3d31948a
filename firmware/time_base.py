"""The time base shared by the bench and the replay (SPEC §2a), in whole microseconds.

Control cycle k runs at t0 + k·period and consumes every frame stamped at or before it.
Working in integer microseconds (the resolution of a candump log) makes "at or before"
exact: a frame logged at a cycle's time is consumed by that cycle, never by the next.
"""

from __future__ import annotations

MICROSECONDS = 1_000_000


def to_microseconds(seconds: float) -> int:
    return round(seconds * MICROSECONDS)


def cycle_time_us(start_us: int, index: int, rate_hz: float) -> int:
    """Time of cycle ``index`` of a source at ``rate_hz`` that started at ``start_us`` (no drift)."""
    return start_us + round(index * MICROSECONDS / rate_hz)
