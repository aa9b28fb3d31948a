"""Recorded-like CAN traffic around one runtime, on python-can's ``virtual`` bus.

What a field run in a corridor puts on the bus, at the bench's rates: WHEEL_STATUS at
100 Hz (5 ms after each control cycle, echoing the last WHEEL_COMMAND as measured speeds),
a perception cycle of three frames at 40 Hz (both row lines at ±1.5 m with a slow weave),
and one operator START at the beginning. The runtime drives FORWARD in steady state, so a
cycle does what a cycle in a pass does: drain frames, decode, fault checks, the state
machine with the fuzzy controller, the gate, two frames out. Used by
``tools.benchmarks.runtime_cycle`` and ``tests/test_runtime_allocation.py``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

from drivers.can_bus import BusPort, open_bus
from drivers.can_database import load_database
from drivers.peer_encoders import OperatorPeer, PerceptionPeer, WheelCommandDecoder, WheelStatusPeer
from drivers.perception_board import LineModel
from drivers.virtual_bus import open_copying_virtual_bus
from firmware.config_schema import BusConfig, RuntimeConfig
from firmware.runtime import Runtime, Steering
from firmware.supervisor import OperatorCommand

CONTROL_RATE_HZ = 100.0
PERCEPTION_RATE_HZ = 40.0
WHEEL_STATUS_PHASE_S = 0.005
LATENCY_MS = 20.0
SENSOR_OK = 0

_channels = itertools.count()


class RecordedLikeTraffic:
    """A runtime on its own virtual bus and the peers on a second bus of the same channel.

    ``frames_before(cycle)`` sends what is due before control cycle ``cycle`` (peers send
    first at equal times, as in the bench); ``collect()`` reads the runtime's two output
    frames back. Only ``runtime.cycle(time_of(cycle))`` between them is the runtime's work.
    """

    def __init__(self, config: RuntimeConfig | None = None, steering: Steering | None = None,
                 copying_bus: bool = True, weave: bool = True) -> None:
        config = config or RuntimeConfig()
        # No give-up in a long straight pass; a virtual bus of our own.
        config = dataclasses.replace(
            config, navigation=dataclasses.replace(config.navigation, pass_max_distance=10_000.0))
        database = load_database()
        bus_config = BusConfig(interface="virtual",
                               channel=f"rowpilot-traffic-{next(_channels)}")
        receive_ids = Runtime.receive_ids()
        if copying_bus:  # as the bench runs it (drivers/virtual_bus.py)
            self.port = BusPort(lambda: open_copying_virtual_bus(bus_config, receive_ids, True))
            self.peer_bus = open_copying_virtual_bus(bus_config, (), preserve_timestamps=True)
        else:  # python-can's VirtualBus as it comes (copy.deepcopy per receiver)
            self.port = BusPort.from_config(bus_config, receive_ids, preserve_timestamps=True)
            self.peer_bus = open_bus(bus_config, (), preserve_timestamps=True)
        self.runtime = Runtime(config, self.port, steering)
        self.perception = PerceptionPeer(database)
        self.wheels = WheelStatusPeer(database)
        self.operator = OperatorPeer(database)
        self.commands = WheelCommandDecoder(database)
        self._left = LineModel()
        self._right = LineModel()
        self._weave = weave  # off: the same lines every cycle (an exactly periodic input)
        self._perception_index = 0
        self._status_index = 0

    @staticmethod
    def time_of(cycle: int) -> float:
        return cycle / CONTROL_RATE_HZ

    def _perception_time(self, index: int) -> float:
        return index / PERCEPTION_RATE_HZ

    def _lines(self, now: float) -> None:
        # The robot weaves a little in the corridor.
        weave = 0.05 * math.sin(0.7 * now) if self._weave else 0.0
        slope = 0.02 * math.sin(0.3 * now) if self._weave else 0.0
        for line, intercept in ((self._left, 1.5 - weave), (self._right, -1.5 - weave)):
            line.valid = True
            line.first_x = 0.2
            line.last_x = 3.8
            line.first_y = intercept + slope * line.first_x
            line.last_y = intercept + slope * line.last_x
            line.slope = slope
            line.intercept = intercept

    def frames_before(self, cycle: int) -> int:
        """Send every peer frame stamped ≤ the time of ``cycle``; returns how many."""
        now = self.time_of(cycle)
        sent = 0
        if cycle == 0:
            self.peer_bus.send(self.operator.message(OperatorCommand.START, 0, now))
            sent += 1
        while self._status_index * 0.01 - WHEEL_STATUS_PHASE_S <= now + 1e-9:
            stamp = max(0.0, self._status_index * 0.01 - WHEEL_STATUS_PHASE_S)
            record = self.commands.record
            enabled = record.enable
            left = record.left_speed if enabled else 0.0
            right = record.right_speed if enabled else 0.0
            self.peer_bus.send(self.wheels.message(left, right, enabled, False, 0, stamp))
            self._status_index += 1
            sent += 1
        while self._perception_time(self._perception_index) <= now + 1e-9:
            stamp = self._perception_time(self._perception_index)
            self._lines(stamp)
            for message in self.perception.cycle_messages(self._left, self._right, SENSOR_OK,
                                                          2, LATENCY_MS, stamp):
                self.peer_bus.send(message)
                sent += 1
            self._perception_index += 1
        return sent

    def collect(self) -> int:
        """Read the runtime's outputs (WHEEL_COMMAND feeds the next WHEEL_STATUS)."""
        count = 0
        while True:
            message = self.peer_bus.recv(0.0)
            if message is None:
                return count
            self.commands.handle(message)
            count += 1

    def close(self) -> None:
        self.peer_bus.shutdown()
        self.port.close()
