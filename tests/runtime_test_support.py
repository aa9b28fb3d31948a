"""A real Runtime on python-can's virtual bus with scripted peers and a simulated clock.

The peers (perception board, motor driver, operator) are the project's peer encoders on a
second virtual bus of the same channel; every frame the runtime sends in a cycle is read
back from that bus and decoded with the validating peer decoders, so a test sees exactly
what a motor driver on the bus would see.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from drivers.can_bus import BusPort, open_bus
from drivers.can_database import load_database
from drivers.candump_log import CandumpWriter
from drivers.peer_encoders import (
    ControllerStatusDecoder,
    ControllerStatusRecord,
    OperatorPeer,
    PerceptionPeer,
    WheelCommandDecoder,
    WheelCommandRecord,
    WheelStatusPeer,
)
from drivers.perception_board import LineModel
from firmware.config_loader import parse_config
from firmware.config_schema import BusConfig, RuntimeConfig
from firmware.errors import BusError
from firmware.nav_state import NavState
from firmware.runtime import Runtime
from firmware.supervisor import OperatorCommand

PERIOD = 0.01  # 100 Hz control loop (default)
PERCEPTION_EVERY = 3  # one perception cycle every 3 control cycles (≈ 33 Hz)
CONSTANT_STEERING = (0.8, 0.8)

_channels = itertools.count()


def line(first_x: float, first_y: float, last_x: float, last_y: float) -> LineModel:
    return LineModel(valid=True, first_x=first_x, first_y=first_y, last_x=last_x, last_y=last_y)


def corridor_lines() -> tuple[LineModel, LineModel]:
    """Inside a 3 m corridor, rows ahead: INITIAL goes FORWARD."""
    return line(-1.0, 1.5, 3.0, 1.5), line(-1.0, -1.5, 3.0, -1.5)


def row_end_lines() -> tuple[LineModel, LineModel]:
    """Both rows end behind the body (last x < −(1.0 + 0.5)): the end-of-row guard."""
    return line(-4.0, 1.5, -2.0, 1.5), line(-4.0, -1.5, -2.0, -1.5)


@dataclass(slots=True)
class CycleOutput:
    """What the runtime sent in one cycle, as decoded on the bus."""

    wheel: WheelCommandRecord
    status: ControllerStatusRecord
    frames: list[can.Message] = field(default_factory=list)


@dataclass(slots=True)
class PeerScript:
    """What the peers send before each control cycle (tests change it between cycles)."""

    lines: tuple[LineModel | None, LineModel | None] = field(default_factory=corridor_lines)
    perception: bool = True
    sensor_state: int = 0
    latency_ms: float = 20.0
    wheel_status: bool = True
    wheel_speeds: tuple[float, float] | None = None  # None: echo the last command
    motor_fault: bool = False
    motor_fault_code: int = 0
    extra: list[can.Message] = field(default_factory=list)  # sent once, before the next cycle


def make_config(text: str = "") -> RuntimeConfig:
    return parse_config(text, source="test.yaml")


class RuntimeRig:
    def __init__(self, config: RuntimeConfig | None = None, recorder: CandumpWriter | None = None,
                 bus_factory: Callable[[str], can.BusABC] | None = None) -> None:
        self.channel = f"rowpilot-runtime-test-{next(_channels)}"
        base = config or make_config()
        self.config = dataclasses.replace(
            base, bus=dataclasses.replace(base.bus, interface="virtual", channel=self.channel))
        self.bus_config = BusConfig(interface="virtual", channel=self.channel)
        ids = Runtime.receive_ids()
        if bus_factory is None:
            def factory() -> can.BusABC:
                return open_bus(self.bus_config, ids, preserve_timestamps=True)
        else:
            def factory() -> can.BusABC:
                return bus_factory(self.channel)
        self.port = BusPort(factory, self.config.bus.reopen_backoff_initial_s,
                            self.config.bus.reopen_backoff_max_s)
        self.runtime = Runtime(self.config, self.port, steering=lambda _p, _o: CONSTANT_STEERING,
                               recorder=recorder)
        self.peer_bus = open_bus(self.bus_config, (), preserve_timestamps=True)
        database = load_database()
        self.perception = PerceptionPeer(database)
        self.wheel_status = WheelStatusPeer(database)
        self.operator = OperatorPeer(database)
        self.wheel_decoder = WheelCommandDecoder(database)
        self.status_decoder = ControllerStatusDecoder(database)
        self.script = PeerScript()
        self.index = 0
        self.now = 0.0
        self.last: CycleOutput | None = None

    def close(self) -> None:
        self.peer_bus.shutdown()
        self.port.close()

    def __enter__(self) -> RuntimeRig:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- peers --------------------------------------------------------------------------
    def send(self, message: can.Message) -> None:
        self.peer_bus.send(message)

    def command(self, command: OperatorCommand, row_count: int = 0) -> None:
        """An OPERATOR_COMMAND consumed by the next cycle."""
        self.send(self.operator.message(command, row_count, self.now))

    def peer_frames(self, now: float) -> list[can.Message]:
        script = self.script
        frames: list[can.Message] = list(script.extra)
        script.extra.clear()
        if script.wheel_status:
            if script.wheel_speeds is None:
                record = self.wheel_decoder.record
                speeds = (record.left_speed, record.right_speed) if record.enable else (0.0, 0.0)
            else:
                speeds = script.wheel_speeds
            frames.append(self.wheel_status.message(speeds[0], speeds[1], True, script.motor_fault,
                                                    script.motor_fault_code, now))
        if script.perception and self.index % PERCEPTION_EVERY == 0:
            left, right = script.lines
            frames.extend(self.perception.cycle_messages(
                left, right, script.sensor_state, 2, script.latency_ms, now))
        return frames

    # -- cycles -------------------------------------------------------------------------
    def collect(self) -> CycleOutput:
        """Decode every frame the runtime sent since the last collect."""
        frames = []
        while (message := self.peer_bus.recv(0.0)) is not None:
            frames.append(message)
            self.wheel_decoder.handle(message)
            self.status_decoder.handle(message)
        output = CycleOutput(dataclasses.replace(self.wheel_decoder.record),
                             dataclasses.replace(self.status_decoder.record), frames)
        self.last = output
        return output

    def cycle(self) -> CycleOutput:
        """Peers send, then one control cycle at the next period boundary."""
        now = self.index * PERIOD
        self.now = now
        for message in self.peer_frames(now):
            self.send(message)
        self.runtime.cycle(now)
        self.index += 1
        self.now = self.index * PERIOD
        return self.collect()

    def run(self, cycles: int) -> list[CycleOutput]:
        return [self.cycle() for _ in range(cycles)]

    def run_until(self, condition: Callable[[CycleOutput], bool], limit: int = 1000
                  ) -> CycleOutput:
        for _ in range(limit):
            output = self.cycle()
            if condition(output):
                return output
        raise AssertionError(f"condition not reached in {limit} cycles; last {self.last}")

    def start_moving(self) -> CycleOutput:
        """START and drive until FORWARD with a non-zero wheel command."""
        self.run(3)
        self.command(OperatorCommand.START)
        return self.run_until(lambda output: output.status.nav_state == NavState.FORWARD
                              and output.wheel.left_speed > 0.1 and output.wheel.enable)


def moving(output: CycleOutput) -> bool:
    return output.wheel.left_speed != 0.0 or output.wheel.right_speed != 0.0


def stopped(output: CycleOutput) -> bool:
    return output.wheel.left_speed == 0.0 and output.wheel.right_speed == 0.0


class Unplugged(BusError):
    pass


class PluggableBus:
    """A bus factory whose interface can disappear (like a USB adapter pulled out)."""

    def __init__(self) -> None:
        self.plugged = True

    def __call__(self, channel: str) -> can.BusABC:
        if not self.plugged:
            raise Unplugged("interface gone")
        return open_bus(BusConfig(interface="virtual", channel=channel),
                        Runtime.receive_ids(), preserve_timestamps=True)
