"""One full control cycle vs moving the same frames through the same bus, and its memory.

Two recorded-like setups (``tools.benchmarks.runtime_traffic``: WHEEL_STATUS at 100 Hz,
perception at 40 Hz, a loop at 100 Hz) take turns in blocks of cycles. In one,
``Runtime.cycle(now)`` drains, decodes, validates, steps the supervisor, fault monitor,
state machine and fuzzy controller, passes the gate, encodes and sends WHEEL_COMMAND and
CONTROLLER_STATUS. In the other, the raw mover reads every frame from the same kind of
python-can bus (the bench's ``CopyingVirtualBus``, a ``can.interfaces.virtual.VirtualBus``)
and sends two prebuilt frames of the same size: the I/O of a cycle with no decoding or
logic. Both see the same frames per cycle; the ratio is of the medians per run.

``allocations_per_cycle``: net blocks retained in ``firmware/`` and ``drivers/`` per cycle,
tracemalloc over 10,000 cycles after warm-up (``tools.benchmarks.runtime_cycle``).
"""

from __future__ import annotations

import gc
import statistics
import time

import can

from drivers.can_database import load_database
from drivers.controller_status import ControllerStatusEncoder
from drivers.motor_driver import MotorDriver
from tools.benchmarks.runtime_cycle import WARM_UP_CYCLES, retained_blocks, run_cycles
from tools.benchmarks.runtime_traffic import RecordedLikeTraffic
from tools.perf.measurement import Goal, Measurement

BLOCK_CYCLES = 250  # cycles per turn: long enough to amortise the switch, short enough to
# interleave a few times per run
CHECKED_CYCLES = 10_000
COMMAND = "rowpilot perf --only cycle"


class RawMover:
    """The same traffic as the runtime sees, moved with no decoding or logic."""

    def __init__(self) -> None:
        self.traffic = RecordedLikeTraffic()
        port = self.traffic.port
        port.reopen(0.0)
        assert port.bus is not None
        self.bus: can.BusABC = port.bus
        database = load_database()
        self.outputs = (MotorDriver(database).command_message(0.5, 0.5, True, 0.0),
                        ControllerStatusEncoder(database).message(2, 1, 0, 0, 0, 1.0, 0.0))

    def cycle(self) -> None:
        bus = self.bus
        while bus.recv(0.0) is not None:
            pass
        for message in self.outputs:
            bus.send(message)


def _time_runtime(traffic: RecordedLikeTraffic, first: int, count: int, into: list[float]
                  ) -> int:
    runtime = traffic.runtime
    counter = time.perf_counter
    for cycle in range(first, first + count):
        traffic.frames_before(cycle)
        now = traffic.time_of(cycle)
        start = counter()
        runtime.cycle(now)
        into.append((counter() - start) * 1e6)
        traffic.collect()
    return first + count


def _time_raw(mover: RawMover, first: int, count: int, into: list[float]) -> int:
    traffic = mover.traffic
    counter = time.perf_counter
    for cycle in range(first, first + count):
        traffic.frames_before(cycle)
        start = counter()
        mover.cycle()
        into.append((counter() - start) * 1e6)
        traffic.collect()
    return first + count


def _percentile(samples: list[float], share: float) -> float:
    ordered = sorted(samples)
    return ordered[min(len(ordered) - 1, int(len(ordered) * share))]


def cycle_costs(runs: int, cycles_per_run: int) -> tuple[list[float], list[float], list[float],
                                                          list[float]]:
    """(ratios, runtime p50 µs, runtime p99 µs, raw p50 µs), one of each per run."""
    traffic = RecordedLikeTraffic()
    mover = RawMover()
    try:
        runtime_cycle = run_cycles(traffic, 0, WARM_UP_CYCLES)  # START, acceleration
        raw_cycle = _time_raw(mover, 0, WARM_UP_CYCLES, [])
        ratios, p50s, p99s, raw_p50s = [], [], [], []
        for _ in range(runs):
            gc.collect()
            runtime_samples: list[float] = []
            raw_samples: list[float] = []
            for _block in range(max(1, cycles_per_run // BLOCK_CYCLES)):
                runtime_cycle = _time_runtime(traffic, runtime_cycle, BLOCK_CYCLES,
                                              runtime_samples)
                raw_cycle = _time_raw(mover, raw_cycle, BLOCK_CYCLES, raw_samples)
            p50 = statistics.median(runtime_samples)
            raw_p50 = statistics.median(raw_samples)
            ratios.append(p50 / raw_p50)
            p50s.append(p50)
            p99s.append(_percentile(runtime_samples, 0.99))
            raw_p50s.append(raw_p50)
        if traffic.runtime.rejected_frames or not traffic.commands.record.enable:
            raise RuntimeError("the timed runtime was not driving a clean pass")
        return ratios, p50s, p99s, raw_p50s
    finally:
        traffic.close()
        mover.traffic.close()


def measure(runs: int, quick: bool) -> list[Measurement]:
    cycles_per_run = BLOCK_CYCLES * (1 if quick else 16)
    ratios, p50s, p99s, raw_p50s = cycle_costs(runs, cycles_per_run)
    checked = 200 if quick else CHECKED_CYCLES
    per_cycle: list[float] = []
    for _ in range(runs):
        blocks, _size, _top, checked_traffic = retained_blocks(checked)
        checked_traffic.close()
        per_cycle.append(blocks / checked)
    anchor = ("the same frames read from and two frames sent through the same python-can "
              "virtual bus, no decoding or logic")
    return [
        Measurement("cycle_cost_ratio_vs_raw_io", tuple(ratios), "ratio", Goal("at_most", 2.5),
                    anchor, COMMAND, {"raw_io_us_p50_median": statistics.median(raw_p50s),
                                      "cycles_per_run": float(cycles_per_run)}),
        Measurement("cycle_cost_us_p50", tuple(p50s), "µs", Goal("report"),
                    "absolute, for reference", COMMAND),
        Measurement("cycle_cost_us_p99", tuple(p99s), "µs", Goal("report"),
                    "absolute, for reference", COMMAND),
        Measurement("allocations_per_cycle", tuple(per_cycle), "blocks", Goal("equal", 0.0),
                    f"net blocks retained in firmware/ and drivers/ over {checked} cycles "
                    "after warm-up (tracemalloc)", COMMAND, {"cycles": float(checked)}),
    ]
