"""The virtual CAN bench: the real runtime and simulated peers on one python-can bus.

The runtime gets its own ``virtual`` bus; the simulated motor driver, perception board and
operator share a second one on the same channel, so every frame crosses python-can exactly
as it would cross ``vcan0``. Time is simulated in whole microseconds: each source (control
cycles, WHEEL_STATUS, perception cycles, operator) has its own schedule, events run in time
order and, at equal times, the peers send before the control cycle runs, which is the
replay rule "cycle k consumes every frame stamped ≤ its time" (SPEC §2a). The bench's
candump log therefore replays cycle for cycle.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can
import numpy as np

from drivers.can_bus import BusPort
from drivers.can_database import load_database
from drivers.candump_log import CandumpWriter
from drivers.virtual_bus import open_copying_virtual_bus
from firmware.config_schema import BusConfig
from firmware.nav_state import NavState
from firmware.runtime import Runtime
from firmware.supervisor import SupervisorState
from tools.bench.bench_metrics import BenchMetrics
from tools.bench.field import Field
from tools.bench.scenario_schema import ScenarioConfig, runtime_config
from tools.bench.simulated_world import build_world

MICROSECONDS = 1_000_000
WHEEL_STATUS_RATE_HZ = 100.0
WHEEL_STATUS_PHASE_US = 5_000  # between control cycles, as an independent node would be
BENCH_COMMAND_TIMEOUT_S = 0.1  # the motor driver's own command timeout (simulated time)
END_LINGER_S = 1.0  # keep simulating after END or a latched fault to show the stop
WHEEL_COMMAND_ID = 0x200
CONTROLLER_STATUS_ID = 0x300

# Event sources, in the order they run when due at the same microsecond.
OPERATOR, WHEEL_STATUS, PERCEPTION, CONTROL = range(4)

_channel_numbers = itertools.count()


def schedule_time_us(index: int, rate_hz: float, phase_us: int = 0) -> int:
    """Time of event ``index`` of a periodic source, in whole microseconds (no drift)."""
    return phase_us + round(index * MICROSECONDS / rate_hz)


@dataclass(slots=True)
class Trajectory:
    """Samples for the plot: one per control cycle."""

    time: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    heading: list[float] = field(default_factory=list)
    state: list[int] = field(default_factory=list)


@dataclass(slots=True)
class BenchResult:
    metrics: BenchMetrics
    trajectory: Trajectory
    field: Field
    scenario: ScenarioConfig


class BenchRun:
    """One bench run. Subclasses (fault injection, soak) override the hooks below; the
    defaults are the plain bench: ``_open_runtime_bus``, ``_send``, ``_before_cycle``,
    ``_next_control_us``, ``_sample`` and ``_finished``."""

    # True: the runtime's port filters the receive IDs in software before the drain budget,
    # as ``BusPort.from_config`` does for a virtual or socketcand bus in the service.
    software_filter = False

    def __init__(self, scenario: ScenarioConfig, log_path: str | None = None,
                 realtime: bool = False,
                 progress: Callable[[float, BenchRun], None] | None = None) -> None:
        self.scenario = scenario
        self.realtime = realtime
        self.progress = progress
        database = load_database()
        channel = f"rowpilot-bench-{next(_channel_numbers)}"
        config = runtime_config(scenario)
        bus_config = BusConfig(interface="virtual", channel=channel)
        self.runtime_bus_config = bus_config
        receive_ids = Runtime.receive_ids()
        # python-can's virtual bus, with the per-receiver copy made field by field instead of
        # by copy.deepcopy (drivers/virtual_bus.py: the same frames, a third of the cost).
        self.port = BusPort(
            lambda: self._open_runtime_bus(bus_config, receive_ids),
            bus_config.reopen_backoff_initial_s, bus_config.reopen_backoff_max_s,
            accept_ids=receive_ids if self.software_filter else None)
        self.runtime = Runtime(config, self.port)
        self.peer_bus = open_copying_virtual_bus(bus_config, (), preserve_timestamps=True)
        world = build_world(scenario, database, BENCH_COMMAND_TIMEOUT_S)
        (self.field, self.robot, self.motor, self.perception, self.operator, self.status,
         self.metrics) = world
        self.trajectory = Trajectory()
        self.recorder = CandumpWriter(log_path, channel="vcan0") if log_path else None
        self.now = 0.0

    def _open_runtime_bus(self, bus_config: BusConfig, receive_ids: tuple[int, ...]
                          ) -> can.BusABC:
        """The runtime's bus; called again by every reopen of the port."""
        return open_copying_virtual_bus(bus_config, receive_ids, preserve_timestamps=True)

    def _before_cycle(self, now: float) -> float:
        """Called before the control cycle due at ``now``; returns the time it runs with."""
        return now

    def _next_control_us(self, nominal_us: int) -> int:
        """When the next control cycle runs (its nominal time unless a hook delays it)."""
        return nominal_us

    def _send(self, message: can.Message) -> None:
        self.peer_bus.send(message)
        if self.recorder is not None:
            self.recorder.write(message)

    def _collect_outputs(self, now: float) -> None:
        while True:
            message = self.peer_bus.recv(0.0)
            if message is None:
                return
            if self.recorder is not None:
                self.recorder.write(message)
            if message.arbitration_id == WHEEL_COMMAND_ID:
                self.motor.handle(message, now)
            elif message.arbitration_id == CONTROLLER_STATUS_ID:
                self.status.handle(message)

    def run(self) -> BenchResult:
        scenario = self.scenario
        rates = {
            CONTROL: (scenario.loop.rate_hz, 0),
            WHEEL_STATUS: (WHEEL_STATUS_RATE_HZ, WHEEL_STATUS_PHASE_US),
            PERCEPTION: (scenario.sensor.rate_hz, 0),
        }
        keepalive = scenario.operator.keepalive_hz
        start_us = round(scenario.operator.start_delay_s * MICROSECONDS)
        index = dict.fromkeys(rates, 0)
        next_us = {source: schedule_time_us(0, *rates[source]) for source in rates}
        next_us[OPERATOR] = start_us
        limit_us = round(scenario.bench.max_sim_time_s * MICROSECONDS)
        stop_at_us = limit_us
        wall_start = time.perf_counter()
        next_progress = 0.0
        record = self.status.record
        while True:
            source = min(next_us, key=lambda item: (next_us[item], item))
            now_us = next_us[source]
            if now_us > stop_at_us:
                break
            now = now_us / MICROSECONDS
            self.now = now
            if self.realtime:
                delay = now - (time.perf_counter() - wall_start)
                if delay > 0:
                    time.sleep(delay)
            self.robot.advance(now)
            if source == OPERATOR:
                message = self.operator.message(now)
                if message is not None:
                    self._send(message)
                next_us[OPERATOR] = (now_us + round(MICROSECONDS / keepalive)
                                     if keepalive > 0 else limit_us + 1)
                continue
            index[source] += 1
            next_us[source] = schedule_time_us(index[source], *rates[source])
            if source == WHEEL_STATUS:
                self._send(self.motor.status_message(now))
            elif source == PERCEPTION:
                for message in self.perception.cycle_messages(now):
                    self._send(message)
            else:
                self.runtime.cycle(self._before_cycle(now))
                self._collect_outputs(now)
                self._sample(now)
                next_us[CONTROL] = self._next_control_us(next_us[CONTROL])
                if stop_at_us == limit_us and self._finished(record.nav_state, record.supervisor):
                    stop_at_us = min(limit_us, now_us + round(END_LINGER_S * MICROSECONDS))
                if self.progress is not None and now >= next_progress:
                    self.progress(now, self)
                    next_progress = now + 1.0
        wall = time.perf_counter() - wall_start
        metrics = self.metrics.finish(self.now, wall, record.nav_state,
                                      SupervisorState(record.supervisor).name)
        metrics.perception_cycles = self.perception.cycles
        metrics.perception_dropped = self.perception.dropped
        metrics.frames_rejected = self.runtime.rejected_frames
        self.close()
        return BenchResult(metrics, self.trajectory, self.field, scenario)

    @staticmethod
    def _finished(nav_state: int, supervisor: int) -> bool:
        return nav_state == NavState.END or supervisor in (SupervisorState.FAULT,
                                                            SupervisorState.ESTOP)

    def _sample(self, now: float) -> None:
        state = self.robot.state
        record = self.status.record
        # Input timeouts before START (no WHEEL_STATUS yet at t = 0) are not run faults.
        faults = record.faults if record.supervisor != SupervisorState.DISARMED else 0
        self.metrics.update(self.robot, record.nav_state, faults)
        trajectory = self.trajectory
        trajectory.time.append(now)
        trajectory.x.append(state.x)
        trajectory.y.append(state.y)
        trajectory.heading.append(state.heading)
        trajectory.state.append(record.nav_state)

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        self.peer_bus.shutdown()
        self.port.close()


def run_bench(scenario: ScenarioConfig, log_path: str | None = None, realtime: bool = False,
              progress: Callable[[float, BenchRun], None] | None = None) -> BenchResult:
    return BenchRun(scenario, log_path, realtime, progress).run()


def trajectory_arrays(trajectory: Trajectory) -> dict[str, np.ndarray]:
    return {name: np.asarray(getattr(trajectory, name)) for name in trajectory.__slots__}


def finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None
