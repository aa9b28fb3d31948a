"""Micro-benchmark of the bench's simulation models: one perception cycle and one control
period of the robot model.

A perception cycle is both LiDAR scans plus the line fit, with the robot driving along
corridor 0 (poses change every cycle, so nothing is cached between them). Run with
``python -m tools.benchmarks.lidar_cycle [--cycles N]``; figures go to
``docs/perf/simulator.md``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from firmware.config_loader import load_config
from tools.bench.field import Field
from tools.bench.lidar import LidarRig
from tools.bench.line_finder import LineFinder
from tools.bench.robot_model import RobotModel
from tools.bench.scenario_schema import ScenarioConfig

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


def _timed(action: Callable[[int], object], cycles: int, repeats: int) -> tuple[float, float]:
    """(best, median) time per call in µs over ``repeats`` batches of ``cycles`` calls."""
    batches = []
    for _ in range(repeats):
        start = time.perf_counter()
        for index in range(cycles):
            action(index)
        batches.append((time.perf_counter() - start) / cycles * 1e6)
    return min(batches), statistics.median(batches)


def _scenario(name: str) -> ScenarioConfig | None:
    if name == "defaults":
        return ScenarioConfig()
    path = SCENARIO_DIR / f"{name}.yaml"
    return load_config(path, ScenarioConfig) if path.exists() else None


def measure(name: str, scenario: ScenarioConfig, cycles: int, repeats: int) -> list[str]:
    field = Field.generate(scenario.field)
    rig = LidarRig(scenario.sensor, scenario.vehicle, seed=1)
    finder = LineFinder(scenario.sensor, seed=1)
    length = scenario.field.length
    centre_y = 0.5 * scenario.field.spacing

    def pose(index: int) -> tuple[float, float, float]:
        # Along corridor 0 with a little weave, like a pass of the robot.
        fraction = (index % 500) / 500.0
        return (length * fraction, centre_y + 0.05 * math.sin(index * 0.1),
                0.1 * math.sin(index * 0.05))

    last_points = [0]

    def scan(index: int) -> object:
        points = rig.scan(field, *pose(index))
        last_points[0] = len(points)
        return points

    points_by_index = [rig.scan(field, *pose(index)) for index in range(min(cycles, 500))]
    point_counts = [len(points) for points in points_by_index]

    def find(index: int) -> object:
        return finder.find(points_by_index[index % len(points_by_index)])

    def cycle(index: int) -> object:
        return finder.find(rig.scan(field, *pose(index)))

    robot = RobotModel(scenario.vehicle, scenario.plant, seed=1)
    period = 1.0 / scenario.loop.rate_hz
    periods = [0]  # simulated time keeps running across batches

    def control(index: int) -> object:
        periods[0] += 1
        robot.command(0.5, 0.5 + 0.01 * math.sin(index * 0.01))
        robot.advance(periods[0] * period)
        return robot.measured_speeds()

    def footprint(index: int) -> object:
        control(index)  # a new state each call, so the footprint is computed afresh
        return robot.contacts(field), robot.clearance(field)

    rows = []
    for label, action in (("scan (front + rear)", scan), ("line fit", find),
                          ("perception cycle", cycle), ("robot control period", control),
                          ("control period + contacts + clearance", footprint)):
        best, median = _timed(action, cycles, repeats)
        rows.append(f"| {name} | {label} | {best:.0f} | {median:.0f} |")
    perception_share = _timed(cycle, cycles, repeats)[1] * scenario.sensor.rate_hz
    robot_share = _timed(footprint, cycles, repeats)[1] * scenario.loop.rate_hz
    rows.append(f"| {name} | models per simulated second (ms) | "
                f"{(perception_share + robot_share) / 1000:.1f} | "
                f"points/cycle {statistics.mean(point_counts):.0f} |")
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=1000, help="calls per batch")
    parser.add_argument("--repeats", type=int, default=5, help="batches (best and median)")
    parser.add_argument("--scenario", action="append",
                        help="scenario name (defaults, seed, vineyard, maize); repeatable")
    options = parser.parse_args(argv)
    names = options.scenario or ["defaults", "seed", "vineyard", "maize"]
    print("| scenario | step | best µs | median µs |")
    print("|---|---|---:|---:|")
    for name in names:
        scenario = _scenario(name)
        if scenario is None:
            print(f"| {name} | (no scenario file) | | |")
            continue
        for row in measure(name, scenario, options.cycles, options.repeats):
            print(row)


if __name__ == "__main__":
    main()
