"""The table CRC equals cantools' AUTOSAR E2E profile-2 CRC on every message."""

from __future__ import annotations

import random

import pytest
from cantools.autosar.end_to_end import compute_profile2_crc

from drivers.can_contract import MESSAGES, MessageContract
from drivers.e2e_crc import CRC8_TABLE, profile2_crc, profile2_crc8


def test_table_has_256_entries() -> None:
    assert len(CRC8_TABLE) == 256
    assert CRC8_TABLE[0] == 0 and CRC8_TABLE[1] == 0x2F


def test_autosar_check_value() -> None:
    # CRC-8/AUTOSAR check value over "123456789" is 0xDF (CRC catalogue)
    data = b"\x00" + b"12345678"
    assert profile2_crc(data, ord("9")) == 0xDF


@pytest.mark.parametrize("contract", MESSAGES, ids=lambda contract: contract.name)
def test_equal_to_cantools_on_random_payloads(contract: MessageContract) -> None:
    generator = random.Random(contract.frame_id)
    for _ in range(2000):
        payload = bytes(generator.randrange(256) for _ in range(8))
        expected = compute_profile2_crc(payload, contract.data_id)
        assert profile2_crc(payload, contract.data_id) == expected
        assert profile2_crc8(payload, contract.data_id) == expected


def test_every_data_id_and_edge_payloads() -> None:
    for data_id in range(256):
        for payload in (bytes(8), b"\xff" * 8, bytes(range(8))):
            assert profile2_crc8(payload, data_id) == compute_profile2_crc(payload, data_id)
