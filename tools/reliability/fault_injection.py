"""Fault injection in the closed loop: what goes wrong at which simulated time on the bench.

``FaultBenchRun`` is the plain bench run (``tools.bench.bench_runner.BenchRun``) with its
hooks filled: every frame a peer sends passes the injections (dropped, corrupted, rewritten
with a correct CRC), the runtime's bus is wrapped so that ``send`` can raise
``can.CanOperationError`` inside the real ``BusPort``, timed operator commands, error
frames and a foreign-frame flood are put on the bus before the control cycle that is due,
and a loop stall runs the control schedule through the real ``firmware.rate_keeper``
(missed deadlines skipped, lag flag) as ``firmware.service.ServiceLoop`` does.

An injection starts at a fixed simulated time or when a ``Trigger`` fires (a navigation
state held for some time, seen in CONTROLLER_STATUS on the peer side). Each records the
times the checks need (``onset``: first faulty frame or event; ``reference``: the last good
input before it, from which a timeout counts). ``Observation`` is the peer side's view of
every control cycle: the WHEEL_COMMAND the motor driver decoded, CONTROLLER_STATUS and the
simulated robot.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import can
import numpy as np

from drivers.can_bus import CAN_ERROR_BUS_OFF, STANDARD_ID_MASK
from drivers.e2e_crc import profile2_crc8
from drivers.virtual_bus import CopyingVirtualBus
from firmware.config_schema import BusConfig
from firmware.nav_state import NavState
from firmware.rate_keeper import RateKeeper
from firmware.supervisor import OperatorCommand
from tools.bench.bench_runner import (
    MICROSECONDS,
    WHEEL_COMMAND_ID,
    BenchResult,
    BenchRun,
)
from tools.bench.scenario_schema import ScenarioConfig

OPERATOR_COMMAND_ID = 0x010
PERCEPTION_STATUS_ID = 0x100
PERCEPTION_IDS = (0x100, 0x101, 0x102)
WHEEL_STATUS_ID = 0x210
DATA_IDS = {0x010: 0x10, 0x100: 0x20, 0x101: 0x21, 0x102: 0x22, 0x210: 0x31}
SENSOR_STATE_FAULT = 2
STREAM_FAULTS = 6  # random stream of the injections (scenario_schema uses 1-5)
# How the runtime's port keeps out frames on IDs it does not consume: not at all (the plain
# bench: its peers send only those IDs), in BusPort before the drain budget (the service on
# every interface but socketcan, whose kernel filters them), or in python-can's recv.
PORT_FILTER_NONE = "none"
PORT_FILTER_PORT = "port"
PORT_FILTER_PYTHON_CAN = "python-can"
PORT_FILTERS = (PORT_FILTER_NONE, PORT_FILTER_PORT, PORT_FILTER_PYTHON_CAN)
CYCLE_WORK_S = 0.0002  # the stalled cycle's own work before the process blocks


def _seal(data: bytearray, frame_id: int) -> None:
    """Recompute the E2E CRC after an edit: the frame stays valid on the bus."""
    data[0] = profile2_crc8(data, DATA_IDS[frame_id])


def _copy(message: can.Message) -> can.Message:
    return can.Message(timestamp=message.timestamp, arbitration_id=message.arbitration_id,
                       is_extended_id=False, data=bytearray(message.data), dlc=message.dlc)


@dataclass(slots=True)
class Trigger:
    """Fires at the first control cycle after ``state`` has been held for ``after_s``."""

    state: NavState
    after_s: float = 0.0


@dataclass(slots=True)
class Injection:
    """One fault. ``start`` is fixed or set by ``trigger``; ``duration`` 0 = one event."""

    start: float = math.inf
    duration: float = 0.0
    trigger: Trigger | None = None
    onset: float = math.nan  # first faulty frame or event
    reference: float = math.nan  # last good input before the fault (timeouts count from it)
    count: int = 0  # faulty frames or events injected

    @property
    def end(self) -> float:
        return self.start + self.duration

    def active(self, now: float) -> bool:
        return self.start <= now < self.end

    def mark(self, now: float) -> None:
        if math.isnan(self.onset):
            self.onset = now
        self.count += 1

    # -- hooks (no-ops) ----------------------------------------------------------------
    def peer_frame(self, message: can.Message, now: float) -> can.Message | None:
        """The frame a peer sends at ``now``: unchanged, rewritten, or None (lost)."""
        return message

    def before_cycle(self, now: float, run: FaultBenchRun) -> None:
        """Before the control cycle at ``now`` (frames sent here are drained by it)."""

    def send_fails(self, message: can.Message, now: float) -> bool:
        """True: the runtime's bus refuses this frame (``can.CanOperationError``)."""
        return False


