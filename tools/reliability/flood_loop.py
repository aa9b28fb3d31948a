"""The real service loop under a frame flood, in real time (issue 8, security).

    python -m tools.reliability.flood_loop [--duration 10] [--rate 40000] [--json FILE]

On one python-can ``virtual`` channel (never udp_multicast), three parties:
- the controller: the real ``ServiceLoop`` (``firmware.service``) on the monotonic clock
  around a ``Runtime`` on ``BusPort.from_config`` (the service's own port: software receive
  filter on virtual buses), fuzzy steering from the cache;
- the peers (one thread): a perception cycle every 30 ms, WHEEL_STATUS echoing the last
  WHEEL_COMMAND every 10 ms, OPERATOR_COMMAND START then keep-alives at 5 Hz;
- the flood (one thread): 8-byte frames on foreign standard IDs (high priority ones
  included) at ``--rate`` frames/s (ten times a 500 kbit/s bus: ≈ 40,000/s), or as fast as
  one Python thread can when it cannot keep up; the rate reached is measured.

Observed per cycle through the loop's injected clock (``ObservingClock``, the rate keeper
calls it between cycles): frames handed to the runtime, the command, and the *true* age of
the inputs behind it — the time since the peers sent the perception cycle and WHEEL_STATUS
the runtime is using (looked up by Counter), not the runtime's own receive stamp, so a
frame that sat in a queue counts as old. "Never moves on stale input": no cycle commands
wheel speed with a true input age beyond the configured timeouts plus one period.

Queue growth: python-can's virtual bus queues are unbounded (``rx_queue_size=0``); the
controller's queue depth is sampled every cycle and reported.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import itertools
import json
import logging
import sys
import threading
import time
from dataclasses import dataclass, field

import can

from drivers.can_bus import BusPort
from drivers.can_database import load_database
from drivers.peer_encoders import OperatorPeer, PerceptionPeer, WheelCommandDecoder, WheelStatusPeer
from drivers.perception_board import LineModel
from drivers.virtual_bus import CopyingVirtualBus
from firmware.clock import MonotonicClock
from firmware.config_schema import BusConfig, RuntimeConfig
from firmware.rate_keeper import RateKeeper
from firmware.realtime import freeze_garbage_collector
from firmware.runtime import Runtime
from firmware.service import ServiceLoop
from firmware.supervisor import OperatorCommand

BUS_CAPACITY_FPS = 4_000  # 8-byte classic frames at 500 kbit/s (≈ 125 bits each, with stuffing)
FLOOD_FACTOR = 10
PERCEPTION_PERIOD_S = 0.03
WHEEL_STATUS_PERIOD_S = 0.01
KEEPALIVE_PERIOD_S = 0.2
START_AFTER_S = 1.0  # after the boot-time timeouts have cleared (10 healthy cycles)
FLOOD_BATCH_S = 0.001  # the flood thread sends its frames in 1 ms batches

_channels = itertools.count()


def _line(first_y: float) -> LineModel:
    return LineModel(valid=True, first_x=-1.0, first_y=first_y, last_x=3.0, last_y=first_y)


@dataclass(slots=True)
class FloodResult:
    duration_s: float
    target_flood_fps: float
    flood_frames: int = 0
    flood_fps: float = 0.0
    cycles: int = 0
    nominal_cycles: int = 0
    overruns: int = 0
    lateness_p50_ms: float = 0.0
    lateness_p99_ms: float = 0.0
    lateness_max_ms: float = 0.0
    max_frames_per_cycle: int = 0  # the configured drain limit
    max_frames_handled: int = 0  # most frames one cycle handed to the runtime
    filtered_frames: int = 0  # flood frames the port's software filter dropped
    max_queue_depth: int = 0  # the controller's receive queue after a cycle's drain
    max_queue_depth_before_drain: int = 0  # ... and when the loop wakes for the next cycle
    max_cycle_gap_ms: float = 0.0  # longest time between the ends of two cycles
    max_cycle_gap_at_s: float = 0.0  # when it ended, from the loop's start
    final_queue_depth: int = 0
    perception_cycles_sent: int = 0
    perception_cycles_used: int = 0
    wheel_status_sent: int = 0
    moving_cycles: int = 0
    stale_moving_cycles: int = 0  # moved with inputs older than the timeouts: must be 0
    stopped_cycles_after_start: int = 0
    max_perception_age_moving_ms: float = 0.0
    max_motor_age_moving_ms: float = 0.0
    rejected_frames: int = 0
    faults_seen: list[str] = field(default_factory=list)


class _SendTimes:
    """When the peers sent each perception cycle (tagged by LineCount, 256 values: 7.7 s)
    and each WHEEL_STATUS Counter value, for the true age of the inputs in use."""

    def __init__(self) -> None:
        self.perception = [float("-inf")] * 256  # by LineCount, the peers' cycle tag
        self.wheel_status = [float("-inf")] * 16  # by Counter (unambiguous up to 160 ms)


class ObservingClock(MonotonicClock):
    """The monotonic clock; between cycles it records what the last cycle did."""

    def __init__(self, runtime: Runtime, port: BusPort, sent: _SendTimes,
                 result: FloodResult) -> None:
        self.runtime = runtime
        self.port = port
        self.sent = sent
        self.result = result
        timeouts = runtime.config.timeouts
        period = runtime.period
        self.perception_limit = timeouts.perception_s + period
        self.motor_limit = timeouts.motor_status_s + period
        self.started_at = float("inf")
        self.keeper: RateKeeper | None = None  # set once the loop exists
        self._frames = 0
        self._faults = 0
        self._last_end: float | None = None
        self.loop_start = time.monotonic()

    def sleep_until(self, deadline: float) -> None:
        if self.keeper is not None and self.keeper.cycle:
            self._observe(self.keeper.deadline)
        super().sleep_until(deadline)
        # what piled up while the loop slept: the next cycle's drain starts from here
        depth = self._queue_depth()
        self.result.max_queue_depth_before_drain = max(
            self.result.max_queue_depth_before_drain, depth)

    def _queue_depth(self) -> int:
        bus = self.port.bus
        return bus.queue.qsize() if bus is not None and hasattr(bus, "queue") else 0

    def _observe(self, now: float) -> None:
        """The cycle that ran at ``now`` (its deadline: the time of its decision)."""
        runtime = self.runtime
        result = self.result
        handled = runtime.frames_received - self._frames
        self._frames = runtime.frames_received
        result.max_frames_handled = max(result.max_frames_handled, handled)
        result.max_queue_depth = max(result.max_queue_depth, self._queue_depth())
        ended = time.monotonic()
        if self._last_end is not None and (ended - self._last_end) * 1e3 > result.max_cycle_gap_ms:
            result.max_cycle_gap_ms = (ended - self._last_end) * 1e3
            result.max_cycle_gap_at_s = ended - self.loop_start
        self._last_end = ended
        command = runtime.command
        if not runtime.supervisor.running:
            return
        self._faults |= int(runtime.faults.active)
        self.started_at = min(self.started_at, now)
        if not (command.left_mps or command.right_mps):
            result.stopped_cycles_after_start += 1
            return
        result.moving_cycles += 1
        snapshot = runtime.perception.snapshot
        perception_age = now - self.sent.perception[snapshot.line_count] \
            if snapshot.sequence else float("inf")
        counter = runtime.motor.status_state.last_counter
        motor_age = now - self.sent.wheel_status[counter] if counter >= 0 else float("inf")
        result.max_perception_age_moving_ms = max(result.max_perception_age_moving_ms,
                                                  perception_age * 1e3)
        result.max_motor_age_moving_ms = max(result.max_motor_age_moving_ms, motor_age * 1e3)
        if perception_age > self.perception_limit or motor_age > self.motor_limit:
            result.stale_moving_cycles += 1

    @property
    def faults(self) -> int:
        return self._faults


class _Peers(threading.Thread):
    def __init__(self, channel: str, sent: _SendTimes, result: FloodResult,
                 stop: threading.Event) -> None:
        super().__init__(name="rowpilot-flood-peers", daemon=True)
        database = load_database()
        self.bus = CopyingVirtualBus(channel=channel)
        self.perception = PerceptionPeer(database)
        self.wheel = WheelStatusPeer(database)
        self.operator = OperatorPeer(database)
        self.decoder = WheelCommandDecoder(database)
        self.sent = sent
        self.result = result
        self.stop = stop
        self.flood_drained = 0

    def _drain(self) -> None:
        while (message := self.bus.recv(0.0)) is not None:
            if not self.decoder.handle(message):
                self.flood_drained += 1

    def run(self) -> None:
        start = time.monotonic()
        left, right = _line(1.5), _line(-1.5)
        next_perception = next_keepalive = start
        started = False
        tick = 0
        while not self.stop.is_set():
            tick += 1
            deadline = start + tick * WHEEL_STATUS_PERIOD_S
            remaining = deadline - time.monotonic()
            if remaining > 0:
                time.sleep(remaining)
            now = time.monotonic()
            self._drain()
            record = self.decoder.record
            speeds = (record.left_speed, record.right_speed) if record.enable else (0.0, 0.0)
            status = self.wheel.message(speeds[0], speeds[1], True, False, 0, now)
            self.sent.wheel_status[status.data[1] & 0x0F] = now
            self.bus.send(status)
            self.result.wheel_status_sent += 1
            if now >= next_perception:
                next_perception += PERCEPTION_PERIOD_S
                tag = self.result.perception_cycles_sent % 256
                frames = self.perception.cycle_messages(left, right, 0, tag, 20.0, now)
                self.sent.perception[tag] = now
                for frame in frames:
                    self.bus.send(frame)
                self.result.perception_cycles_sent += 1
            if now >= next_keepalive:
                next_keepalive += KEEPALIVE_PERIOD_S
                command = OperatorCommand.NONE
                if not started and now - start >= START_AFTER_S:
                    command, started = OperatorCommand.START, True
                self.bus.send(self.operator.message(command, 0, now))
        self.bus.shutdown()


class _Flood(threading.Thread):
    def __init__(self, channel: str, rate_fps: float, foreign_ids: tuple[int, ...],
                 stop: threading.Event) -> None:
        super().__init__(name="rowpilot-flood", daemon=True)
        self.bus = CopyingVirtualBus(channel=channel)
        self.rate = rate_fps
        self.ids = foreign_ids
        self.stop = stop
        self.sent = 0
        self.elapsed = 0.0

    def run(self) -> None:
        frames = [can.Message(arbitration_id=frame_id, is_extended_id=False,
                              data=bytes((frame_id & 0xFF,)) * 8) for frame_id in self.ids]
        count = len(frames)
        per_batch = max(1, round(self.rate * FLOOD_BATCH_S))
        start = time.monotonic()
        batch = 0
        sent = 0
        send = self.bus.send
        while not self.stop.is_set():
            for _ in range(per_batch):
                send(frames[sent % count])
                sent += 1
            batch += 1
            # drop what the other parties sent (own queue): it would only grow
            while self.bus.recv(0.0) is not None:
                pass
            remaining = start + batch * FLOOD_BATCH_S - time.monotonic()
            if remaining > 0:
                time.sleep(remaining)
        self.elapsed = time.monotonic() - start
        self.sent = sent
        self.bus.shutdown()


def foreign_ids(receive_ids: tuple[int, ...]) -> tuple[int, ...]:
    """Standard IDs the controller does not consume, the highest-priority ones first."""
    return tuple(frame_id for frame_id in range(0x800) if frame_id not in receive_ids)[:256]


def run_flood(duration_s: float = 10.0, rate_fps: float = BUS_CAPACITY_FPS * FLOOD_FACTOR,
              config: RuntimeConfig | None = None) -> FloodResult:
    config = config or RuntimeConfig()
    channel = f"rowpilot-flood-{next(_channels)}"
    config = dataclasses.replace(
        config, bus=BusConfig(interface="virtual", channel=channel))
    result = FloodResult(duration_s=duration_s, target_flood_fps=rate_fps,
                         max_frames_per_cycle=config.loop.max_frames_per_cycle)
    receive_ids = Runtime.receive_ids()
    port = BusPort.from_config(config.bus, receive_ids)
    runtime = Runtime(config, port)
    sent = _SendTimes()
    clock = ObservingClock(runtime, port, sent, result)
    loop = ServiceLoop(runtime, clock)
    clock.keeper = loop.keeper
    stop = threading.Event()
    peers = _Peers(channel, sent, result, stop)
    flood = _Flood(channel, rate_fps, foreign_ids(receive_ids), stop)
    runtime_log = logging.getLogger("rowpilot")
    level = runtime_log.level
    runtime_log.setLevel(logging.ERROR)
    # as run_service: the garbage collector frozen and disabled (realtime.freeze_gc)
    frozen = freeze_garbage_collector(config.realtime)
    peers.start()
    if rate_fps > 0:
        flood.start()
    try:
        loop.run(duration_s)
    finally:
        if frozen:  # this process goes on (a test run): the collector back as it was
            gc.unfreeze()
            gc.enable()
        stop.set()
        peers.join(5.0)
        if rate_fps > 0:
            flood.join(5.0)
        else:
            flood.bus.shutdown()
        runtime_log.setLevel(level)
    report = loop.keeper.report()
    result.flood_frames = flood.sent
    result.flood_fps = flood.sent / flood.elapsed if flood.elapsed else 0.0
    result.cycles = report.cycles
    result.nominal_cycles = round(duration_s * config.loop.rate_hz)
    result.overruns = report.overruns
    result.lateness_p50_ms = report.p50_s * 1e3
    result.lateness_p99_ms = report.p99_s * 1e3
    result.lateness_max_ms = report.max_s * 1e3
    result.filtered_frames = port.filtered_frames
    bus = port.bus
    result.final_queue_depth = bus.queue.qsize() if bus is not None and hasattr(bus, "queue") \
        else 0
    result.perception_cycles_used = runtime.perception.snapshot.sequence
    result.rejected_frames = runtime.rejected_frames
    from firmware.fault_monitor import Fault

    result.faults_seen = [fault.name or "?" for fault in Fault if fault and clock.faults & fault]
    port.close()
    return result


def failures(result: FloodResult, config: RuntimeConfig | None = None) -> list[str]:
    """The behaviour that must hold under the flood (empty: it held).

    Input age: the runtime ages a frame from the cycle that consumed it, so a frame that
    waited in a queue is older than the runtime believes by that wait; without a backlog
    behind the flood the wait is at most the longest time the loop did not run.
    """
    config = config or RuntimeConfig()
    period_ms = 1e3 / config.loop.rate_hz
    slack_ms = result.max_cycle_gap_ms + period_ms
    checks = (
        (result.max_frames_handled <= config.loop.max_frames_per_cycle,
         f"a cycle handled {result.max_frames_handled} frames"),
        (result.flood_frames == 0
         or result.final_queue_depth < 0.05 * result.flood_frames,
         f"receive queue left at {result.final_queue_depth}"),
        (result.cycles >= 0.5 * result.nominal_cycles,
         f"only {result.cycles} of {result.nominal_cycles} cycles ran"),
        (result.perception_cycles_used >= 0.8 * result.perception_cycles_sent,
         f"{result.perception_cycles_used} of {result.perception_cycles_sent} perception "
         f"cycles used"),
        (result.max_motor_age_moving_ms <= config.timeouts.motor_status_s * 1e3 + slack_ms,
         f"moved on a WHEEL_STATUS {result.max_motor_age_moving_ms:.0f} ms old"),
        (result.max_perception_age_moving_ms <= config.timeouts.perception_s * 1e3 + slack_ms,
         f"moved on a perception cycle {result.max_perception_age_moving_ms:.0f} ms old"),
        (result.rejected_frames == 0, f"{result.rejected_frames} valid frames rejected"),
    )
    return [message for held, message in checks if not held]


def format_result(result: FloodResult) -> str:
    return "\n".join((
        f"flood: {result.duration_s:g} s of the real service loop on a virtual bus",
        f"  flood {result.flood_frames:,} foreign frames, {result.flood_fps:,.0f} frames/s "
        f"reached (target {result.target_flood_fps:,.0f} = {FLOOD_FACTOR}x a 500 kbit/s bus)",
        f"  cycles {result.cycles:,} of {result.nominal_cycles:,} nominal, overruns "
        f"{result.overruns}, lateness p50 {result.lateness_p50_ms:.2f} ms, p99 "
        f"{result.lateness_p99_ms:.2f} ms, max {result.lateness_max_ms:.2f} ms",
        f"  frames handed to the runtime per cycle: at most {result.max_frames_handled} "
        f"(limit {result.max_frames_per_cycle}); software-filtered flood frames "
        f"{result.filtered_frames:,}",
        f"  longest time between two cycles {result.max_cycle_gap_ms:.1f} ms at "
        f"{result.max_cycle_gap_at_s:.2f} s (period "
        f"{1e3 / 100:.0f} ms; lateness wraps at a period: later deadlines are overruns)",
        f"  controller receive queue depth: max {result.max_queue_depth_before_drain:,} "
        f"before a drain, {result.max_queue_depth:,} after one, {result.final_queue_depth:,} "
        f"at the end",
        f"  valid traffic: {result.perception_cycles_used:,} perception cycles used of "
        f"{result.perception_cycles_sent:,} sent, {result.wheel_status_sent:,} WHEEL_STATUS "
        f"sent, {result.rejected_frames} frames rejected",
        f"  after START: {result.moving_cycles:,} cycles moving, "
        f"{result.stopped_cycles_after_start:,} stopped; moving on stale input "
        f"{result.stale_moving_cycles} (oldest input while moving: perception "
        f"{result.max_perception_age_moving_ms:.1f} ms, WHEEL_STATUS "
        f"{result.max_motor_age_moving_ms:.1f} ms)",
        f"  faults while RUNNING: {', '.join(result.faults_seen) or 'none'}",
    ))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=BUS_CAPACITY_FPS * FLOOD_FACTOR,
                        help="flood frames/s (default ten times a 500 kbit/s bus; 0: no flood, "
                             "the baseline)")
    parser.add_argument("--json", default=None, help="write the figures as JSON")
    arguments = parser.parse_args(argv)
    result = run_flood(arguments.duration, arguments.rate)
    print(format_result(result))
    if arguments.json:
        with open(arguments.json, "w", encoding="utf-8") as output:
            json.dump(dataclasses.asdict(result), output, indent=1)
    problems = failures(result)
    for problem in problems:
        print("FAIL " + problem, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
