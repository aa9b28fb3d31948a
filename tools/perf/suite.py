"""The performance suite: every figure of issue 7 measured against its anchor, side by side.

Groups run one after the other in one process (the process figures spawn their own
``rowpilot run``); inside a group the figure and its anchor alternate run by run, so a
shared machine's load hits both alike. ``quick`` shrinks every size to prove the code runs.
"""

from __future__ import annotations

import importlib
import logging
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from tools.perf.measurement import Measurement

# group name -> module with ``measure(runs, quick)``, in the order of the table
GROUPS: dict[str, str] = {
    "fuzzy": "tools.perf.fuzzy_figures",
    "decode": "tools.perf.decode_figures",
    "cycle": "tools.perf.cycle_figures",
    "replay": "tools.perf.replay_figures",
    "bench": "tools.perf.bench_figures",
    "loop": "tools.perf.loop_lateness",
    "startup": "tools.perf.startup",
    "memory": "tools.perf.resident_memory",
}
FIGURE_ORDER = (
    "fuzzy_speedup_vs_skfuzzy", "fuzzy_max_abs_error", "decode_ratio_vs_cantools",
    "cycle_cost_ratio_vs_raw_io", "cycle_cost_us_p50", "cycle_cost_us_p99",
    "replay_x_realtime", "replay_ratio_vs_logreader", "bench_speed_x_realtime",
    "loop_lateness_p99_ratio_vs_bare_loop", "loop_lateness_p99_us", "allocations_per_cycle",
    "startup_ratio_vs_import_deps", "rss_mb",
)
MINIMUM_FULL_RUNS = 5


@dataclass(slots=True)
class SuiteResult:
    measurements: list[Measurement]
    machine: dict[str, Any]
    runs: int
    quick: bool
    seconds: float
    group_seconds: dict[str, float]

    def ordered(self) -> list[Measurement]:
        rank = {name: index for index, name in enumerate(FIGURE_ORDER)}
        return sorted(self.measurements, key=lambda item: rank.get(item.name, len(rank)))


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _load_average() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def machine_description() -> dict[str, Any]:
    import can
    import cantools
    import numpy

    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count() or 0,
        "machine": platform.machine(),
        "python": platform.python_version(),
        "python_can": can.__version__,
        "cantools": cantools.__version__,
        "numpy": numpy.__version__,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_average_start": round(_load_average(), 2),
    }


def select_groups(only: Sequence[str] | None) -> list[str]:
    if not only:
        return list(GROUPS)
    unknown = [name for name in only if name not in GROUPS]
    if unknown:
        raise ValueError(f"unknown group {', '.join(unknown)} (groups: {', '.join(GROUPS)})")
    return [name for name in GROUPS if name in only]


def run_suite(runs: int, quick: bool, only: Sequence[str] | None = None,
              progress: Callable[[str], None] | None = None) -> SuiteResult:
    groups = select_groups(only)
    machine = machine_description()
    # The runtime logs faults it raises; a benchmark's short runs end in such faults.
    logging.getLogger("rowpilot").setLevel(logging.ERROR)
    measurements: list[Measurement] = []
    group_seconds: dict[str, float] = {}
    started = time.perf_counter()
    for group in groups:
        if progress is not None:
            progress(group)
        module = importlib.import_module(GROUPS[group])
        measure: Callable[[int, bool], list[Measurement]] = module.measure
        group_started = time.perf_counter()
        measurements.extend(measure(runs, quick))
        group_seconds[group] = time.perf_counter() - group_started
    machine["load_average_end"] = round(_load_average(), 2)
    return SuiteResult(measurements, machine, runs, quick, time.perf_counter() - started,
                       group_seconds)
