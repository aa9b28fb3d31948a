"""Receiver of the perception board: three frames per cycle, assembled by Counter."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import can
from cantools.database import Database

from drivers.frame_receiver import receive_frame, state_for
from drivers.message_codec import MessageCodec
from drivers.message_state import MessageState, RejectReason

STATUS_NAME = "PERCEPTION_STATUS"
LEFT_LINE_NAME = "PERCEPTION_LEFT_LINE"
RIGHT_LINE_NAME = "PERCEPTION_RIGHT_LINE"
MINIMUM_LINE_LENGTH = 0.1  # m along x; shorter lines are degenerate (SPEC §1)
_STATUS, _LEFT, _RIGHT = 0, 1, 2
_PARTS = 3


@dataclass(slots=True)
class LineModel:
    """A row line segment in the robot frame; y = slope · x + intercept. Only meaningful
    when ``valid``."""

    valid: bool = False
    first_x: float = 0.0
    first_y: float = 0.0
    last_x: float = 0.0
    last_y: float = 0.0
    slope: float = 0.0
    intercept: float = 0.0

    def clear(self) -> None:
        self.valid = False
        self.first_x = self.first_y = self.last_x = self.last_y = 0.0
        self.slope = self.intercept = 0.0


@dataclass(slots=True)
class PerceptionSnapshot:
    """The last complete perception cycle; rewritten in place on each new cycle."""

    left: LineModel = field(default_factory=LineModel)
    right: LineModel = field(default_factory=LineModel)
    sensor_state: int = 3  # NOT_READY until the first cycle
    line_count: int = 0
    latency_ms: float = 0.0
    counter: int = -1
    receive_time: float = -math.inf  # timestamp of the frame that completed the cycle
    sequence: int = 0  # complete cycles published so far


class PerceptionBoard:
    """Validates PERCEPTION_STATUS / LEFT_LINE / RIGHT_LINE and publishes whole cycles."""

    def __init__(self, database: Database,
                 minimum_line_length: float = MINIMUM_LINE_LENGTH) -> None:
        names = (STATUS_NAME, LEFT_LINE_NAME, RIGHT_LINE_NAME)
        self.codecs: tuple[MessageCodec, ...] = tuple(
            MessageCodec(database.get_message_by_name(name)) for name in names)
        self._slot_of: dict[int, int] = {codec.frame_id: slot
                                         for slot, codec in enumerate(self.codecs)}
        self._state_of_slot: tuple[MessageState, ...] = tuple(
            state_for(codec) for codec in self.codecs)
        self.states: dict[int, MessageState] = {
            codec.frame_id: state for codec, state in zip(self.codecs, self._state_of_slot,
                                                          strict=True)}
        self.receive_ids: tuple[int, ...] = tuple(codec.frame_id for codec in self.codecs)
        self.snapshot = PerceptionSnapshot()
        self.dropped_cycles = 0
        self.degenerate_lines = 0
        self.foreign_frames = 0  # frames with an ID that is not ours (ignored)
        self._minimum_line_length = minimum_line_length - 1e-9  # raw 0.005 steps are inexact
        self._scratch = self.codecs[_STATUS].new_values()
        self._pending: tuple[list[float], ...] = tuple(codec.new_values()
                                                       for codec in self.codecs)
        self._present = [False] * _PARTS
        self._pending_count = 0
        self._pending_counter = -1
        status = self.codecs[_STATUS]
        line = self.codecs[_LEFT]
        self._left_valid = status.index("LeftValid")
        self._right_valid = status.index("RightValid")
        self._sensor_state = status.index("SensorState")
        self._line_count = status.index("LineCount")
        self._latency = status.index("LatencyMs")
        self._first_x = line.index("FirstX")
        self._first_y = line.index("FirstY")
        self._last_x = line.index("LastX")
        self._last_y = line.index("LastY")

    def age(self, now: float) -> float:
        """Seconds since the last complete cycle (inf before any)."""
        return now - self.snapshot.receive_time

    def handle(self, message: can.Message) -> bool:
        """Take one received frame; True when it completed a new cycle (snapshot updated)."""
        slot = self._slot_of.get(message.arbitration_id)
        if slot is None:
            self.foreign_frames += 1
            return False
        scratch = self._scratch
        if not receive_frame(self.codecs[slot], self._state_of_slot[slot], message, scratch):
            return False
        counter = message.data[1] & 0x0F
        if self._pending_count and counter != self._pending_counter:
            self._drop_pending()
        self._pending_counter = counter
        self._pending[slot][:] = scratch
        if not self._present[slot]:
            self._present[slot] = True
            self._pending_count += 1
        if self._pending_count < _PARTS:
            return False
        self._publish(counter, message.timestamp)
        return True

    def _drop_pending(self) -> None:
        self.dropped_cycles += 1
        for slot in range(_PARTS):
            if self._present[slot]:
                self._state_of_slot[slot].reject(RejectReason.INCOMPLETE_CYCLE)
                self._present[slot] = False
        self._pending_count = 0

    def _publish(self, counter: int, receive_time: float) -> None:
        status = self._pending[_STATUS]
        snapshot = self.snapshot
        self._publish_line(snapshot.left, status[self._left_valid] != 0.0, self._pending[_LEFT])
        self._publish_line(snapshot.right, status[self._right_valid] != 0.0,
                           self._pending[_RIGHT])
        snapshot.sensor_state = int(status[self._sensor_state])
        snapshot.line_count = int(status[self._line_count])
        snapshot.latency_ms = status[self._latency]
        snapshot.counter = counter
        snapshot.receive_time = receive_time
        snapshot.sequence += 1
        self._present[_STATUS] = self._present[_LEFT] = self._present[_RIGHT] = False
        self._pending_count = 0

    def _publish_line(self, line: LineModel, flagged_valid: bool, values: list[float]) -> None:
        if not flagged_valid:  # the frame carries no model
            line.clear()
            return
        first_x = values[self._first_x]
        first_y = values[self._first_y]
        last_x = values[self._last_x]
        last_y = values[self._last_y]
        line.first_x, line.first_y, line.last_x, line.last_y = first_x, first_y, last_x, last_y
        length_x = last_x - first_x
        if length_x < self._minimum_line_length:
            # degenerate (or reversed) segment: the points stay for diagnostics only
            self.degenerate_lines += 1
            line.valid = False
            line.slope = line.intercept = 0.0
            return
        slope = (last_y - first_y) / length_x
        line.valid = True
        line.slope = slope
        line.intercept = first_y - slope * first_x