class PeerFrameDrop(Injection):
    """Frames of ``frame_ids`` are not sent during the window (a silent node)."""

    def __init__(self, frame_ids: Sequence[int], start: float = math.inf, duration: float = 0.0,
                 trigger: Trigger | None = None, only_keepalive: bool = False) -> None:
        super().__init__(start, duration, trigger)
        self.frame_ids = frozenset(frame_ids)
        self.only_keepalive = only_keepalive

    def peer_frame(self, message: can.Message, now: float) -> can.Message | None:
        if message.arbitration_id not in self.frame_ids:
            return message
        if self.only_keepalive and (message.data[1] >> 4) != OperatorCommand.NONE:
            return message  # operator commands still pass, only keep-alives are lost
        if self.active(now):
            self.mark(now)
            return None
        if now < self.start:
            self.reference = now
        return message


class LostPerceptionCycle(Injection):
    """Exactly one perception cycle (its three frames) never arrives."""

    def __init__(self, trigger: Trigger | None = None, start: float = math.inf) -> None:
        super().__init__(start, 0.0, trigger)
        self._cycle_time = math.nan

    def peer_frame(self, message: can.Message, now: float) -> can.Message | None:
        if message.arbitration_id not in PERCEPTION_IDS:
            return message
        if math.isnan(self._cycle_time) and now >= self.start:
            self._cycle_time = now
        if now == self._cycle_time:
            self.mark(now)
            return None
        if now < self.start:
            self.reference = now
        return message


class PerceptionRewrite(Injection):
    """Perception frames rewritten during the window, CRC recomputed (valid frames)."""

    def __init__(self, mode: str, start: float = math.inf, duration: float = 0.0,
                 trigger: Trigger | None = None, cycles: int = 0) -> None:
        super().__init__(start, duration, trigger)
        if mode not in ("frozen-counter", "sensor-fault", "empty-cycle"):
            raise ValueError(f"unknown perception rewrite {mode!r}")
        self.mode = mode
        self.cycles = cycles  # empty-cycle: this many cycles instead of a window
        self._frozen = -1
        self._cycle_times: list[float] = []

    def _in_effect(self, now: float) -> bool:
        if self.cycles:
            if now < self.start:
                return False
            if now not in self._cycle_times and len(self._cycle_times) < self.cycles:
                self._cycle_times.append(now)
            return now in self._cycle_times
        return self.active(now)

    def peer_frame(self, message: can.Message, now: float) -> can.Message | None:
        if message.arbitration_id not in PERCEPTION_IDS:
            return message
        if not self._in_effect(now):
            if now < self.start:
                self.reference = now
                self._frozen = message.data[1] & 0x0F
            return message
        frame_id = message.arbitration_id
        if self.mode == "frozen-counter":
            edited = _copy(message)
            edited.data[1] = (edited.data[1] & 0xF0) | self._frozen
        elif frame_id == PERCEPTION_STATUS_ID:
            edited = _copy(message)
            if self.mode == "sensor-fault":
                edited.data[1] = (edited.data[1] & 0x3F) | (SENSOR_STATE_FAULT << 6)
            else:  # empty cycle: LeftValid and RightValid 0 (the lines carry no model)
                edited.data[1] &= ~0x30 & 0xFF
        else:
            return message
        _seal(edited.data, frame_id)
        if frame_id == PERCEPTION_STATUS_ID or self.mode == "frozen-counter":
            self.mark(now)
        return edited


class CrcCorruption(Injection):
    """Each perception frame in the window has its CRC byte corrupted with ``probability``."""

    def __init__(self, probability: float, seed: int, start: float = 0.0,
                 duration: float = math.inf) -> None:
        super().__init__(start, duration)
        self.probability = probability
        self._random = np.random.default_rng([seed, STREAM_FAULTS])
        self.frames_seen = 0

    def peer_frame(self, message: can.Message, now: float) -> can.Message | None:
        if message.arbitration_id not in PERCEPTION_IDS or not self.active(now):
            return message
        self.frames_seen += 1
        if self._random.random() >= self.probability:
            return message
        edited = _copy(message)
        edited.data[0] ^= int(self._random.integers(1, 256))  # never the right CRC
        self.mark(now)
        return edited


