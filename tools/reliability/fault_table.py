"""Run every fault scenario and print the table: scenario, expected, observed, pass.

    python -m tools.reliability.fault_table [--seed N] [--json FILE] [--markdown FILE]
                                            [--only NAME ...]

Exit code 0 when every scenario passes, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from tools.reliability.fault_checks import Verdict, evaluate
from tools.reliability.fault_injection import run_with_faults
from tools.reliability.fault_scenarios import (
    DEFAULT_SEED,
    SCENARIO_NAMES,
    SCENARIOS,
    FaultScenario,
    scenario_by_name,
    scenario_config,
)


def run_scenario(scenario: FaultScenario, seed: int = DEFAULT_SEED) -> Verdict:
    """One scenario on one seed: the bench run with its injections, then the checks."""
    config = scenario_config(scenario, seed)
    started = time.perf_counter()
    result, run = run_with_faults(config, scenario.build(seed), scenario.port_filter)
    verdict = evaluate(scenario, config, result, run)
    verdict.figures["seed"] = seed
    verdict.figures["sim_time_s"] = result.metrics.sim_time_s
    verdict.figures["wall_time_s"] = round(time.perf_counter() - started, 3)
    return verdict


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_table(verdicts: Sequence[Verdict]) -> str:
    lines = ["| scenario | injected | expected | observed | pass |", "|---|---|---|---|---|"]
    for verdict in verdicts:
        lines.append(f"| {verdict.scenario} | {_cell(verdict.fault)} | {_cell(verdict.expected)}"
                     f" | {_cell(verdict.observed)} | {'yes' if verdict.passed else 'NO'} |")
    return "\n".join(lines) + "\n"


def plain_table(verdicts: Sequence[Verdict]) -> str:
    lines = []
    for verdict in verdicts:
        lines.append(f"{'PASS' if verdict.passed else 'FAIL'}  {verdict.scenario}")
        lines.append(f"      expected: {verdict.expected}")
        lines.append(f"      observed: {verdict.observed}")
    passed = sum(verdict.passed for verdict in verdicts)
    lines.append(f"{passed} of {len(verdicts)} scenarios pass")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.reliability.fault_table",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED,
                        help=f"bench seed of every scenario (default {DEFAULT_SEED})")
    parser.add_argument("--json", metavar="FILE", help="write every verdict with its figures")
    parser.add_argument("--markdown", metavar="FILE", help="write the table as Markdown")
    parser.add_argument("--only", nargs="+", metavar="NAME", choices=SCENARIO_NAMES,
                        help="run only these scenarios")
    arguments = parser.parse_args(argv)
    # The runtime logs every fault and failed send; the table is the report here.
    logging.getLogger("rowpilot").setLevel(logging.ERROR)
    logging.getLogger("drivers").setLevel(logging.ERROR)
    scenarios = [scenario_by_name(name) for name in arguments.only] if arguments.only \
        else list(SCENARIOS)
    started = time.perf_counter()
    verdicts = [run_scenario(scenario, arguments.seed) for scenario in scenarios]
    sys.stdout.write(plain_table(verdicts))
    sys.stdout.write(f"wall time {time.perf_counter() - started:.1f} s\n")
    if arguments.json:
        Path(arguments.json).write_text(json.dumps(
            [verdict.as_dict() for verdict in verdicts], indent=2) + "\n", encoding="utf-8")
    if arguments.markdown:
        Path(arguments.markdown).write_text(markdown_table(verdicts), encoding="utf-8")
    return 0 if all(verdict.passed for verdict in verdicts) else 1


if __name__ == "__main__":
    sys.exit(main())
