"""The other side of the bus, for the simulator and tests: valid frames from the
perception board, the motor driver and the operator, and validating decoders for what the
controller sends. Same codecs as the controller side, so both ends agree bit for bit.

These allocate a new ``can.Message`` per frame (callers may keep them, e.g. a recorder).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import can
from cantools.database import Database

from drivers.frame_receiver import receive_frame, state_for
from drivers.message_codec import FRAME_LENGTH, MessageCodec
from drivers.message_state import MessageState
from drivers.perception_board import LEFT_LINE_NAME, RIGHT_LINE_NAME, STATUS_NAME, LineModel


def _frame(codec: MessageCodec, values: list[float], timestamp: float,
           counter: int | None = None) -> can.Message:
    data = bytearray(FRAME_LENGTH)
    codec.encode_into(data, values, counter)
    return can.Message(timestamp=timestamp, arbitration_id=codec.frame_id,
                       is_extended_id=False, data=data, dlc=FRAME_LENGTH)


class PerceptionPeer:
    """Encodes perception cycles: three frames with the same Counter."""

    def __init__(self, database: Database) -> None:
        self.status_codec = MessageCodec(database.get_message_by_name(STATUS_NAME))
        self.left_codec = MessageCodec(database.get_message_by_name(LEFT_LINE_NAME))
        self.right_codec = MessageCodec(database.get_message_by_name(RIGHT_LINE_NAME))
        self.next_counter = 0
        # Value lists reused for every cycle (each is encoded at once); indices looked up once.
        status = self.status_codec
        self._status_values = status.new_values()
        self._left_valid = status.index("LeftValid")
        self._right_valid = status.index("RightValid")
        self._sensor_state = status.index("SensorState")
        self._line_count = status.index("LineCount")
        self._latency = status.index("LatencyMs")
        self._line_values = (self.left_codec.new_values(), self.right_codec.new_values())
        self._line_indices = tuple(
            (codec.index("FirstX"), codec.index("FirstY"), codec.index("LastX"),
             codec.index("LastY")) for codec in (self.left_codec, self.right_codec))

    def _fill_line(self, side: int, line: LineModel | None) -> list[float]:
        values = self._line_values[side]
        values[:] = (0.0,) * len(values)
        if line is not None:
            first_x, first_y, last_x, last_y = self._line_indices[side]
            values[first_x] = line.first_x
            values[first_y] = line.first_y
            values[last_x] = line.last_x
            values[last_y] = line.last_y
        return values

    def cycle_messages(self, left: LineModel | None, right: LineModel | None,
                       sensor_state: int, line_count: int, latency_ms: float,
                       timestamp: float, counter: int | None = None,
                       ) -> tuple[can.Message, can.Message, can.Message]:
        """STATUS, LEFT_LINE, RIGHT_LINE of one cycle. A line is flagged valid when given
        and its ``valid`` is True; otherwise its frame carries zeros."""
        if counter is None:
            counter = self.next_counter
        counter &= 0x0F
        self.next_counter = (counter + 1) % 16
        left_valid = left is not None and left.valid
        right_valid = right is not None and right.valid
        status = self._status_values
        status[:] = (0.0,) * len(status)
        status[self._left_valid] = 1.0 if left_valid else 0.0
        status[self._right_valid] = 1.0 if right_valid else 0.0
        status[self._sensor_state] = float(sensor_state)
        status[self._line_count] = float(line_count)
        status[self._latency] = float(latency_ms)
        return (_frame(self.status_codec, status, timestamp, counter),
                _frame(self.left_codec, self._fill_line(0, left if left_valid else None),
                       timestamp, counter),
                _frame(self.right_codec, self._fill_line(1, right if right_valid else None),
                       timestamp, counter))


class WheelStatusPeer:
    """Encodes WHEEL_STATUS as the motor driver sends it."""

    def __init__(self, database: Database) -> None:
        self.codec = MessageCodec(database.get_message_by_name("WHEEL_STATUS"))
        self._values = self.codec.new_values()  # reused: each frame is encoded at once
        self._enabled = self.codec.index("Enabled")
        self._fault = self.codec.index("Fault")
        self._fault_code = self.codec.index("FaultCode")
        self._left = self.codec.index("LeftSpeed")
        self._right = self.codec.index("RightSpeed")

    def message(self, left_speed: float, right_speed: float, enabled: bool, fault: bool,
                fault_code: int, timestamp: float, counter: int | None = None) -> can.Message:
        values = self._values
        values[self._enabled] = 1.0 if enabled else 0.0
        values[self._fault] = 1.0 if fault else 0.0
        values[self._fault_code] = float(fault_code)
        values[self._left] = float(left_speed)
        values[self._right] = float(right_speed)
        return _frame(self.codec, values, timestamp, counter)


class OperatorPeer:
    """Encodes OPERATOR_COMMAND as the operator panel sends it."""

    def __init__(self, database: Database) -> None:
        self.codec = MessageCodec(database.get_message_by_name("OPERATOR_COMMAND"))
        self._values = self.codec.new_values()
        self._command = self.codec.index("Command")
        self._row_count = self.codec.index("RowCount")

    def message(self, command: int, row_count: int, timestamp: float,
                counter: int | None = None) -> can.Message:
        values = self._values
        values[self._command] = float(command)
        values[self._row_count] = float(row_count)
        return _frame(self.codec, values, timestamp, counter)


@dataclass(slots=True)
class WheelCommandRecord:
    enable: bool = False
    left_speed: float = 0.0
    right_speed: float = 0.0
    counter: int = -1
    receive_time: float = -math.inf
    sequence: int = 0


@dataclass(slots=True)
class ControllerStatusRecord:
    nav_state: int = 0
    supervisor: int = 0
    sense: int = 0  # DBC value: 0 forward, 1 backward
    faults: int = 0
    row_index: int = 0
    cycle_load_percent: float = 0.0
    counter: int = -1
    receive_time: float = -math.inf
    sequence: int = 0


class _ValidatingDecoder:
    """Validates one message like every other received frame, then lets the subclass read
    the decoded values into its record; counter, receive time and sequence are common."""

    record: WheelCommandRecord | ControllerStatusRecord

    def __init__(self, database: Database, name: str) -> None:
        self.codec = MessageCodec(database.get_message_by_name(name))
        self.state: MessageState = state_for(self.codec)
        self._scratch = self.codec.new_values()

    def handle(self, message: can.Message) -> bool:
        if message.arbitration_id != self.codec.frame_id:
            return False
        values = self._scratch
        if not receive_frame(self.codec, self.state, message, values):
            return False
        self._read(values)
        record = self.record
        record.counter = message.data[1] & 0x0F
        record.receive_time = message.timestamp
        record.sequence += 1
        return True

    def _read(self, values: list[float]) -> None:
        raise NotImplementedError


class WheelCommandDecoder(_ValidatingDecoder):
    """The motor driver's view of WHEEL_COMMAND, validated like every other frame."""

    def __init__(self, database: Database) -> None:
        super().__init__(database, "WHEEL_COMMAND")
        self.record: WheelCommandRecord = WheelCommandRecord()
        self._enable = self.codec.index("Enable")
        self._left = self.codec.index("LeftSpeed")
        self._right = self.codec.index("RightSpeed")

    def _read(self, values: list[float]) -> None:
        record = self.record
        record.enable = values[self._enable] != 0.0
        record.left_speed = values[self._left]
        record.right_speed = values[self._right]


class ControllerStatusDecoder(_ValidatingDecoder):
    """A listener's view of CONTROLLER_STATUS, validated like every other frame."""

    def __init__(self, database: Database) -> None:
        super().__init__(database, "CONTROLLER_STATUS")
        self.record: ControllerStatusRecord = ControllerStatusRecord()
        index = self.codec.index
        self._indices = (index("NavState"), index("Supervisor"), index("Sense"),
                         index("Faults"), index("RowIndex"), index("CycleLoad"))

    def _read(self, values: list[float]) -> None:
        nav_state, supervisor, sense, faults, row_index, cycle_load = self._indices
        record = self.record
        record.nav_state = int(values[nav_state])
        record.supervisor = int(values[supervisor])
        record.sense = int(values[sense])
        record.faults = int(values[faults])
        record.row_index = int(values[row_index])
        record.cycle_load_percent = values[cycle_load]
