"""Receiver of OPERATOR_COMMAND (operator panel or supervisor computer)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import can
from cantools.database import Database

from drivers.frame_receiver import receive_frame, state_for
from drivers.message_codec import MessageCodec
from drivers.message_state import MessageState

OPERATOR_COMMAND_NAME = "OPERATOR_COMMAND"


@dataclass(slots=True)
class OperatorCommandRecord:
    """The last accepted OPERATOR_COMMAND; rewritten in place."""

    # The Command value (DBC VAL_ table; firmware.supervisor.OperatorCommand names them).
    command: int = 0
    row_count: int = 0  # corridors to drive; 0 = as configured
    receive_time: float = -math.inf
    sequence: int = 0  # accepted frames so far (keep-alives included)


class OperatorLink:
    """Validates OPERATOR_COMMAND frames into ``command``."""

    def __init__(self, database: Database) -> None:
        self.codec = MessageCodec(database.get_message_by_name(OPERATOR_COMMAND_NAME))
        self.command = OperatorCommandRecord()
        self.state = state_for(self.codec)
        self.states: dict[int, MessageState] = {self.codec.frame_id: self.state}
        self.receive_ids: tuple[int, ...] = (self.codec.frame_id,)
        self.foreign_frames = 0
        self._scratch = self.codec.new_values()
        self._command = self.codec.index("Command")
        self._row_count = self.codec.index("RowCount")

    def age(self, now: float) -> float:
        """Seconds since the last accepted command or keep-alive (inf before any)."""
        return now - self.command.receive_time

    def handle(self, message: can.Message) -> bool:
        """Take a received frame; True when it was an accepted OPERATOR_COMMAND."""
        if message.arbitration_id != self.codec.frame_id:
            self.foreign_frames += 1
            return False
        scratch = self._scratch
        if not receive_frame(self.codec, self.state, message, scratch):
            return False
        record = self.command
        record.command = int(scratch[self._command])
        record.row_count = int(scratch[self._row_count])
        record.receive_time = message.timestamp
        record.sequence += 1
        return True
