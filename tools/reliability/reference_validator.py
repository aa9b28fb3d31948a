"""An independent receive validator written from SPEC §2, to judge the drivers against.

It shares no code with ``drivers/``: the DBC is parsed here with cantools, signals are
decoded with cantools (raw values), the CRC is ``cantools.autosar.end_to_end.
compute_profile2_crc`` and counters and perception cycles are tracked here. The SPEC's
rule: a received frame counts only if it has a standard ID, is not remote, not FD (and not
an error frame), has DLC 8 (and 8 data bytes), a right Crc, a Counter that does not repeat
the last accepted one of its ID and every value in its DBC range. A perception cycle
counts when its three frames arrived with the same Counter, with no accepted perception
frame of another Counter between them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from importlib import resources

import can
import cantools
from cantools.autosar.end_to_end import compute_profile2_crc
from cantools.database import Database

RECEIVER = "CONTROLLER"
PERCEPTION_PREFIX = "PERCEPTION_"
RANGE_TOLERANCE = 1e-9


class Verdict(IntEnum):
    """The validator's decision; reject names equal ``drivers.message_state.RejectReason``."""

    ACCEPTED = 0
    FOREIGN = 1  # not an ID the controller consumes: ignored
    WRONG_FRAME_TYPE = 2
    BAD_DLC = 3
    BAD_CRC = 4
    REPEATED_COUNTER = 5
    OUT_OF_RANGE = 6


@dataclass(slots=True)
class FrameVerdict:
    verdict: Verdict
    name: str = ""  # message name when the ID is one of the controller's inputs
    counter_jump: bool = False  # accepted, but the counter skipped values (lost frames)
    completed_cycle: bool = False  # this frame completed a perception cycle
    dropped_cycle: bool = False  # this frame discarded an unfinished perception cycle
    values: dict[str, float] = field(default_factory=dict)  # physical values when accepted


def load_reference_database() -> Database:
    text = resources.files("dbc").joinpath("rowpilot.dbc").read_text(encoding="utf-8")
    database = cantools.database.load_string(text, database_format="dbc")
    assert isinstance(database, Database)
    return database


class ReferenceValidator:
    def __init__(self, database: Database | None = None) -> None:
        database = database or load_reference_database()
        self.messages = {message.frame_id: message for message in database.messages
                         if RECEIVER in message.receivers}
        self.data_ids = {frame_id: int(message.dbc.attributes["DataId"].value)  # type: ignore[union-attr]
                         for frame_id, message in self.messages.items()}
        self.perception_ids = frozenset(frame_id for frame_id, message in self.messages.items()
                                        if message.name.startswith(PERCEPTION_PREFIX))
        self.last_counter: dict[int, int] = {}
        self.cycle_counter = -1
        self.cycle_values: dict[int, dict[str, float]] = {}
        self.completed_cycles = 0
        self.dropped_cycles = 0
        self.last_cycle: dict[str, dict[str, float]] = {}  # message name -> values
        # A lenient reading of "three frames with the same Counter" that also completes
        # interleaved cycles (S1 L1 S2 R1 ...): counted only, to explain the stricter rule.
        self.lenient_cycles = 0
        self._lenient: dict[int, set[int]] = {}

    def check(self, message: can.Message) -> FrameVerdict:
        definition = self.messages.get(message.arbitration_id)
        if definition is None:
            return FrameVerdict(Verdict.FOREIGN)
        name = definition.name
        if (message.is_extended_id or message.is_remote_frame or message.is_fd
                or message.is_error_frame):
            return FrameVerdict(Verdict.WRONG_FRAME_TYPE, name)
        data = bytes(message.data)
        if message.dlc != 8 or len(data) != 8:
            return FrameVerdict(Verdict.BAD_DLC, name)
        if compute_profile2_crc(data, self.data_ids[definition.frame_id]) != data[0]:
            return FrameVerdict(Verdict.BAD_CRC, name)
        decoded = definition.decode(data, decode_choices=False, scaling=False)
        assert isinstance(decoded, dict)  # a plain message, not a container
        raw = {signal: float(value) for signal, value in decoded.items()
               if isinstance(value, (int, float))}
        values: dict[str, float] = {}
        for signal in definition.signals:
            value = raw[signal.name] * float(signal.scale) + float(signal.offset)
            low = signal.minimum if signal.minimum is not None else -float("inf")
            high = signal.maximum if signal.maximum is not None else float("inf")
            if not low - RANGE_TOLERANCE <= value <= high + RANGE_TOLERANCE:
                return FrameVerdict(Verdict.OUT_OF_RANGE, name)
            values[signal.name] = value
        counter = int(raw["Counter"])
        last = self.last_counter.get(definition.frame_id)
        if last == counter:
            return FrameVerdict(Verdict.REPEATED_COUNTER, name)
        self.last_counter[definition.frame_id] = counter
        verdict = FrameVerdict(Verdict.ACCEPTED, name, values=values,
                               counter_jump=last is not None and counter != (last + 1) % 16)
        if definition.frame_id in self.perception_ids:
            self._assemble(definition.frame_id, counter, values, verdict)
        return verdict

    def _assemble(self, frame_id: int, counter: int, values: dict[str, float],
                  verdict: FrameVerdict) -> None:
        members = self._lenient.setdefault(counter, set())
        if frame_id in members:  # the counter came round again: an older, unfinished cycle
            members.clear()
        members.add(frame_id)
        if len(members) == len(self.perception_ids):
            self.lenient_cycles += 1
            members.clear()
        if self.cycle_values and counter != self.cycle_counter:
            self.dropped_cycles += 1
            verdict.dropped_cycle = True
            self.cycle_values = {}
        self.cycle_counter = counter
        self.cycle_values[frame_id] = values
        if len(self.cycle_values) == len(self.perception_ids):
            self.completed_cycles += 1
            verdict.completed_cycle = True
            self.last_cycle = {self.messages[member].name: member_values
                               for member, member_values in self.cycle_values.items()}
            self.cycle_values = {}