class MotorFaultCode(Injection):
    """The motor driver reports Fault with ``code`` and drives nothing during the window;
    afterwards it clears on the next Enable 0 command (as its command-timeout fault)."""

    def __init__(self, code: int, start: float = math.inf, duration: float = 0.0,
                 trigger: Trigger | None = None) -> None:
        super().__init__(start, duration, trigger)
        self.code = code

    def before_cycle(self, now: float, run: FaultBenchRun) -> None:
        if self.active(now):
            run.motor.fault_code = self.code

    def peer_frame(self, message: can.Message, now: float) -> can.Message | None:
        faulty = message.arbitration_id == WHEEL_STATUS_ID and message.data[1] & 0x20
        if faulty and (self.active(now) or not math.isnan(self.onset)):
            if math.isnan(self.onset):
                self.onset = now
            self.count += 1
        return message


class SendFailures(Injection):
    """The runtime's bus raises ``can.CanOperationError`` on sending ``frame_id``."""

    def __init__(self, frame_id: int = WHEEL_COMMAND_ID, start: float = math.inf,
                 duration: float = 0.0, trigger: Trigger | None = None) -> None:
        super().__init__(start, duration, trigger)
        self.frame_id = frame_id

    def send_fails(self, message: can.Message, now: float) -> bool:
        if message.arbitration_id != self.frame_id:
            return False
        if self.active(now):
            self.mark(now)
            return True
        if now < self.start:
            self.reference = now  # the last command the driver received
        return False


class ErrorFrames(Injection):
    """Error frames (bus-off class) received by the runtime's port at ``rate_hz``."""

    def __init__(self, rate_hz: float, error_class: int = CAN_ERROR_BUS_OFF,
                 start: float = math.inf, duration: float = 0.0,
                 trigger: Trigger | None = None) -> None:
        super().__init__(start, duration, trigger)
        self.rate_hz = rate_hz
        self.error_class = error_class
        self.times: list[float] = []

    def before_cycle(self, now: float, run: FaultBenchRun) -> None:
        while True:
            due = self.start + self.count / self.rate_hz
            if due > now or due >= self.end:
                return
            self.mark(due)
            self.times.append(due)
            run.put_on_bus(can.Message(timestamp=due, arbitration_id=self.error_class,
                                       is_error_frame=True, is_extended_id=False,
                                       data=bytearray(8), dlc=8))


class OperatorCommandAt(Injection):
    """The operator sends ``command`` once (ESTOP, RESET, START, RESUME, ...)."""

    def __init__(self, command: OperatorCommand, start: float = math.inf,
                 trigger: Trigger | None = None, after: Injection | None = None,
                 delay_s: float = 0.0) -> None:
        super().__init__(start, 0.0, trigger)
        self.command = command
        self.after = after  # start ``delay_s`` after that injection's start (or end)
        self.delay_s = delay_s

    def before_cycle(self, now: float, run: FaultBenchRun) -> None:
        if self.after is not None and math.isinf(self.start) and math.isfinite(self.after.end):
            self.start = self.after.end + self.delay_s
        if self.count or now < self.start:
            return
        self.mark(now)
        run.put_on_bus(run.operator.send(self.command, now))


class FrameFlood(Injection):
    """Foreign frames (IDs the controller does not consume) at ``rate_hz`` in the window,
    in time order with the peers' frames."""

    def __init__(self, rate_hz: float, frame_ids: Sequence[int], start: float = math.inf,
                 duration: float = 0.0, trigger: Trigger | None = None) -> None:
        super().__init__(start, duration, trigger)
        self.rate_hz = rate_hz
        self.frame_ids = tuple(frame_ids)
        self._run: FaultBenchRun | None = None
        self._payload = bytes(range(8))

    def _emit_until(self, now: float, inclusive: bool) -> None:
        run = self._run
        if run is None:
            return
        ids = self.frame_ids
        while True:
            due = self.start + self.count / self.rate_hz
            if due >= self.end or due > now or (due == now and not inclusive):
                return
            self.mark(due)
            run.put_on_bus(can.Message(timestamp=due, arbitration_id=ids[self.count % len(ids)],
                                       is_extended_id=False, data=self._payload, dlc=8))

    def peer_frame(self, message: can.Message, now: float) -> can.Message | None:
        self._emit_until(now, inclusive=False)  # flood frames stamped before this one
        return message

    def before_cycle(self, now: float, run: FaultBenchRun) -> None:
        self._run = run
        self._emit_until(now, inclusive=True)


