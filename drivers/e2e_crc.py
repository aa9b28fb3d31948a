"""CRC-8/AUTOSAR for AUTOSAR E2E profile 2, table driven.

Polynomial 0x2F, init 0xFF, xor-out 0xFF, over bytes 1..7 of the payload followed by the
message's data ID. Equal to ``cantools.autosar.end_to_end.compute_profile2_crc`` (proved in
``tests/test_can_e2e_crc.py``) at a fraction of its cost.
"""

from __future__ import annotations

POLYNOMIAL = 0x2F
INITIAL = 0xFF
XOR_OUT = 0xFF


def _build_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLYNOMIAL) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


CRC8_TABLE: tuple[int, ...] = _build_table()


def profile2_crc(data: bytes | bytearray, data_id: int) -> int:
    """CRC of ``data[1:]`` followed by ``data_id`` (byte 0 is where the CRC goes)."""
    table = CRC8_TABLE
    crc = INITIAL
    for index in range(1, len(data)):
        crc = table[crc ^ data[index]]
    crc = table[crc ^ (data_id & 0xFF)]
    return crc ^ XOR_OUT


def profile2_crc8(data: bytes | bytearray, data_id: int) -> int:
    """Unrolled form of :func:`profile2_crc` for exactly 8-byte payloads (the hot path)."""
    table = CRC8_TABLE
    crc = table[0xFF ^ data[1]]
    crc = table[crc ^ data[2]]
    crc = table[crc ^ data[3]]
    crc = table[crc ^ data[4]]
    crc = table[crc ^ data[5]]
    crc = table[crc ^ data[6]]
    crc = table[crc ^ data[7]]
    return table[crc ^ data_id] ^ XOR_OUT
