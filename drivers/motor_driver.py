"""Controller side of the motor driver: WHEEL_COMMAND out, WHEEL_STATUS in."""

from __future__ import annotations

import math
from dataclasses import dataclass

import can
from cantools.database import Database

from drivers.frame_receiver import receive_frame, state_for
from drivers.message_codec import FRAME_LENGTH, MessageCodec
from drivers.message_state import MessageState

WHEEL_COMMAND_NAME = "WHEEL_COMMAND"
WHEEL_STATUS_NAME = "WHEEL_STATUS"


@dataclass(slots=True)
class MotorFeedback:
    """The last accepted WHEEL_STATUS; rewritten in place."""

    left_speed: float = 0.0  # measured wheel rim speed, m/s
    right_speed: float = 0.0
    enabled: bool = False
    fault: bool = False
    fault_code: int = 0  # bit field, see FaultCode in the DBC
    receive_time: float = -math.inf
    sequence: int = 0  # accepted WHEEL_STATUS frames so far


class MotorDriver:
    """Encodes WHEEL_COMMAND into one reused frame and validates WHEEL_STATUS."""

    def __init__(self, database: Database) -> None:
        self.command_codec = MessageCodec(database.get_message_by_name(WHEEL_COMMAND_NAME))
        self.status_codec = MessageCodec(database.get_message_by_name(WHEEL_STATUS_NAME))
        self.feedback = MotorFeedback()
        self.status_state = state_for(self.status_codec)
        self.states: dict[int, MessageState] = {self.status_codec.frame_id: self.status_state}
        self.receive_ids: tuple[int, ...] = (self.status_codec.frame_id,)
        self.foreign_frames = 0
        self._message = can.Message(arbitration_id=self.command_codec.frame_id,
                                    is_extended_id=False, data=bytearray(FRAME_LENGTH),
                                    dlc=FRAME_LENGTH)
        self._command_values = self.command_codec.new_values()
        self._enable = self.command_codec.index("Enable")
        self._left_command = self.command_codec.index("LeftSpeed")
        self._right_command = self.command_codec.index("RightSpeed")
        self._scratch = self.status_codec.new_values()
        self._enabled = self.status_codec.index("Enabled")
        self._fault = self.status_codec.index("Fault")
        self._fault_code = self.status_codec.index("FaultCode")
        self._left_status = self.status_codec.index("LeftSpeed")
        self._right_status = self.status_codec.index("RightSpeed")

    def age(self, now: float) -> float:
        """Seconds since the last accepted WHEEL_STATUS (inf before any)."""
        return now - self.feedback.receive_time

    @property
    def clamped_commands(self) -> int:
        """Command values that were outside the DBC range (or NaN) and had to be clamped."""
        return self.command_codec.clamped

    def command_message(self, left_mps: float, right_mps: float, enable: bool,
                        timestamp: float) -> can.Message:
        """The WHEEL_COMMAND frame; the same ``can.Message`` every call, data rewritten."""
        values = self._command_values
        values[self._enable] = 1.0 if enable else 0.0
        values[self._left_command] = left_mps
        values[self._right_command] = right_mps
        message = self._message
        self.command_codec.encode_into(message.data, values)
        message.timestamp = timestamp
        return message

    def handle(self, message: can.Message) -> bool:
        """Take a received frame; True when it was an accepted WHEEL_STATUS."""
        if message.arbitration_id != self.status_codec.frame_id:
            self.foreign_frames += 1
            return False
        scratch = self._scratch
        if not receive_frame(self.status_codec, self.status_state, message, scratch):
            return False
        feedback = self.feedback
        feedback.left_speed = scratch[self._left_status]
        feedback.right_speed = scratch[self._right_status]
        feedback.enabled = scratch[self._enabled] != 0.0
        feedback.fault = scratch[self._fault] != 0.0
        feedback.fault_code = int(scratch[self._fault_code])
        feedback.receive_time = message.timestamp
        feedback.sequence += 1
        return True
