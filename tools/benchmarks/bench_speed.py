"""Speed of the virtual CAN bench: simulated time over wall time on a scenario.

Runs the scenario ``--runs`` times (a fresh ``BenchRun`` each time, same seed, so every run
simulates the same thing) and prints the simulated time, the wall time of the event loop
(``wall_time_s`` of the metrics) and the real-time factor, best and median. With
``--breakdown`` one more run times each component with ``perf_counter`` wrappers (a few
hundred nanoseconds of overhead per wrapped call, so that run is a little slower):
inclusive times, a component's children are listed under it.

Run with ``python -m tools.benchmarks.bench_speed [--scenario seed] [--runs 5]
[--breakdown]``; figures go to ``docs/perf/bench_speed.md``.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time
from collections.abc import Callable
from typing import Any

from tools.bench.bench_runner import BenchRun
from tools.bench.scenario_schema import ScenarioConfig
from tools.bench.scenarios import load_scenario, load_scenario_file

TARGET_FACTOR = 50.0  # issue 5: at least 50× faster than real time on `seed`


def _scenario(name: str | None, path: str | None) -> ScenarioConfig:
    return load_scenario_file(path) if path else load_scenario(name or "seed")


def timed_runs(scenario: ScenarioConfig, runs: int) -> list[tuple[float, float, float]]:
    """(simulated s, wall s, process CPU s) of each run (the event loop, as ``wall_time_s``).

    CPU time is what the run costs on an idle machine; wall time also counts the time the
    process waited for a core (other jobs on the build machine)."""
    results = []
    for _ in range(runs):
        gc.collect()
        bench = BenchRun(scenario)
        start, cpu_start = time.perf_counter(), time.process_time()
        result = bench.run()
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        results.append((result.metrics.sim_time_s, wall, cpu))
    return results


class _Clock:
    """Accumulated seconds and calls per component name."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}

    def wrap(self, name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        self.seconds[name] = 0.0
        self.calls[name] = 0
        seconds = self.seconds
        calls = self.calls
        counter = time.perf_counter

        def timed(*arguments: Any, **keywords: Any) -> Any:
            start = counter()
            try:
                return function(*arguments, **keywords)
            finally:
                seconds[name] += counter() - start
                calls[name] += 1

        return timed


# (name, indentation level) in print order; names are wrapped in ``breakdown``.
_LAYOUT = (
    ("runtime.cycle", 0),
    ("runtime bus send (copy to the peer bus)", 1),
    ("runtime bus recv", 1),
    ("perception emulator cycle", 0),
    ("lidar scan", 1),
    ("line finder", 1),
    ("peer bus send (copy to the runtime bus)", 0),
    ("peer bus recv + motor/status decoders", 0),
    ("metrics (contacts + clearance)", 0),
    ("robot advance", 0),
    ("motor emulator status", 0),
)


def breakdown(scenario: ScenarioConfig) -> tuple[float, float, list[str]]:
    """One instrumented run: (simulated s, wall s, table rows)."""
    gc.collect()
    bench = BenchRun(scenario)
    clock = _Clock()
    runtime_bus = bench.port.bus
    assert runtime_bus is not None
    runtime_bus.send = clock.wrap(_LAYOUT[1][0], runtime_bus.send)  # type: ignore[method-assign]
    runtime_bus.recv = clock.wrap(_LAYOUT[2][0], runtime_bus.recv)  # type: ignore[method-assign]
    bench.runtime.cycle = clock.wrap(_LAYOUT[0][0], bench.runtime.cycle)  # type: ignore[method-assign]
    perception = bench.perception
    perception.cycle_messages = clock.wrap(  # type: ignore[method-assign]
        _LAYOUT[3][0], perception.cycle_messages)
    perception.lidar.scan = clock.wrap(_LAYOUT[4][0], perception.lidar.scan)  # type: ignore[method-assign]
    perception.finder.find = clock.wrap(_LAYOUT[5][0], perception.finder.find)  # type: ignore[method-assign]
    bench.peer_bus.send = clock.wrap(_LAYOUT[6][0], bench.peer_bus.send)  # type: ignore[method-assign]
    bench._collect_outputs = clock.wrap(_LAYOUT[7][0], bench._collect_outputs)  # type: ignore[method-assign]
    bench.metrics.update = clock.wrap(_LAYOUT[8][0], bench.metrics.update)  # type: ignore[method-assign]
    bench.robot.advance = clock.wrap(_LAYOUT[9][0], bench.robot.advance)  # type: ignore[method-assign]
    bench.motor.status_message = clock.wrap(  # type: ignore[method-assign]
        _LAYOUT[10][0], bench.motor.status_message)
    start = time.perf_counter()
    result = bench.run()
    wall = time.perf_counter() - start
    sim = result.metrics.sim_time_s
    rows = []
    top_level = 0.0
    for name, level in _LAYOUT:
        seconds = clock.seconds[name]
        if level == 0:
            top_level += seconds
        label = ("    " * level) + name
        rows.append(f"| {label} | {clock.calls[name]} | {seconds * 1e6 / max(clock.calls[name], 1):.1f}"
                    f" | {seconds * 1000 / sim:.2f} | {100 * seconds / wall:.0f} % |")
    rest = wall - top_level
    rows.append(f"| event loop and the rest | | | {rest * 1000 / sim:.2f} | {100 * rest / wall:.0f} % |")
    return sim, wall, rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="seed", help="built-in scenario name")
    parser.add_argument("--field", help="a scenario file instead of a built-in name")
    parser.add_argument("--runs", type=int, default=5, help="timed runs (best and median)")
    parser.add_argument("--breakdown", action="store_true",
                        help="one more, instrumented run with the time per component")
    options = parser.parse_args(argv)
    scenario = _scenario(options.scenario, options.field)
    results = timed_runs(scenario, options.runs)
    simulated = results[0][0]
    print(f"scenario {options.field or options.scenario}: {simulated:.2f} s simulated, "
          f"{options.runs} runs")
    for label, column in (("wall", 1), ("CPU", 2)):
        times = [result[column] for result in results]
        best, median = min(times), statistics.median(times)
        print(f"{label:>4} time {best:6.3f} s best {median:6.3f} s median   real-time factor "
              f"{simulated / best:5.1f}x best {simulated / median:5.1f}x median "
              f"(target {TARGET_FACTOR:.0f}x)")
    if options.breakdown:
        sim, wall, rows = breakdown(scenario)
        print(f"\nbreakdown (instrumented run: {wall:.3f} s wall, {sim / wall:.1f}x)")
        print("| component | calls | µs per call | ms per simulated s | share of wall |")
        print("|---|---:|---:|---:|---:|")
        for row in rows:
            print(row)


if __name__ == "__main__":
    main()
