"""Encoder of CONTROLLER_STATUS, the controller's own status frame."""

from __future__ import annotations

import can
from cantools.database import Database

from drivers.message_codec import FRAME_LENGTH, MessageCodec

CONTROLLER_STATUS_NAME = "CONTROLLER_STATUS"


class ControllerStatusEncoder:
    """Builds CONTROLLER_STATUS into one reused ``can.Message``."""

    def __init__(self, database: Database) -> None:
        self.codec = MessageCodec(database.get_message_by_name(CONTROLLER_STATUS_NAME))
        self._message = can.Message(arbitration_id=self.codec.frame_id, is_extended_id=False,
                                    data=bytearray(FRAME_LENGTH), dlc=FRAME_LENGTH)
        self._values = self.codec.new_values()
        self._nav_state = self.codec.index("NavState")
        self._supervisor = self.codec.index("Supervisor")
        self._sense = self.codec.index("Sense")
        self._faults = self.codec.index("Faults")
        # Every bit the DBC defines (its range is the OR of all of them); no bit is dropped.
        self._fault_mask = int(self.codec.maximums[self._faults])
        self._row_index = self.codec.index("RowIndex")
        self._cycle_load = self.codec.index("CycleLoad")

    def message(self, nav_state: int, supervisor: int, sense: int, faults: int,
                row_index: int, cycle_load_percent: float, timestamp: float) -> can.Message:
        """The frame for these values; the same ``can.Message`` every call.

        ``sense`` is the runtime's direction: +1 (or 0) forward, −1 backward; it is sent as
        the DBC value 0 FORWARD / 1 BACKWARD. ``row_index`` and ``cycle_load_percent``
        saturate at the DBC maximum (255, 127.5 %).
        """
        values = self._values
        values[self._nav_state] = nav_state
        values[self._supervisor] = supervisor
        values[self._sense] = 1.0 if sense < 0 else 0.0
        values[self._faults] = faults & self._fault_mask
        values[self._row_index] = row_index
        values[self._cycle_load] = cycle_load_percent
        message = self._message
        self.codec.encode_into(message.data, values)
        message.timestamp = timestamp
        return message
