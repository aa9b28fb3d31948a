"""Per-message codec built once from the DBC: decode + validate and encode without cantools.

The layout of every signal (shift in the little-endian 64-bit word, mask, sign, scale,
offset, DBC range in raw units) is computed at start-up; the hot path is integer
arithmetic on one ``int.from_bytes`` of the payload plus the table CRC.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from cantools.database.can.message import Message

from drivers.can_database import data_id_of
from drivers.e2e_crc import profile2_crc8
from drivers.message_state import RejectReason
from firmware.errors import DatabaseError

FRAME_LENGTH = 8
CRC_SIGNAL = "Crc"
COUNTER_SIGNAL = "Counter"
COUNTER_MODULO = 16

_NO_CRCS = (-1,) * COUNTER_MODULO  # no CRC known yet for any counter value
_BAD_DLC = RejectReason.BAD_DLC
_BAD_CRC = RejectReason.BAD_CRC
_OUT_OF_RANGE = RejectReason.OUT_OF_RANGE

# (shift, mask, sign_bit, sign_span, raw_min, raw_max, scale, offset) per signal
_Layout = tuple[int, int, int, int, int, int, float, float]
# (index, shift, mask, sign_bit, sign_span, raw_min, raw_max, scale, offset) per signal
_DecodeLayout = tuple[int, int, int, int, int, int, int, float, float]
# (index, shift, mask, raw_min, raw_max, scale, offset, round-down limit, round-up limit,
#  raw value for NaN) per encoded signal: the clamping of ``_raw_of`` without a call
_EncodeLayout = tuple[int, int, int, int, int, float, float, float, float, int]


def _raw_bounds(length: int, signed: bool) -> tuple[int, int]:
    if signed:
        return -(1 << (length - 1)), (1 << (length - 1)) - 1
    return 0, (1 << length) - 1


def _plain_whole_range(layout: _Layout) -> bool:
    """Unsigned, scale 1, offset 0 and the DBC range is every raw value: decoding can
    neither refuse it nor change it."""
    _shift, mask, sign_bit, _span, raw_min, raw_max, scale, offset = layout
    return sign_bit == 0 and raw_min == 0 and raw_max == mask and scale == 1.0 and offset == 0.0


class MessageCodec:
    """Decodes, validates and encodes one DBC message (classic CAN, DLC 8, Intel signals)."""

    __slots__ = ("_counter_index", "_crc_index", "_crc_of_counter", "_crc_word",
                 "_decode_layouts", "_encode_layouts", "_encoded_fields", "_encoded_values",
                 "_encoders", "_fields_apart", "_layouts", "clamped", "data_id", "frame_id",
                 "maximums", "minimums", "name", "next_counter", "signal_names")

    def __init__(self, message: Message, data_id: int | None = None) -> None:
        if message.length != FRAME_LENGTH or message.is_extended_frame or message.is_fd:
            raise DatabaseError(f"{message.name}: rowpilot codecs need classic 8-byte frames")
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.data_id: int = data_id_of(message) if data_id is None else data_id
        self.signal_names: tuple[str, ...] = tuple(signal.name for signal in message.signals)
        self.clamped = 0  # encoded values that had to be clamped into the DBC range
        self.next_counter = 0
        layouts: list[_Layout] = []
        minimums: list[float] = []
        maximums: list[float] = []
        for signal in message.signals:
            if signal.byte_order != "little_endian":
                raise DatabaseError(f"{message.name}.{signal.name}: only Intel signals")
            scale = float(signal.scale)
            offset = float(signal.offset)
            raw_low, raw_high = _raw_bounds(signal.length, signal.is_signed)
            minimum = raw_low * scale + offset if signal.minimum is None else float(signal.minimum)
            maximum = raw_high * scale + offset if signal.maximum is None else float(signal.maximum)
            # DBC range in raw units; the epsilon absorbs decimal scales (0.005 · 4095 ...)
            raw_min = max(raw_low, math.ceil((minimum - offset) / scale - 1e-6))
            raw_max = min(raw_high, math.floor((maximum - offset) / scale + 1e-6))
            sign_bit = 1 << (signal.length - 1) if signal.is_signed else 0
            layouts.append((signal.start, (1 << signal.length) - 1, sign_bit, sign_bit << 1,
                            raw_min, raw_max, scale, offset))
            minimums.append(raw_min * scale + offset)
            maximums.append(raw_max * scale + offset)
        try:
            self._crc_index = self.signal_names.index(CRC_SIGNAL)
            self._counter_index = self.signal_names.index(COUNTER_SIGNAL)
        except ValueError as error:
            raise DatabaseError(f"{message.name}: needs Crc and Counter signals") from error
        crc_layout = layouts[self._crc_index]
        counter_layout = layouts[self._counter_index]
        if crc_layout[:2] != (0, 0xFF) or counter_layout[:2] != (8, 0x0F):
            raise DatabaseError(f"{message.name}: Crc must be 0|8 and Counter 8|4")
        self._layouts: tuple[_Layout, ...] = tuple(layouts)
        self._encode_layouts: tuple[tuple[int, _Layout], ...] = tuple(
            (index, layout) for index, layout in enumerate(layouts)
            if index not in (self._crc_index, self._counter_index))
        # Crc and Counter are read apart (the CRC check, the counter of MessageState): when
        # their DBC range is their whole raw range no range check can refuse them, and the
        # loop skips them (a third of its work on a line frame).
        self._fields_apart = all(_plain_whole_range(layouts[index])
                                 for index in (self._crc_index, self._counter_index))
        self._decode_layouts: tuple[_DecodeLayout, ...] = tuple(
            (index, *layout) for index, layout in enumerate(layouts)
            if not (self._fields_apart and index in (self._crc_index, self._counter_index)))
        self._encoders: tuple[_EncodeLayout, ...] = tuple(
            (index, layout[0], layout[1], layout[4], layout[5], layout[6], layout[7],
             layout[4] - 0.5, layout[5] + 0.5, min(max(0, layout[4]), layout[5]))
            for index, layout in self._encode_layouts)
        self.minimums: tuple[float, ...] = tuple(minimums)
        self.maximums: tuple[float, ...] = tuple(maximums)
        # The last value encoded per signal and its field in the word (raw, masked, shifted).
        # NaN equals nothing: a signal not yet encoded, or last clamped, is always computed.
        self._encoded_values: list[float] = [math.nan] * len(layouts)
        self._encoded_fields: list[int] = [0] * len(layouts)
        # A frame whose signals did not change differs from the last ones only in Counter:
        # its CRC is one of 16, kept per counter value while the rest of the word holds.
        self._crc_word = -1  # the word (Counter and Crc zero) the CRCs below belong to
        self._crc_of_counter: list[int] = list(_NO_CRCS)

    # --- helpers -----------------------------------------------------------------------
    def index(self, signal_name: str) -> int:
        """Position of a signal in the value lists of this codec (DBC order)."""
        try:
            return self.signal_names.index(signal_name)
        except ValueError as error:
            raise DatabaseError(f"{self.name} has no signal {signal_name}") from error

    @property
    def counter_index(self) -> int:
        return self._counter_index

    def new_values(self) -> list[float]:
        """A value list sized for this message, to preallocate once."""
        return [0.0] * len(self.signal_names)

    # --- decoding ----------------------------------------------------------------------
    def decode_into(self, data: bytes | bytearray, values: list[float]) -> RejectReason | None:
        """Check DLC, CRC and ranges and write the physical values into ``values``.

        On a reject ``values`` may be partly overwritten: decode into a scratch list.
        """
        if len(data) != FRAME_LENGTH:
            return _BAD_DLC
        if profile2_crc8(data, self.data_id) != data[0]:
            return _BAD_CRC
        word = int.from_bytes(data, "little")
        for (index, shift, mask, sign_bit, sign_span, raw_min, raw_max, scale,
             offset) in self._decode_layouts:
            raw = (word >> shift) & mask
            if raw & sign_bit:
                raw -= sign_span
            if raw < raw_min or raw > raw_max:
                return _OUT_OF_RANGE
            values[index] = raw * scale + offset
        if self._fields_apart:  # raw · 1 + 0, as the loop would write them
            values[self._crc_index] = float(data[0])
            values[self._counter_index] = float(data[1] & 0x0F)
        return None

    def decode(self, data: bytes | bytearray) -> dict[str, float]:
        """Validated decode into a new dict (tools and tests; not the hot path)."""
        values = self.new_values()
        reason = self.decode_into(data, values)
        if reason is not None:
            raise ValueError(f"{self.name}: frame rejected ({reason.name})")
        return dict(zip(self.signal_names, values, strict=True))

    # --- encoding ----------------------------------------------------------------------
    def _raw_of(self, value: float, layout: _Layout) -> int:
        """Raw value of one signal (the reference form of the loop in ``encode_into``)."""
        raw_min, raw_max, scale, offset = layout[4], layout[5], layout[6], layout[7]
        if value != value:  # NaN: send the value nearest to zero, counted
            self.clamped += 1
            return min(max(0, raw_min), raw_max)
        scaled = (value - offset) / scale
        if scaled <= raw_min - 0.5:
            self.clamped += 1
            return raw_min
        if scaled >= raw_max + 0.5:
            self.clamped += 1
            return raw_max
        return min(max(round(scaled), raw_min), raw_max)

    def encode_into(self, buffer: bytearray, values: Sequence[float],
                    counter: int | None = None) -> int:
        """Write the frame for ``values`` (DBC order; Crc/Counter entries ignored) into
        ``buffer``; fills Counter (own rolling counter unless given) and Crc. Returns the
        counter used. Values outside the DBC range are clamped (and counted)."""
        word = 0
        clamped = 0
        encoded_values = self._encoded_values
        encoded_fields = self._encoded_fields
        # ``_raw_of`` inlined: the same comparisons in the same order, without a call.
        for (index, shift, mask, raw_min, raw_max, scale, offset, low, high,
             nan_raw) in self._encoders:
            given = values[index]
            if given == encoded_values[index]:
                # Unchanged since the last frame (and not clamped then): the same field.
                # Equal numbers give the same raw value (±0.0 both round to 0).
                word |= encoded_fields[index]
                continue
            value = float(given)
            if value != value:  # NaN: send the value nearest to zero, counted
                clamped += 1
                raw = nan_raw
                given = math.nan
            else:
                scaled = (value - offset) / scale
                if scaled <= low:
                    clamped += 1
                    raw = raw_min
                    given = math.nan  # a clamp is counted on every frame: never reused
                elif scaled >= high:
                    clamped += 1
                    raw = raw_max
                    given = math.nan
                else:
                    raw = round(scaled)
                    if raw < raw_min:
                        raw = raw_min
                    elif raw > raw_max:
                        raw = raw_max
            field = (raw & mask) << shift
            word |= field
            encoded_values[index] = given
            encoded_fields[index] = field
        if clamped:
            self.clamped += clamped
        if counter is None:
            counter = self.next_counter
        counter &= 0x0F
        self.next_counter = (counter + 1) % COUNTER_MODULO
        if word != self._crc_word:  # other signal values: the CRCs known so far do not apply
            self._crc_word = word
            self._crc_of_counter[:] = _NO_CRCS
        word |= counter << 8
        buffer[0:FRAME_LENGTH] = word.to_bytes(FRAME_LENGTH, "little")
        crc = self._crc_of_counter[counter]
        if crc < 0:
            crc = self._crc_of_counter[counter] = profile2_crc8(buffer, self.data_id)
        buffer[0] = crc
        return counter

    def encode(self, values: Sequence[float], counter: int | None = None) -> bytearray:
        buffer = bytearray(FRAME_LENGTH)
        self.encode_into(buffer, values, counter)
        return buffer

    def values_from(self, signals: Mapping[str, float]) -> list[float]:
        """A value list from names (missing signals are 0); raises on unknown names."""
        values = self.new_values()
        for name, value in signals.items():
            values[self.index(name)] = float(value)
        return values
