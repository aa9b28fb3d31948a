"""Simulated seconds per wall second of the bench on the ``seed`` scenario.

Each run is a fresh ``BenchRun`` with the same seed (the same simulation every time); the
figure is simulated time over the wall time of its event loop. Quick runs stop after a few
simulated seconds.
"""

from __future__ import annotations

import dataclasses
import gc
import time

from tools.bench.bench_runner import BenchRun
from tools.bench.scenarios import load_scenario
from tools.perf.measurement import Goal, Measurement

QUICK_SIMULATED_S = 3.0


def measure(runs: int, quick: bool) -> list[Measurement]:
    scenario = load_scenario("seed")
    if quick:
        scenario = dataclasses.replace(scenario, bench=dataclasses.replace(
            scenario.bench, max_sim_time_s=QUICK_SIMULATED_S))
    factors: list[float] = []
    cpu_factors: list[float] = []
    simulated = 0.0
    for _ in range(runs):
        gc.collect()
        bench = BenchRun(scenario)
        started, cpu_started = time.perf_counter(), time.process_time()
        result = bench.run()
        wall, cpu = time.perf_counter() - started, time.process_time() - cpu_started
        simulated = result.metrics.sim_time_s
        factors.append(simulated / wall)
        cpu_factors.append(simulated / cpu)
    return [Measurement(
        "bench_speed_x_realtime", tuple(factors), "×", Goal("at_least", 50.0),
        f"simulated time of the seed scenario ({simulated:.1f} s)", "rowpilot perf --only bench",
        {"simulated_s": simulated, "cpu_factor_median": sorted(cpu_factors)[len(cpu_factors) // 2]})]
