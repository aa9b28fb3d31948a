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

    def _line_values(self, codec: MessageCodec, line: LineModel | None) -> list[float]:
        values = codec.new_values()
        if line is not None:
            values[codec.index("FirstX")] = line.first_x
            values[codec.index("FirstY")] = line.first_y
            values[codec.index("LastX")] = line.last_x
            values[codec.index("LastY")] = line.last_y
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
        status = self.status_codec.values_from({
            "LeftValid": 1.0 if left_valid else 0.0,
            "RightValid": 1.0 if right_valid else 0.0,
            "SensorState": sensor_state,
            "LineCount": line_count,
            "LatencyMs": latency_ms,
        })
        left_values = self._line_values(self.left_codec, left if left_valid else None)
        right_values = self._line_values(self.right_codec, right if right_valid else None)
        return (_frame(self.status_codec, status, timestamp, counter),
                _frame(self.left_codec, left_values, timestamp, counter),
                _frame(self.right_codec, right_values, timestamp, counter))


class WheelStatusPeer:
    """Encodes WHEEL_STATUS as the motor driver sends it."""

    def __init__(self, database: Database) -> None:
        self.codec = MessageCodec(database.get_message_by_name("WHEEL_STATUS"))

    def message(self, left_speed: float, right_speed: float, enabled: bool, fault: bool,
                fault_code: int, timestamp: float, counter: int | None = None) -> can.Message:
        values = self.codec.values_from({
            "Enabled": 1.0 if enabled else 0.0, "Fault": 1.0 if fault else 0.0,
            "FaultCode": fault_code, "LeftSpeed": left_speed, "RightSpeed": right_speed})
        return _frame(self.codec, values, timestamp, counter)


class OperatorPeer:
    """Encodes OPERATOR_COMMAND as the operator panel sends it."""

    def __init__(self, database: Database) -> None:
        self.codec = MessageCodec(database.get_message_by_name("OPERATOR_COMMAND"))

    def message(self, command: int, row_count: int, timestamp: float,
                counter: int | None = None) -> can.Message:
        values = self.codec.values_from({"Command": command, "RowCount": row_count})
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


class WheelCommandDecoder:
    """The motor driver's view of WHEEL_COMMAND, validated like every other frame."""

    def __init__(self, database: Database) -> None:
        self.codec = MessageCodec(database.get_message_by_name("WHEEL_COMMAND"))
        self.state: MessageState = state_for(self.codec)
        self.record = WheelCommandRecord()
        self._scratch = self.codec.new_values()

    def handle(self, message: can.Message) -> bool:
        if message.arbitration_id != self.codec.frame_id:
            return False
        values = self._scratch
        if not receive_frame(self.codec, self.state, message, values):
            return False
        record = self.record
        record.enable = values[self.codec.index("Enable")] != 0.0
        record.left_speed = values[self.codec.index("LeftSpeed")]
        record.right_speed = values[self.codec.index("RightSpeed")]
        record.counter = message.data[1] & 0x0F
        record.receive_time = message.timestamp
        record.sequence += 1
        return True


class ControllerStatusDecoder:
    """A listener's view of CONTROLLER_STATUS, validated like every other frame."""

    def __init__(self, database: Database) -> None:
        self.codec = MessageCodec(database.get_message_by_name("CONTROLLER_STATUS"))
        self.state: MessageState = state_for(self.codec)
        self.record = ControllerStatusRecord()
        self._scratch = self.codec.new_values()

    def handle(self, message: can.Message) -> bool:
        if message.arbitration_id != self.codec.frame_id:
            return False
        values = self._scratch
        if not receive_frame(self.codec, self.state, message, values):
            return False
        index = self.codec.index
        record = self.record
        record.nav_state = int(values[index("NavState")])
        record.supervisor = int(values[index("Supervisor")])
        record.sense = int(values[index("Sense")])
        record.faults = int(values[index("Faults")])
        record.row_index = int(values[index("RowIndex")])
        record.cycle_load_percent = values[index("CycleLoad")]
        record.counter = message.data[1] & 0x0F
        record.receive_time = message.timestamp
        record.sequence += 1
        return True
