"""A rate keeper on absolute deadlines that reports lateness, overruns and lag.

Deadlines are ``start + k·period``: a late cycle does not shift the ones after it (no drift).
A cycle that starts more than a whole period late skips the missed deadlines (they are
counted as overruns) instead of running a burst of catch-up cycles.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

from firmware.clock import Clock


@dataclass(slots=True, frozen=True)
class LatenessReport:
    cycles: int
    overruns: int
    p50_s: float
    p99_s: float
    max_s: float
    lagging: bool


class RateKeeper:
    def __init__(self, rate_hz: float, clock: Clock, lag_window_cycles: int = 100,
                 lag_limit_fraction: float = 0.5, history: int = 4096) -> None:
        if not 0.0 < rate_hz < math.inf:
            raise ValueError(f"rate_hz must be positive and finite, got {rate_hz}")
        self.period = 1.0 / rate_hz
        self.clock = clock
        self.cycle = 0
        self.overruns = 0
        self.max_lateness = 0.0
        self.lagging = False
        self.lateness = 0.0
        self._start = clock.now()
        self._next_index = 1  # deadline of the cycle after the first one
        self._lag_window = lag_window_cycles
        self._lag_limit = lag_limit_fraction * self.period
        self._lag_sum = 0.0
        self._lag_values = array("d", bytes(8 * lag_window_cycles))
        self._history = array("d", bytes(8 * history))

    @property
    def deadline(self) -> float:
        """Start time of the current cycle (its nominal, not its actual, time)."""
        return self._start + (self._next_index - 1) * self.period

    def wait(self) -> float:
        """Sleep until the next deadline; return that deadline (the cycle's time)."""
        deadline = self._start + self._next_index * self.period
        self.clock.sleep_until(deadline)
        late = self.clock.now() - deadline
        if late >= self.period:
            skipped = int(late // self.period)
            self.overruns += skipped
            self._next_index += skipped
            deadline += skipped * self.period
            late -= skipped * self.period
        self._next_index += 1
        self._record(late)
        return deadline

    def _record(self, late: float) -> None:
        late = max(late, 0.0)
        self.lateness = late
        if late > self.max_lateness:
            self.max_lateness = late
        slot = self.cycle % self._lag_window
        self._lag_sum += late - self._lag_values[slot]
        self._lag_values[slot] = late
        filled = min(self.cycle + 1, self._lag_window)
        self.lagging = self._lag_sum / filled > self._lag_limit
        self._history[self.cycle % len(self._history)] = late
        self.cycle += 1

    def report(self) -> LatenessReport:
        """Percentiles over the recent history (sorting a copy: not for the hot path)."""
        count = min(self.cycle, len(self._history))
        values = sorted(self._history[:count])
        return LatenessReport(
            cycles=self.cycle,
            overruns=self.overruns,
            p50_s=_percentile(values, 0.50),
            p99_s=_percentile(values, 0.99),
            max_s=self.max_lateness,
            lagging=self.lagging,
        )


def _percentile(sorted_values: list[float], share: float) -> float:
    if not sorted_values:
        return 0.0
    index = min(len(sorted_values) - 1, math.ceil(share * len(sorted_values)) - 1)
    return sorted_values[max(index, 0)]