class LoopStall(Injection):
    """The control process is blocked for ``duration`` right after the cycle at ``start``;
    the schedule follows ``firmware.rate_keeper.RateKeeper`` (service loop rules)."""

    def __init__(self, start: float = math.inf, duration: float = 0.0,
                 trigger: Trigger | None = None) -> None:
        super().__init__(start, duration, trigger)
        self.overruns = 0
        self.wake = math.nan  # when the loop ran again
        self.resumed_deadline = math.nan  # the cycle time it ran with


class _StallClock:
    """Simulated clock of the stalled process: sleeping ends no earlier than the unblock."""

    __slots__ = ("blocked_from", "blocked_until", "time")

    def __init__(self) -> None:
        self.time = 0.0
        self.blocked_from = math.inf
        self.blocked_until = -math.inf

    def now(self) -> float:
        return self.time

    def sleep_until(self, deadline: float) -> None:
        target = max(self.time, deadline)
        if self.blocked_from <= target < self.blocked_until:
            target = self.blocked_until
        self.time = target


def _wrapped_bus(bus: can.BusABC, run: FaultBenchRun) -> can.BusABC:
    """The runtime's own bus object with a ``send`` that may raise (the real error type)."""
    original = bus.send

    def send(message: can.Message, timeout: float | None = None) -> None:
        for injection in run.injections:
            if injection.send_fails(message, run.now):
                raise can.CanOperationError("injected: transmit failed (no ACK / bus off)")
        original(message, timeout)

    bus.send = send  # type: ignore[method-assign, assignment]
    return bus


@dataclass(slots=True)
class Observation:
    """The peer side's view, one entry per control cycle."""

    time: list[float] = field(default_factory=list)  # when the cycle ran (event time)
    cycle_time: list[float] = field(default_factory=list)  # the time it ran with
    delivered: list[bool] = field(default_factory=list)  # a WHEEL_COMMAND reached the driver
    enable: list[bool] = field(default_factory=list)
    left: list[float] = field(default_factory=list)  # decoded WHEEL_COMMAND, m/s
    right: list[float] = field(default_factory=list)
    nav_state: list[int] = field(default_factory=list)
    supervisor: list[int] = field(default_factory=list)
    faults: list[int] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    wheel_left: list[float] = field(default_factory=list)  # true wheel speeds of the robot
    wheel_right: list[float] = field(default_factory=list)
    motor_enabled: list[bool] = field(default_factory=list)  # the driver drives the wheels
    motor_fault_code: list[int] = field(default_factory=list)
    drained: list[int] = field(default_factory=list)  # frames the runtime took this cycle
    backlog: list[int] = field(default_factory=list)  # frames left in its receive queue
    cycle_wall_s: list[float] = field(default_factory=list)  # wall time of the cycle's work


