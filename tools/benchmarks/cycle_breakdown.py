"""Where one control cycle's time goes, next to the raw I/O of the same frames.

The profile behind ``cycle_cost_ratio_vs_raw_io`` (docs/PERFORMANCE.md). A runtime in a
steady pass (``tools.benchmarks.runtime_traffic``) runs its cycle in the parts that
``Runtime.cycle`` is made of, each timed with ``perf_counter`` (about 0.1 µs of timer cost
per part): drain (python-can recv + validation and decoding), faults, navigation inputs,
state machine with the fuzzy controller, gate, encoding of the two output frames, and their
sends. The raw mover of ``tools.perf.cycle_figures`` is timed in the same run, block by
block, on the same traffic.

    python -m tools.benchmarks.cycle_breakdown [--cycles 20000]
"""

from __future__ import annotations

import argparse
import statistics
import time

from firmware.fault_monitor import Fault
from tools.benchmarks.runtime_cycle import WARM_UP_CYCLES, run_cycles
from tools.benchmarks.runtime_traffic import RecordedLikeTraffic
from tools.perf.cycle_figures import BLOCK_CYCLES, RawMover

PARTS = ("drain: recv + validate + decode", "faults", "navigation inputs",
         "state machine + fuzzy", "gate", "encode 2 frames", "send 2 frames")


def _timed_cycle(traffic: RecordedLikeTraffic, now: float, into: list[list[float]]) -> None:
    runtime = traffic.runtime
    counter = time.perf_counter
    marks = [counter()]
    runtime.port.reopen(now)
    runtime.drain(now)
    marks.append(counter())
    runtime.cycles += 1  # the parts of Runtime.step, timed apart, with its bookkeeping
    runtime._previous_step_time = now  # else every frame looks queued through a stall
    runtime._update_faults(now)
    marks.append(counter())
    runtime._fill_navigation_inputs()
    marks.append(counter())
    output = runtime.navigation.step(runtime.inputs, now)
    marks.append(counter())
    command = runtime.gate.apply(output.left, output.right, output.motion, True, 1.0)
    marks.append(counter())
    wheel = runtime.motor.command_message(command.left_mps, command.right_mps, True, now)
    status = runtime.status_encoder.message(int(output.state), 1, 0, int(Fault.NONE),
                                            output.row_index, 0.0, now)
    marks.append(counter())
    runtime.port.send(wheel)
    runtime.port.send(status)
    marks.append(counter())
    for index, samples in enumerate(into):
        samples.append((marks[index + 1] - marks[index]) * 1e6)


def breakdown(cycles: int) -> tuple[dict[str, float], float, float]:
    """(median µs per part, median µs of the raw mover, median µs of the whole split cycle)."""
    traffic = RecordedLikeTraffic()
    mover = RawMover()
    try:
        cycle = run_cycles(traffic, 0, WARM_UP_CYCLES)
        raw_cycle = 0
        parts: list[list[float]] = [[] for _ in PARTS]
        raw: list[float] = []
        counter = time.perf_counter
        for _ in range(max(1, cycles // BLOCK_CYCLES)):
            for _ in range(BLOCK_CYCLES):
                traffic.frames_before(cycle)
                _timed_cycle(traffic, traffic.time_of(cycle), parts)
                traffic.collect()
                cycle += 1
            for _ in range(BLOCK_CYCLES):
                mover.traffic.frames_before(raw_cycle)
                start = counter()
                mover.cycle()
                raw.append((counter() - start) * 1e6)
                mover.traffic.collect()
                raw_cycle += 1
        totals = [sum(values) for values in zip(*parts, strict=True)]
        return ({name: statistics.median(samples) for name, samples in zip(PARTS, parts,
                                                                           strict=True)},
                statistics.median(raw), statistics.median(totals))
    finally:
        traffic.close()
        mover.traffic.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=20_000)
    options = parser.parse_args(argv)
    medians, raw, total = breakdown(options.cycles)
    print("| part of the cycle | median µs | share of the cycle | × raw I/O of the cycle |")
    print("|---|---:|---:|---:|")
    for name, value in medians.items():
        print(f"| {name} | {value:.2f} | {100 * value / total:.0f} % | {value / raw:.2f} |")
    print(f"| whole cycle (sum of parts, median) | {total:.2f} | 100 % | {total / raw:.2f} |")
    print(f"| raw I/O of the same frames (anchor) | {raw:.2f} | | 1.00 |")


if __name__ == "__main__":
    main()
