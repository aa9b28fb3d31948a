"""Cost of one runtime control cycle on python-can's virtual bus, and its retained memory.

The runtime runs against recorded-like traffic (``tools.benchmarks.runtime_traffic``: a
pass in a corridor, WHEEL_STATUS at 100 Hz, perception at 40 Hz). Only
``Runtime.cycle(now)`` is timed: draining the frames from its bus, decoding, faults, the
state machine with the fuzzy controller, the gate and sending its two frames (the virtual
bus copies each to the peer bus). Then ``tracemalloc`` counts the blocks allocated in
``firmware/`` and ``drivers/`` that are still alive after ``--check-cycles`` more cycles
(net retained blocks: the hot path must not keep anything per cycle).

Run with ``python -m tools.benchmarks.runtime_cycle [--cycles N] [--check-cycles N]``;
figures go to ``docs/perf/bench_speed.md``.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time
import tracemalloc
from pathlib import Path

import drivers
import firmware
from firmware.nav_state import NavState
from tools.benchmarks.runtime_traffic import RecordedLikeTraffic

WARM_UP_CYCLES = 1000
HOT_PATH_PACKAGES = (Path(firmware.__file__).parent, Path(drivers.__file__).parent)


def hot_path_filters() -> list[tracemalloc.Filter]:
    return [tracemalloc.Filter(True, str(folder / "*")) for folder in HOT_PATH_PACKAGES]


def run_cycles(traffic: RecordedLikeTraffic, first: int, count: int) -> int:
    """Run cycles ``first`` .. ``first + count - 1``; returns the next cycle number."""
    runtime = traffic.runtime
    for cycle in range(first, first + count):
        traffic.frames_before(cycle)
        runtime.cycle(traffic.time_of(cycle))
        traffic.collect()
    return first + count


def time_cycles(traffic: RecordedLikeTraffic, first: int, count: int) -> list[float]:
    """µs per ``Runtime.cycle`` call, one sample per cycle."""
    runtime = traffic.runtime
    counter = time.perf_counter
    samples = []
    for cycle in range(first, first + count):
        traffic.frames_before(cycle)
        now = traffic.time_of(cycle)
        start = counter()
        runtime.cycle(now)
        samples.append((counter() - start) * 1e6)
        traffic.collect()
    return samples


def retained_blocks(check_cycles: int, warm_up: int | None = None, copying_bus: bool = True,
                    weave: bool = False) -> tuple[int, int, list[str], RecordedLikeTraffic]:
    """(net blocks, net bytes, top lines) retained by firmware/ and drivers/ over
    ``check_cycles`` cycles after ``warm_up`` cycles (default: as many as checked).

    Float objects make this delicate: CPython reuses freed floats from a free list, and a
    reused float keeps the trace of the line that first allocated it, so a value stored in
    a record can be counted under another file from one snapshot to the next (±1 or 2
    blocks that do not grow). Hence: the input is exactly periodic (``weave`` off: the same
    lines every perception cycle), the garbage collector is off during the run (a full
    collection also empties the free lists) and the warm-up starts, as the checked window
    does, right after a collection, with as many cycles, in steady state (after
    ``WARM_UP_CYCLES`` cycles: START and the acceleration): both snapshots then see the
    same history and a real leak of even one block per thousand cycles shows.
    """
    traffic = RecordedLikeTraffic(copying_bus=copying_bus, weave=weave)
    warm_up = check_cycles if warm_up is None else warm_up
    was_enabled = gc.isenabled()
    tracemalloc.start(1)
    try:
        cycle = run_cycles(traffic, 0, WARM_UP_CYCLES)  # START, acceleration: steady state
        gc.collect()
        gc.disable()
        cycle = run_cycles(traffic, cycle, warm_up)
        gc.collect()
        before = tracemalloc.take_snapshot().filter_traces(hot_path_filters())
        run_cycles(traffic, cycle, check_cycles)
        gc.collect()
        after = tracemalloc.take_snapshot().filter_traces(hot_path_filters())
    finally:
        tracemalloc.stop()
        if was_enabled:
            gc.enable()
    differences = after.compare_to(before, "lineno")
    blocks = sum(difference.count_diff for difference in differences)
    size = sum(difference.size_diff for difference in differences)
    top = [str(difference) for difference in differences if difference.count_diff][:10]
    return blocks, size, top, traffic


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=20_000, help="timed cycles")
    parser.add_argument("--check-cycles", type=int, default=10_000,
                        help="cycles of the tracemalloc check (after warm-up)")
    parser.add_argument("--plain-bus", action="store_true",
                        help="python-can's VirtualBus as it comes instead of the bench's "
                             "CopyingVirtualBus (copy.deepcopy per receiver)")
    options = parser.parse_args(argv)
    copying = not options.plain_bus

    traffic = RecordedLikeTraffic(copying_bus=copying)
    cycle = run_cycles(traffic, 0, WARM_UP_CYCLES)
    gc.collect()
    samples = time_cycles(traffic, cycle, options.cycles)
    state = NavState(traffic.runtime.navigation.output.state).name
    traffic.close()
    samples.sort()
    p50 = samples[len(samples) // 2]
    p99 = samples[min(len(samples) - 1, int(len(samples) * 0.99))]
    bus = "CopyingVirtualBus" if copying else "VirtualBus"
    print(f"runtime cycle on {bus} ({options.cycles} cycles after {WARM_UP_CYCLES} warm-up, "
          f"state {state}):")
    print(f"  p50 {p50:.1f} µs   p99 {p99:.1f} µs   mean {statistics.fmean(samples):.1f} µs"
          f"   max {samples[-1]:.1f} µs")

    blocks, size, top, checked = retained_blocks(options.check_cycles, copying_bus=copying)
    checked.close()
    print(f"tracemalloc, firmware/ + drivers/, {options.check_cycles} cycles after warm-up: "
          f"net {blocks} blocks, {size} bytes retained")
    for line in top:
        print(f"  {line}")


if __name__ == "__main__":
    main()