class FaultBenchRun(BenchRun):
    """A bench run with injections; ``observation`` holds the peer side's view."""

    def __init__(self, scenario: ScenarioConfig, injections: Iterable[Injection],
                 port_filter: str = PORT_FILTER_NONE) -> None:
        if port_filter not in PORT_FILTERS:
            raise ValueError(f"port_filter must be one of {PORT_FILTERS}, got {port_filter!r}")
        self.injections: list[Injection] = list(injections)
        self.software_filter = port_filter == PORT_FILTER_PORT
        self.python_can_filters = port_filter == PORT_FILTER_PYTHON_CAN
        self.observation = Observation()
        self.runtime_bus: can.BusABC | None = None
        self._state_since: tuple[int, float] = (-1, 0.0)
        self._last_sequence = 0
        self._last_received = 0
        # When the motor driver switched its output on or off (seen at each WHEEL_STATUS).
        self.driver_switches: list[tuple[float, bool]] = [(0.0, False)]
        self._stall = next((item for item in self.injections if isinstance(item, LoopStall)),
                           None)
        self._clock = _StallClock()
        self._keeper: RateKeeper | None = None
        self._deadline = 0.0
        self._cycle_started = 0.0
        # After a latched fault the plain bench stops; keep running while commands are due.
        self._commands = [item for item in self.injections if isinstance(item, OperatorCommandAt)]
        super().__init__(scenario)
        if self._stall is not None:
            loop = scenario.loop
            self._keeper = RateKeeper(loop.rate_hz, self._clock, loop.lag_window_cycles,
                                      loop.lag_limit_fraction)

    # -- hooks of BenchRun ---------------------------------------------------------------
    def _open_runtime_bus(self, bus_config: BusConfig, receive_ids: tuple[int, ...]
                          ) -> can.BusABC:
        if self.python_can_filters:
            # python-can filters in BusABC.recv, as it does for pcan, slcan, gs_usb (and
            # kvaser with more than one filter): recv(0) returns None on a foreign frame.
            filters = [{"can_id": frame_id, "can_mask": STANDARD_ID_MASK, "extended": False}
                       for frame_id in receive_ids]
            opened: can.BusABC = CopyingVirtualBus(channel=bus_config.channel,
                                                   can_filters=filters,
                                                   preserve_timestamps=True)
        else:
            opened = super()._open_runtime_bus(bus_config, receive_ids)
        bus = _wrapped_bus(opened, self)
        self.runtime_bus = bus
        return bus

    def put_on_bus(self, message: can.Message) -> None:
        """A frame on the bus now, outside the injections (they produced it)."""
        BenchRun._send(self, message)

    def _send(self, message: can.Message) -> None:
        now = self.now
        result: can.Message | None = message
        for injection in self.injections:
            if result is None:
                break
            result = injection.peer_frame(result, now)
        if result is not None:
            BenchRun._send(self, result)
        if message.arbitration_id == WHEEL_STATUS_ID and \
                self.motor.enabled != self.driver_switches[-1][1]:
            self.driver_switches.append((now, self.motor.enabled))

    def _before_cycle(self, now: float) -> float:
        self._fire_triggers(now)
        for injection in self.injections:
            injection.before_cycle(now, self)
        self._cycle_started = time.perf_counter()
        if self._keeper is None:
            return now
        self.runtime.timing.lagging = self._keeper.lagging
        return round(self._deadline * MICROSECONDS) / MICROSECONDS

    def _next_control_us(self, nominal_us: int) -> int:
        keeper, stall = self._keeper, self._stall
        if keeper is None or stall is None:
            return nominal_us
        clock = self._clock
        clock.time = self.now + CYCLE_WORK_S  # the cycle just run took this long
        if stall.active(self.now) and math.isinf(clock.blocked_from):
            clock.blocked_from = clock.time
            clock.blocked_until = clock.time + stall.duration
            stall.mark(self.now)
            stall.reference = self.now  # its command is the last one the driver gets
        overruns = keeper.overruns
        self._deadline = keeper.wait()
        if keeper.overruns != overruns:
            stall.overruns += keeper.overruns - overruns
            stall.wake = clock.now()
            stall.resumed_deadline = self._deadline
        return round(clock.now() * MICROSECONDS)

    def _sample(self, now: float) -> None:
        self.observation.cycle_wall_s.append(time.perf_counter() - self._cycle_started)
        BenchRun._sample(self, now)
        observation = self.observation
        command = self.motor.decoder.record
        record = self.status.record
        state = self.robot.state
        observation.time.append(now)
        observation.cycle_time.append(self.trajectory.time[-1] if self._keeper is None
                                      else round(self._deadline * MICROSECONDS) / MICROSECONDS)
        observation.delivered.append(command.sequence != self._last_sequence)
        self._last_sequence = command.sequence
        observation.enable.append(command.enable)
        observation.left.append(command.left_speed)
        observation.right.append(command.right_speed)
        observation.nav_state.append(record.nav_state)
        observation.supervisor.append(record.supervisor)
        observation.faults.append(record.faults)
        observation.x.append(state.x)
        observation.y.append(state.y)
        left, right = self.robot.measured_speeds()
        observation.wheel_left.append(left)
        observation.wheel_right.append(right)
        observation.motor_enabled.append(self.motor.enabled)
        observation.motor_fault_code.append(self.motor.fault_code)
        received = self.runtime.frames_received
        observation.drained.append(received - self._last_received)
        self._last_received = received
        bus = self.runtime_bus
        queue = getattr(bus, "queue", None)
        observation.backlog.append(queue.qsize() if queue is not None else 0)

    def _finished(self, nav_state: int, supervisor: int) -> bool:  # type: ignore[override]
        if any(command.count == 0 for command in self._commands):
            return False
        return BenchRun._finished(nav_state, supervisor)

    # -- triggers ------------------------------------------------------------------------
    def _fire_triggers(self, now: float) -> None:
        state = self.status.record.nav_state
        if state != self._state_since[0]:
            self._state_since = (state, now)
        for injection in self.injections:
            trigger = injection.trigger
            if trigger is None or math.isfinite(injection.start):
                continue
            if state == trigger.state and now - self._state_since[1] >= trigger.after_s:
                injection.start = now


def run_with_faults(scenario: ScenarioConfig, injections: Iterable[Injection],
                    port_filter: str = PORT_FILTER_NONE) -> tuple[BenchResult, FaultBenchRun]:
    run = FaultBenchRun(scenario, injections, port_filter)
    return run.run(), run
