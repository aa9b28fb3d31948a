"""`rowpilot bench`: run a scenario on the virtual CAN bench and report what happened."""

from __future__ import annotations

import argparse
import json
import sys

from firmware.errors import ConfigError
from tools.bench.bench_runner import BenchRun, run_bench
from tools.bench.scenario_schema import ScenarioConfig, with_seed
from tools.bench.scenarios import load_scenario, load_scenario_file

EXIT_OK = 0
EXIT_FAILED = 1


def scenario_from_arguments(arguments: argparse.Namespace) -> ScenarioConfig:
    if arguments.field and arguments.scenario:
        raise ConfigError("give either --scenario or --field, not both")
    scenario = (load_scenario_file(arguments.field) if arguments.field
                else load_scenario(arguments.scenario or "seed"))
    if arguments.seed is not None:
        scenario = with_seed(scenario, arguments.seed)
    if arguments.duration:
        import dataclasses

        scenario = dataclasses.replace(scenario, bench=dataclasses.replace(
            scenario.bench, max_sim_time_s=arguments.duration))
    return scenario


def _progress(now: float, run: BenchRun) -> None:
    record = run.status.record
    from firmware.nav_state import NavState

    state = NavState(record.nav_state).name if record.nav_state < len(NavState) else "?"
    sys.stderr.write(f"\r  t = {now:6.1f} s  state {state:<17} corridors {record.row_index}  ")
    sys.stderr.flush()


def summary_table(metrics: dict[str, object]) -> str:
    width = max(len(key) for key in metrics)
    lines = []
    for key, value in metrics.items():
        shown = f"{value:.4f}" if isinstance(value, float) else str(value)
        lines.append(f"  {key:<{width}}  {shown}")
    return "\n".join(lines)


def run_bench_command(arguments: argparse.Namespace) -> int:
    scenario = scenario_from_arguments(arguments)
    if arguments.hub:
        from tools.bench.hub_peers import run_peers_on_hub

        return run_peers_on_hub(scenario, arguments)
    name = arguments.field or arguments.scenario or "seed"
    # One line rewritten in place on a terminal; nothing in logs and pipes.
    progress = None if arguments.quiet or not sys.stderr.isatty() else _progress
    result = run_bench(scenario, log_path=arguments.log, realtime=arguments.realtime,
                       progress=progress)
    if progress is not None:
        sys.stderr.write("\n")
    metrics = result.metrics.as_dict()
    print(f"rowpilot bench: {name}")
    print(summary_table(metrics))
    if arguments.json:
        with open(arguments.json, "w", encoding="utf-8") as output:
            json.dump(metrics, output, indent=2)
            output.write("\n")
    if arguments.plot:
        from tools.bench.bench_plot import plot_bench

        plot_bench(result, arguments.plot, title=f"rowpilot bench: {name}")
    success = (result.metrics.corridors_completed >= result.metrics.corridors_expected
               and result.metrics.plant_contacts == 0)
    return EXIT_OK if success else EXIT_FAILED
