"""The process figures run (quick sizes) and report what the suite expects; no time asserted.

Loop lateness, start-up to READY and resident memory each spawn real processes (the hub
with the peers' traffic, `rowpilot run`); a run that did not drive a clean pass, never
sent READY=1 or never reached its cycles raises instead of returning figures.
"""

from __future__ import annotations

import math

import pytest

from tools.perf import loop_lateness, resident_memory, startup
from tools.perf.measurement import Measurement


def check(measurements: list[Measurement], expected: dict[str, str], runs: int) -> None:
    assert [measurement.name for measurement in measurements] == list(expected)
    for measurement in measurements:
        assert measurement.unit == expected[measurement.name]
        assert len(measurement.values) == runs
        assert all(math.isfinite(value) and value > 0.0 for value in measurement.values)
        assert measurement.minimum <= measurement.median <= measurement.maximum
        assert measurement.command.startswith("python -m tools.perf.")
        assert measurement.anchor
        for value in measurement.details.values():
            assert isinstance(value, str) or math.isfinite(value)


def test_loop_lateness_quick() -> None:
    measurements = loop_lateness.measure(runs=1, quick=True)
    check(measurements, {"loop_lateness_p99_ratio_vs_bare_loop": "ratio",
                         "loop_lateness_p99_us": "µs"}, runs=1)
    assert measurements[0].goal.direction == "at_most" and measurements[0].goal.value == 1.2
    assert measurements[0].details["window_s"] == loop_lateness.QUICK_WINDOW_S
    assert measurements[0].details["frames_per_real_cycle"] > 1.0  # the peers' traffic came


def test_startup_quick() -> None:
    measurements = startup.measure(runs=1, quick=True)
    check(measurements, {"startup_ratio_vs_import_deps": "ratio"}, runs=1)
    assert measurements[0].goal.value == 1.3
    assert str(measurements[0].details["fuzzy_cache"]).startswith("warm")


def test_resident_memory_quick() -> None:
    measurements = resident_memory.measure(runs=1, quick=True)
    check(measurements, {"rss_mb": "MB"}, runs=1)
    assert measurements[0].goal.holds(measurements[0].median) is None  # report only
    assert measurements[0].details["cycles"] == resident_memory.QUICK_CYCLES


@pytest.mark.parametrize("values, share, expected", [
    ([3.0, 1.0, 2.0], 0.5, 2.0), ([float(value) for value in range(1, 101)], 0.99, 99.0),
    ([5.0], 0.99, 5.0)])
def test_nearest_rank_percentile(values: list[float], share: float, expected: float) -> None:
    assert loop_lateness.percentile(values, share) == expected
