"""The sample logs under tests/data and their replay references (golden outputs).

    python -m tools.replay.sample_logs --inputs      # record the inputs once (bench, 15 s)
    python -m tools.replay.sample_logs --references  # after an intended behaviour change

The inputs are recordings and stay fixed; the references are what the current firmware
sends for them, so `make test` fails on any change of behaviour until they are renewed.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import can

from firmware.config_schema import RuntimeConfig
from tools.bench.bench_runner import run_bench
from tools.bench.scenarios import load_scenario
from tools.replay.log_input import LogSource
from tools.replay.reference_check import write_candump
from tools.replay.replay_engine import ReplayEngine

DATA = Path(__file__).resolve().parents[2] / "tests" / "data"
RECORDING = DATA / "seed-15s.log"
SAMPLES = (RECORDING, DATA / "seed-15s.blf")
SAMPLE_SECONDS = 15.0


def reference_path(sample: Path) -> Path:
    """``seed-15s.blf`` → ``seed-15s.blf.ref.log`` (a candump log of the outputs)."""
    return sample.with_name(sample.name + ".ref.log")


def record_inputs() -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario("seed")
    scenario = dataclasses.replace(
        scenario, bench=dataclasses.replace(scenario.bench, max_sim_time_s=SAMPLE_SECONDS))
    run_bench(scenario, log_path=str(RECORDING))
    with can.BLFWriter(str(SAMPLES[1])) as writer:
        for message in can.LogReader(str(RECORDING)):
            writer.on_message_received(message)


def write_references() -> None:
    for sample in SAMPLES:
        result = ReplayEngine(RuntimeConfig()).run(LogSource(sample).frames())
        write_candump(result.outputs, reference_path(sample))


def main() -> None:
    parser = argparse.ArgumentParser(description="sample logs and their replay references")
    parser.add_argument("--inputs", action="store_true", help="record the sample inputs")
    parser.add_argument("--references", action="store_true", help="renew the references")
    arguments = parser.parse_args()
    if arguments.inputs:
        record_inputs()
    if arguments.references or arguments.inputs:
        write_references()


if __name__ == "__main__":
    main()
