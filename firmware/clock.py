"""Injected clocks: the same loop runs on the monotonic clock or in simulated time."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Seconds on this clock's time base."""
        ...

    def sleep_until(self, deadline: float) -> None:
        """Return at (or after) ``deadline``."""
        ...


class MonotonicClock:
    """The service clock: ``time.monotonic`` and a real sleep."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, deadline: float) -> None:
        remaining = deadline - time.monotonic()
        if remaining > 0.0:
            time.sleep(remaining)


class SimulatedClock:
    """Simulated time: sleeping jumps to the deadline, so a run is as fast as the CPU."""

    __slots__ = ("time",)

    def __init__(self, start: float = 0.0) -> None:
        self.time = start

    def now(self) -> float:
        return self.time

    def sleep_until(self, deadline: float) -> None:
        if deadline > self.time:
            self.time = deadline

    def advance(self, seconds: float) -> None:
        self.time += seconds
