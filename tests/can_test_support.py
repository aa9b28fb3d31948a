"""Shared helpers of the CAN tests: a pair of python-can virtual buses on one channel."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from contextlib import contextmanager

import can
from cantools.autosar.end_to_end import compute_profile2_crc

_channel_numbers = itertools.count()


@contextmanager
def virtual_pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    """(sender, receiver) on a fresh virtual channel; sender timestamps are kept."""
    channel = f"rowpilot-test-{next(_channel_numbers)}"
    sender = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True,
                     ignore_config=True)
    receiver = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True,
                       ignore_config=True)
    try:
        yield sender, receiver
    finally:
        sender.shutdown()
        receiver.shutdown()


def through_bus(sender: can.BusABC, receiver: can.BusABC, message: can.Message) -> can.Message:
    """Send one frame and return what arrived on the other side."""
    sender.send(message)
    received = receiver.recv(timeout=2.0)
    assert received is not None, "frame did not arrive on the virtual bus"
    return received


def with_data(message: can.Message, data: bytes | bytearray, **flags: object) -> can.Message:
    """A copy of ``message`` with other data and/or frame flags."""
    fields: dict[str, object] = {
        "timestamp": message.timestamp, "arbitration_id": message.arbitration_id,
        "is_extended_id": message.is_extended_id, "data": bytearray(data), "dlc": len(data),
        "check": False}
    fields.update(flags)
    return can.Message(**fields)  # type: ignore[arg-type]


def reference_crc(data: bytes | bytearray, data_id: int) -> int:
    """cantools' profile-2 CRC (the reference the table CRC is proved against)."""
    crc = compute_profile2_crc(bytes(data), data_id)
    assert crc is not None
    return int(crc)
