"""A seeded generator of hostile CAN traffic around the rowpilot contract (issue 8).

Every generated frame carries the kind of mutation that made it, so accept and reject
counts can be reported per kind. Valid frames come from the project's peer encoders
(``drivers.peer_encoders``); every mutation starts from one of them or from random bytes.
The stream is a pure function of the seed (``random.Random``), timestamps included.

Kinds:
- ``valid``: valid frames in order (perception cycles of three frames, WHEEL_STATUS,
  OPERATOR_COMMAND); they keep the receivers' counters moving and must be accepted.
- ``foreign_id``: IDs near ours (±16) or anywhere in 0..0x7FF that are not ours, DLC 0..8.
- ``random_payload``: one of our IDs, DLC 8, random bytes (almost always a bad CRC).
- ``crc_fixed_payload``: random bytes with a correct CRC and a random counter (range and
  counter checks are what is left to refuse them).
- ``out_of_range``: a valid frame whose Command (7..15) or FaultCode (64..255) is outside
  the DBC range, CRC recomputed.
- ``short_dlc``: a valid frame cut to DLC 0..7.
- ``dlc_data_mismatch``: DLC 8 declared with fewer or more data bytes (a broken interface).
- ``fd``: the FD flag on a valid frame, FD lengths 8..64 (padding random).
- ``remote``: remote frames on our IDs, DLC 0..8.
- ``error_flag``: the error-frame flag on a valid frame.
- ``extended_id``: a valid frame's payload on the 29-bit twin of its ID (same number, or
  the 11-bit ID in the low bits of a larger 29-bit ID).
- ``bit_flip``: 1..4 flipped bits of a valid frame (CRC-8/AUTOSAR has Hamming distance 4
  at this length, so up to 3 flips are always caught; a 4-flip can pass).
- ``counter_repeat``: a valid frame with the counter of the last one of its ID (the same
  frame again, or new values under the old counter).
- ``counter_jump``: a valid frame whose counter skips 1..14 values (accepted, counted as a
  jump: lost frames are not an error by the SPEC).
- ``out_of_order``: the six frames of two perception cycles in a shuffled order.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass
from enum import IntEnum

import can
from cantools.database import Database

from drivers.can_database import load_database
from drivers.e2e_crc import profile2_crc
from drivers.peer_encoders import OperatorPeer, PerceptionPeer, WheelStatusPeer
from drivers.perception_board import LineModel

FRAME_SPACING_S = 0.0005  # 2,000 frames/s of simulated time: 20 frames per 100 Hz cycle
FD_LENGTHS = (8, 12, 16, 20, 24, 32, 48, 64)
STANDARD_ID_LIMIT = 0x800
COUNTER_MODULO = 16
LINE_LIMIT = 20.0  # m; inside the DBC range of the line coordinates


class FuzzKind(IntEnum):
    VALID = 0
    FOREIGN_ID = 1
    RANDOM_PAYLOAD = 2
    CRC_FIXED_PAYLOAD = 3
    OUT_OF_RANGE = 4
    SHORT_DLC = 5
    DLC_DATA_MISMATCH = 6
    FD = 7
    REMOTE = 8
    ERROR_FLAG = 9
    EXTENDED_ID = 10
    BIT_FLIP = 11
    COUNTER_REPEAT = 12
    COUNTER_JUMP = 13
    OUT_OF_ORDER = 14


# Relative weight of each mutation step (a step makes one frame, a valid perception cycle
# three and an out-of-order pair of cycles six).
KIND_WEIGHTS: dict[FuzzKind, int] = {
    FuzzKind.VALID: 14,
    FuzzKind.FOREIGN_ID: 8,
    FuzzKind.RANDOM_PAYLOAD: 6,
    FuzzKind.CRC_FIXED_PAYLOAD: 6,
    FuzzKind.OUT_OF_RANGE: 4,
    FuzzKind.SHORT_DLC: 5,
    FuzzKind.DLC_DATA_MISMATCH: 3,
    FuzzKind.FD: 5,
    FuzzKind.REMOTE: 5,
    FuzzKind.ERROR_FLAG: 4,
    FuzzKind.EXTENDED_ID: 5,
    FuzzKind.BIT_FLIP: 10,
    FuzzKind.COUNTER_REPEAT: 6,
    FuzzKind.COUNTER_JUMP: 5,
    FuzzKind.OUT_OF_ORDER: 3,
}


_SENT_VALID = frozenset((FuzzKind.VALID, FuzzKind.COUNTER_JUMP, FuzzKind.OUT_OF_ORDER))


@dataclass(slots=True)
class FuzzFrame:
    kind: FuzzKind
    message: can.Message


class FrameFuzzer:
    """Iterate :meth:`frames` for a seeded stream of :class:`FuzzFrame`."""

    def __init__(self, seed: int, database: Database | None = None,
                 spacing_s: float = FRAME_SPACING_S) -> None:
        self.database = database or load_database()
        self.random = random.Random(seed)
        self.spacing = spacing_s
        self.perception = PerceptionPeer(self.database)
        self.wheel = WheelStatusPeer(self.database)
        self.operator = OperatorPeer(self.database)
        self.status_id = self.perception.status_codec.frame_id
        self.line_ids = (self.perception.left_codec.frame_id,
                         self.perception.right_codec.frame_id)
        self.wheel_id = self.wheel.codec.frame_id
        self.operator_id = self.operator.codec.frame_id
        self.contract_ids: tuple[int, ...] = tuple(sorted(m.frame_id for m in self.database.messages))
        self.input_ids = (self.operator_id, self.status_id, *self.line_ids, self.wheel_id)
        self.data_ids: dict[int, int] = {
            codec.frame_id: codec.data_id for codec in (
                self.perception.status_codec, self.perception.left_codec,
                self.perception.right_codec, self.wheel.codec, self.operator.codec)}
        self._next_counter: dict[int, int] = {self.wheel_id: 0, self.operator_id: 0}
        self._last_frame: dict[int, can.Message] = {}
        self._time = 0.0
        self._kinds = list(KIND_WEIGHTS)
        self._weights = list(KIND_WEIGHTS.values())

    # -- valid frames -------------------------------------------------------------------
    def _line(self) -> LineModel | None:
        draw = self.random
        if draw.random() < 0.15:
            return None
        return LineModel(valid=True, first_x=draw.uniform(-LINE_LIMIT, LINE_LIMIT),
                         first_y=draw.uniform(-LINE_LIMIT, LINE_LIMIT),
                         last_x=draw.uniform(-LINE_LIMIT, LINE_LIMIT),
                         last_y=draw.uniform(-LINE_LIMIT, LINE_LIMIT))

    def _cycle(self, counter: int | None = None) -> list[can.Message]:
        draw = self.random
        frames = list(self.perception.cycle_messages(
            self._line(), self._line(), draw.randrange(4), draw.randrange(256),
            draw.randrange(200), self._time, counter))
        for message in frames:
            self._last_frame[message.arbitration_id] = message
        return frames

    def _single(self, frame_id: int, counter: int | None = None) -> can.Message:
        """A valid WHEEL_STATUS or OPERATOR_COMMAND with the next (or the given) counter."""
        draw = self.random
        if counter is None:
            counter = self._next_counter[frame_id]
        self._next_counter[frame_id] = (counter + 1) % COUNTER_MODULO
        if frame_id == self.wheel_id:
            message = self.wheel.message(draw.uniform(-3.0, 3.0), draw.uniform(-3.0, 3.0),
                                         draw.random() < 0.9, draw.random() < 0.05,
                                         draw.randrange(64) if draw.random() < 0.05 else 0,
                                         self._time, counter)
        else:
            command = draw.choice((0, 0, 0, 1, 2, 3, 4, 5, 6))
            message = self.operator.message(command, draw.randrange(256), self._time, counter)
        return message

    def _valid_frame(self, frame_id: int | None = None) -> can.Message:
        """One valid frame of any input ID (a perception frame is a whole cycle's first)."""
        if frame_id is None:
            frame_id = self.random.choice(self.input_ids)
        if frame_id in (self.wheel_id, self.operator_id):
            return self._single(frame_id)
        cycle = self._cycle()
        return cycle[(self.status_id, *self.line_ids).index(frame_id)]

    def _valid_step(self) -> list[can.Message]:
        draw = self.random.random()
        if draw < 0.5:
            return self._cycle()
        if draw < 0.85:
            return [self._single(self.wheel_id)]
        return [self._single(self.operator_id)]

    # -- mutations ----------------------------------------------------------------------
    def _with_crc(self, frame_id: int, data: bytearray) -> bytearray:
        data[0] = profile2_crc(data, self.data_ids[frame_id])
        return data

    def _copy(self, message: can.Message, **changes: object) -> can.Message:
        fields: dict[str, object] = {
            "timestamp": message.timestamp, "arbitration_id": message.arbitration_id,
            "is_extended_id": message.is_extended_id, "data": bytearray(message.data),
            "dlc": message.dlc}
        fields.update(changes)
        return can.Message(check=False, **fields)  # type: ignore[arg-type]

    def _foreign(self) -> can.Message:
        draw = self.random
        while True:
            if draw.random() < 0.7:
                frame_id = draw.choice(self.contract_ids) + draw.randint(-16, 16)
            else:
                frame_id = draw.randrange(STANDARD_ID_LIMIT)
            if 0 <= frame_id < STANDARD_ID_LIMIT and frame_id not in self.input_ids:
                break
        length = draw.randint(0, 8)
        return can.Message(timestamp=self._time, arbitration_id=frame_id, is_extended_id=False,
                           data=draw.randbytes(length), dlc=length, check=False)

    def _mutate(self, kind: FuzzKind) -> list[can.Message]:
        draw = self.random
        if kind is FuzzKind.VALID:
            return self._valid_step()
        if kind is FuzzKind.FOREIGN_ID:
            return [self._foreign()]
        if kind is FuzzKind.OUT_OF_ORDER:
            frames = self._cycle() + self._cycle()
            draw.shuffle(frames)
            return frames
        frame_id = draw.choice(self.input_ids)
        if kind is FuzzKind.RANDOM_PAYLOAD:
            return [can.Message(timestamp=self._time, arbitration_id=frame_id,
                                is_extended_id=False, data=draw.randbytes(8), dlc=8)]
        if kind is FuzzKind.CRC_FIXED_PAYLOAD:
            data = self._with_crc(frame_id, bytearray(draw.randbytes(8)))
            return [can.Message(timestamp=self._time, arbitration_id=frame_id,
                                is_extended_id=False, data=data, dlc=8)]
        if kind is FuzzKind.OUT_OF_RANGE:
            frame_id = draw.choice((self.wheel_id, self.operator_id))
            base = self._valid_frame(frame_id)
            data = bytearray(base.data)
            if frame_id == self.operator_id:
                data[1] = (data[1] & 0x0F) | (draw.randint(7, 15) << 4)  # Command 12|4
            else:
                data[2] = draw.randint(64, 255)  # FaultCode 16|8
            return [self._copy(base, data=self._with_crc(frame_id, data))]
        if kind is FuzzKind.COUNTER_REPEAT:
            last = self._last_frame.get(frame_id)
            if last is None or draw.random() < 0.5:
                if last is None:
                    last = self._valid_frame(frame_id)
                return [self._copy(last, timestamp=self._time)]
            counter = last.data[1] & 0x0F
            if frame_id in (self.wheel_id, self.operator_id):
                return [self._single(frame_id, counter)]
            cycle = self._cycle(counter)
            return [cycle[(self.status_id, *self.line_ids).index(frame_id)]]
        if kind is FuzzKind.COUNTER_JUMP:
            if frame_id in (self.wheel_id, self.operator_id):
                counter = (self._next_counter[frame_id] + draw.randint(1, 14)) % COUNTER_MODULO
                return [self._single(frame_id, counter)]
            counter = (self.perception.next_counter + draw.randint(1, 14)) % COUNTER_MODULO
            return self._cycle(counter)
        if kind is FuzzKind.REMOTE:
            length = draw.randint(0, 8)
            return [can.Message(timestamp=self._time, arbitration_id=frame_id,
                                is_extended_id=False, is_remote_frame=True, dlc=length,
                                check=False)]
        base = self._valid_frame(frame_id)
        if kind is FuzzKind.SHORT_DLC:
            length = draw.randint(0, 7)
            return [self._copy(base, data=bytearray(base.data[:length]), dlc=length)]
        if kind is FuzzKind.DLC_DATA_MISMATCH:
            length = draw.choice((0, 1, 2, 3, 4, 5, 6, 7, 9, 12))
            data = (bytearray(base.data) + bytearray(draw.randbytes(4)))[:length]
            return [self._copy(base, data=data, dlc=8)]
        if kind is FuzzKind.FD:
            length = draw.choice(FD_LENGTHS)
            data = bytearray(base.data) + bytearray(draw.randbytes(length - 8))
            return [self._copy(base, data=data, dlc=length, is_fd=True,
                               bitrate_switch=draw.random() < 0.5)]
        if kind is FuzzKind.ERROR_FLAG:
            return [self._copy(base, is_error_frame=True)]
        if kind is FuzzKind.EXTENDED_ID:
            extended_id = frame_id if draw.random() < 0.5 else (
                draw.randrange(1, 1 << 18) << 11) | frame_id
            return [self._copy(base, arbitration_id=extended_id, is_extended_id=True)]
        if kind is FuzzKind.BIT_FLIP:
            data = bytearray(base.data)
            for bit in draw.sample(range(64), draw.randint(1, 4)):
                data[bit >> 3] ^= 1 << (bit & 7)
            return [self._copy(base, data=data)]
        raise ValueError(f"unknown fuzz kind {kind!r}")

    def frames(self, count: int) -> Iterator[FuzzFrame]:
        """Exactly ``count`` frames (a step's tail beyond ``count`` is cut)."""
        produced = 0
        kinds, weights, draw = self._kinds, self._weights, self.random
        while produced < count:
            kind = draw.choices(kinds, weights)[0]
            for message in self._mutate(kind):
                if produced >= count:
                    return
                if kind in _SENT_VALID:  # what a counter repeat repeats
                    self._last_frame[message.arbitration_id] = message
                message.timestamp = self._time
                self._time += self.spacing
                produced += 1
                yield FuzzFrame(kind, message)
