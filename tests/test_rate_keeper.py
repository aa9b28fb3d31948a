"""The rate keeper on absolute deadlines, driven by a simulated clock."""

from __future__ import annotations

import pytest

from firmware.clock import SimulatedClock
from firmware.rate_keeper import RateKeeper


class SlowClock(SimulatedClock):
    """Each sleep lands ``delay`` after the deadline: a loaded machine."""

    def __init__(self, delays: list[float]) -> None:
        super().__init__(0.0)
        self.delays = delays

    def sleep_until(self, deadline: float) -> None:
        super().sleep_until(deadline)
        self.time += self.delays.pop(0) if self.delays else 0.0


def test_deadlines_are_absolute_and_do_not_drift() -> None:
    clock = SlowClock([0.003] * 1000)
    keeper = RateKeeper(100.0, clock)
    times = [keeper.wait() for _ in range(1000)]
    assert times[0] == pytest.approx(0.01)
    assert times[-1] == pytest.approx(10.0)  # 3 ms late each cycle, yet no drift
    report = keeper.report()
    assert report.p50_s == pytest.approx(0.003)
    assert report.overruns == 0


def test_a_long_stall_skips_missed_deadlines_and_counts_overruns() -> None:
    clock = SlowClock([0.0, 0.035, 0.0])
    keeper = RateKeeper(100.0, clock)
    assert keeper.wait() == pytest.approx(0.01)
    assert keeper.wait() == pytest.approx(0.05)  # woke at 0.055: 0.02..0.04 skipped
    assert keeper.overruns == 3
    assert keeper.wait() == pytest.approx(0.06)
    assert keeper.report().max_s == pytest.approx(0.005)


def test_lag_flag_follows_the_moving_average() -> None:
    clock = SlowClock([0.006] * 20 + [0.0] * 40)
    keeper = RateKeeper(100.0, clock, lag_window_cycles=10, lag_limit_fraction=0.5)
    flags = []
    for _ in range(60):
        keeper.wait()
        flags.append(keeper.lagging)
    assert all(flags[:20])
    assert not flags[-1]


def test_percentiles_over_history() -> None:
    clock = SlowClock([0.001 * (index % 10) for index in range(100)])
    keeper = RateKeeper(100.0, clock)
    for _ in range(100):
        keeper.wait()
    report = keeper.report()
    assert report.cycles == 100
    assert report.p50_s == pytest.approx(0.004)
    assert report.p99_s == pytest.approx(0.009)


def test_invalid_rate_is_refused() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        RateKeeper(0.0, SimulatedClock())
