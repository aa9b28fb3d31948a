"""Seeded bench runs of the built-in scenarios: the must-hold of issue 5.

Every run is the real runtime against the simulated peers on python-can's virtual bus, in
simulated time. The default set fits in about three minutes on two cores; the ``slow``
variant (``make bench-long``) runs 20 seeds of each scenario.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

import pytest

from tools.bench.bench_metrics import BenchMetrics
from tools.bench.bench_plot import plot_bench
from tools.bench.bench_runner import run_bench
from tools.bench.scenario_schema import with_seed
from tools.bench.scenarios import load_scenario

CROSS_TRACK_RMS_LIMIT_M = 0.05
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# Seeds per scenario in the default run (about 3 minutes on two cores).
QUICK_SEEDS = {"seed": (1, 2, 3, 4, 5, 6, 7, 8), "vineyard": (7, 1, 2, 3), "maize": (3, 1, 2)}
LONG_SEEDS = tuple(range(1, 21))

# Scenario name -> reason, for a scenario that does not hold on every seed yet (xfail).
# Maize holds since its navigation guards (tools/scenarios/maize.yaml): a farther row seen
# through a gap is no corridor row, and odometry bounds Turn Mid's intercept switch.
KNOWN_FAILING: dict[str, str] = {}
# (scenario, seed) -> reason, for single seeds of the 20-seed run that still fail.
# Vineyard seed 10 holds since end_of_row_max_jump and turn_begin_min_rotation.
KNOWN_FAILING_SEEDS: dict[tuple[str, int], str] = {}


@cache
def bench_metrics(name: str, seed: int) -> BenchMetrics:
    return run_bench(with_seed(load_scenario(name), seed)).metrics


def assert_must_hold(metrics: BenchMetrics) -> None:
    expected = metrics.corridors_expected
    assert metrics.faults == [], metrics
    assert metrics.final_state == "END", metrics
    assert metrics.corridors_completed == expected, metrics
    assert metrics.corridors_visited == list(range(expected)), metrics
    assert metrics.plant_contacts == 0, metrics
    assert metrics.cross_track_rms_m <= CROSS_TRACK_RMS_LIMIT_M, metrics


def _cases(seeds: dict[str, tuple[int, ...]]) -> list[object]:
    cases: list[object] = []
    for name, numbers in seeds.items():
        marks = [pytest.mark.xfail(reason=KNOWN_FAILING[name], strict=False)
                 ] if name in KNOWN_FAILING else []
        for seed in numbers:
            reason = KNOWN_FAILING_SEEDS.get((name, seed))
            seed_marks = [*marks, pytest.mark.xfail(reason=reason, strict=True)] if reason \
                else marks
            cases.append(pytest.param(name, seed, marks=seed_marks, id=f"{name}-{seed}"))
    return cases


@pytest.mark.parametrize(("name", "seed"), _cases(QUICK_SEEDS))
def test_every_corridor_without_contact_and_centred(name: str, seed: int) -> None:
    assert_must_hold(bench_metrics(name, seed))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "seed"),
                         _cases({name: LONG_SEEDS for name in QUICK_SEEDS}))
def test_twenty_seeds_each(name: str, seed: int) -> None:
    assert_must_hold(bench_metrics(name, seed))


def test_left_only_shuttles_between_the_first_two_corridors() -> None:
    metrics = run_bench(load_scenario("left-only")).metrics
    assert metrics.faults == [] and metrics.final_state == "END"
    assert metrics.corridors_completed == metrics.corridors_expected == 4
    assert metrics.corridors_visited == [0, 1]
    assert metrics.plant_contacts == 0


def _without_wall_time(metrics: BenchMetrics) -> dict[str, object]:
    values = metrics.as_dict()
    del values["wall_time_s"]
    return values


def test_same_seed_gives_the_same_run_and_the_same_log(tmp_path: Path) -> None:
    scenario = with_seed(load_scenario("seed"), 5)
    scenario = dataclasses.replace(scenario, bench=dataclasses.replace(
        scenario.bench, max_sim_time_s=40.0))  # the first pass and a turn
    first = run_bench(scenario, log_path=str(tmp_path / "first.log"))
    second = run_bench(scenario, log_path=str(tmp_path / "second.log"))
    assert _without_wall_time(first.metrics) == _without_wall_time(second.metrics)
    assert first.trajectory == second.trajectory
    log = (tmp_path / "first.log").read_bytes()
    assert len(log) > 100_000  # 40 s of traffic
    assert log == (tmp_path / "second.log").read_bytes()
    other = run_bench(with_seed(scenario, 6), log_path=str(tmp_path / "other.log"))
    assert (tmp_path / "other.log").read_bytes() != log  # the seed does change the run
    assert other.trajectory != first.trajectory


def test_plot_is_a_png_of_the_run(tmp_path: Path) -> None:
    scenario = load_scenario("seed")
    scenario = dataclasses.replace(scenario, bench=dataclasses.replace(
        scenario.bench, max_sim_time_s=20.0))
    result = run_bench(scenario)
    path = tmp_path / "bench.png"
    plot_bench(result, path)
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    width = int.from_bytes(data[16:20], "big")
    height = int.from_bytes(data[20:24], "big")
    assert 400 <= width <= 4000 and 300 <= height <= 4000
    assert len(data) > 20_000  # a drawn field, not an empty canvas
