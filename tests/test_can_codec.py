"""MessageCodec agrees with cantools bit for bit and fills Counter and Crc."""

from __future__ import annotations

import math
import random
from typing import Any

import pytest
from can_test_support import reference_crc

from drivers.can_contract import MESSAGES, MessageContract
from drivers.can_database import load_database
from drivers.message_codec import MessageCodec
from drivers.message_state import RejectReason


def _codec(name: str) -> MessageCodec:
    return MessageCodec(load_database().get_message_by_name(name))


def _random_values(contract: MessageContract, generator: random.Random) -> dict[str, float]:
    values: dict[str, float] = {}
    for signal in contract.signals:
        if signal.name in ("Crc", "Counter"):
            continue
        raw_low = math.ceil((signal.minimum - signal.offset) / signal.scale - 1e-6)
        raw_high = math.floor((signal.maximum - signal.offset) / signal.scale + 1e-6)
        values[signal.name] = generator.randint(raw_low, raw_high) * signal.scale + signal.offset
    return values


@pytest.mark.parametrize("contract", MESSAGES, ids=lambda contract: contract.name)
def test_round_trip_against_cantools(contract: MessageContract) -> None:
    database = load_database()
    message = database.get_message_by_frame_id(contract.frame_id)
    codec = MessageCodec(message)
    generator = random.Random(contract.frame_id)
    for _ in range(300):
        physical = _random_values(contract, generator)
        data = codec.encode(codec.values_from(physical))
        assert data[0] == reference_crc(data, contract.data_id)
        decoded: dict[str, Any] = dict(
            database.decode_message(contract.frame_id, bytes(data), decode_choices=False))  # type: ignore[arg-type]
        for name, value in physical.items():
            assert math.isclose(decoded[name], value, abs_tol=1e-9), name
        # and the other way: cantools encodes, we decode
        reference_data = bytearray(message.encode(decoded, strict=False))
        reference_data[0] = reference_crc(reference_data, contract.data_id)
        ours = codec.decode(reference_data)
        for name, value in physical.items():
            assert math.isclose(ours[name], value, abs_tol=1e-9), name


def test_counter_increments_per_message_and_wraps() -> None:
    status = _codec("WHEEL_STATUS")
    command = _codec("WHEEL_COMMAND")
    values = status.new_values()
    counters = [status.encode(values)[1] & 0x0F for _ in range(18)]
    assert counters == [*range(16), 0, 1]
    # another message keeps its own counter
    assert command.encode(command.new_values())[1] & 0x0F == 0


def test_explicit_counter_sets_the_next_one() -> None:
    codec = _codec("OPERATOR_COMMAND")
    assert codec.encode(codec.new_values(), counter=15)[1] & 0x0F == 15
    assert codec.encode(codec.new_values())[1] & 0x0F == 0


def test_encode_clamps_into_dbc_range_and_counts() -> None:
    codec = _codec("WHEEL_COMMAND")
    values = codec.values_from({"LeftSpeed": 99.0, "RightSpeed": -math.inf})
    decoded = codec.decode(codec.encode(values))
    assert decoded["LeftSpeed"] == pytest.approx(32.767)
    assert decoded["RightSpeed"] == pytest.approx(-32.768)
    assert codec.clamped == 2
    decoded = codec.decode(codec.encode(codec.values_from({"LeftSpeed": math.nan})))
    assert decoded["LeftSpeed"] == 0.0
    assert codec.clamped == 3


def test_enumeration_beyond_its_table_is_out_of_range() -> None:
    codec = _codec("OPERATOR_COMMAND")
    data = codec.encode(codec.values_from({"Command": 4}))
    data[1] = (data[1] & 0x0F) | (9 << 4)  # Command 9 does not exist
    data[0] = reference_crc(data, codec.data_id)
    assert codec.decode_into(data, codec.new_values()) is RejectReason.OUT_OF_RANGE


def test_bad_crc_and_bad_length() -> None:
    codec = _codec("PERCEPTION_LEFT_LINE")
    data = codec.encode(codec.values_from({"FirstX": 1.0, "LastX": 2.0}))
    values = codec.new_values()
    assert codec.decode_into(data, values) is None
    corrupted = bytearray(data)
    corrupted[5] ^= 0x10
    assert codec.decode_into(corrupted, values) is RejectReason.BAD_CRC
    assert codec.decode_into(data[:7], values) is RejectReason.BAD_DLC


def test_wrong_data_id_fails_the_crc() -> None:
    left = _codec("PERCEPTION_LEFT_LINE")
    right = _codec("PERCEPTION_RIGHT_LINE")
    data = left.encode(left.values_from({"FirstX": 1.0, "LastX": 2.0}))
    # same layout, different data ID: a frame cannot be mistaken for the other line
    assert right.decode_into(data, right.new_values()) is RejectReason.BAD_CRC
