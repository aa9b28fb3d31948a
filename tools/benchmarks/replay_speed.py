"""Replay speed on a bench recording of about 1,000,000 frames (issue 6).

Goals: replay ≥ 200× faster than the recorded time, and at most 4× the time
``can.LogReader`` takes only to parse the same file, in the same run.

    python -m tools.benchmarks.replay_speed [--frames 1000000] [--log PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import can

from firmware.config_schema import RuntimeConfig
from tools.bench.bench_runner import run_bench
from tools.bench.scenarios import load_scenario
from tools.replay.log_input import LogSource
from tools.replay.replay_engine import ReplayEngine

FRAMES_PER_SECOND = 420  # perception 3 × 40, WHEEL_STATUS 100, WHEEL_COMMAND 100, STATUS 100


def make_recording(path: Path, frames: int) -> None:
    scenario = load_scenario("seed")
    seconds = frames / FRAMES_PER_SECOND + 1.0
    # 99 corridors take about an hour: the robot drives rows and turns for the whole
    # recording (on the 3 corridors of `seed` it would end, or give up turning, and stand).
    scenario = dataclasses.replace(
        scenario,
        field=dataclasses.replace(scenario.field, rows=100),
        bench=dataclasses.replace(scenario.bench, max_sim_time_s=seconds))
    run_bench(scenario, log_path=str(path))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--log", default="/tmp/rowpilot-replay-benchmark.log")
    parser.add_argument("--repeats", type=int, default=3)
    arguments = parser.parse_args()
    path = Path(arguments.log)
    if not path.exists():
        print(f"recording {arguments.frames} frames with the bench into {path} ...")
        make_recording(path, arguments.frames)
    lines = sum(1 for _ in path.open())
    parse_times, replay_times = [], []
    recorded = 0.0
    for _ in range(arguments.repeats):
        started = time.perf_counter()
        first = last = None
        for message in can.LogReader(str(path)):
            if first is None:
                first = message.timestamp
            last = message.timestamp
        parse_times.append(time.perf_counter() - started)
        recorded = (last or 0.0) - (first or 0.0)
        started = time.perf_counter()
        result = ReplayEngine(RuntimeConfig()).run(LogSource(path).frames())
        replay_times.append(time.perf_counter() - started)
    parse, replay = min(parse_times), min(replay_times)
    print(f"recording: {lines} frames, {recorded:.1f} s recorded, {result.cycles} cycles")
    print(f"can.LogReader parse only: {parse:.2f} s (best of {arguments.repeats})")
    print(f"rowpilot replay:          {replay:.2f} s (best of {arguments.repeats})")
    print(f"replay / parse:           {replay / parse:.2f}x   (goal <= 4x)")
    print(f"faster than recorded:     {recorded / replay:.0f}x   (goal >= 200x)")


if __name__ == "__main__":
    main()
