"""CopyingVirtualBus delivers exactly what python-can's VirtualBus delivers, as new objects."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import can
import pytest
from can.interfaces.virtual import VirtualBus

from drivers.can_bus import BusPort, open_bus
from drivers.virtual_bus import CopyingVirtualBus, open_copying_virtual_bus
from firmware.config_schema import BusConfig
from firmware.errors import BusError

_channels = itertools.count()
FIELDS = ("timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame",
          "channel", "dlc", "data", "is_fd", "is_rx", "bitrate_switch", "error_state_indicator")


def _frames() -> list[can.Message]:
    return [
        can.Message(timestamp=12.5, arbitration_id=0x200, is_extended_id=False,
                    data=bytearray(b"\x01\x02\x03\x04\x05\x06\x07\x08"), dlc=8),
        can.Message(timestamp=0.25, arbitration_id=0x1ABCDE, is_extended_id=True, data=[1, 2]),
        can.Message(timestamp=3.0, arbitration_id=0x300, is_extended_id=False,
                    is_remote_frame=True, dlc=8),
        can.Message(timestamp=4.0, arbitration_id=0x040, is_error_frame=True, data=[0, 0x30]),
        can.Message(timestamp=5.0, arbitration_id=0x123, is_extended_id=False, is_fd=True,
                    bitrate_switch=True, error_state_indicator=True, data=bytes(range(12))),
    ]


def _deliver(sender_class: type, receiver_class: type, message: can.Message,
             preserve_timestamps: bool = True) -> can.Message:
    channel = f"copy-test-{next(_channels)}"
    sender = sender_class(channel=channel, preserve_timestamps=preserve_timestamps)
    receiver = receiver_class(channel=channel)
    try:
        sender.send(message)
        received = receiver.recv(0.0)
        assert received is not None
        assert receiver.recv(0.0) is None
        return received
    finally:
        sender.shutdown()
        receiver.shutdown()


def _fields(message: can.Message) -> dict[str, object]:
    """Every field but the channel (each delivery here uses a channel of its own)."""
    assert isinstance(message.channel, str) and message.channel.startswith("copy-test-")
    return {name: getattr(message, name) for name in FIELDS if name != "channel"}


@pytest.mark.parametrize("index", range(len(_frames())))
@pytest.mark.parametrize("sender_class", [CopyingVirtualBus, VirtualBus])
def test_same_frame_as_virtual_bus_and_independent(index: int, sender_class: type) -> None:
    reference = _deliver(VirtualBus, VirtualBus, _frames()[index])
    message = _frames()[index]
    received = _deliver(sender_class, CopyingVirtualBus, message)
    assert _fields(received) == _fields(reference)
    assert type(received.data) is bytearray
    assert received is not message and received.data is not message.data
    if message.data:
        message.data[0] ^= 0xFF  # the sender reuses its buffer: the receiver's stays
        assert received.data == reference.data


def test_copying_sender_to_plain_receiver() -> None:
    message = _frames()[0]
    received = _deliver(CopyingVirtualBus, VirtualBus, message)
    assert _fields(received) == _fields(_deliver(VirtualBus, VirtualBus, _frames()[0]))


def test_timestamp_replaced_unless_preserved() -> None:
    received = _deliver(CopyingVirtualBus, VirtualBus, _frames()[0], preserve_timestamps=False)
    assert received.timestamp > 1e9  # time.time(), as VirtualBus does


def test_own_messages_and_every_receiver_get_a_copy() -> None:
    channel = f"copy-test-{next(_channels)}"
    sender = CopyingVirtualBus(channel=channel, receive_own_messages=True,
                               preserve_timestamps=True)
    first, second = VirtualBus(channel=channel), CopyingVirtualBus(channel=channel)
    try:
        message = _frames()[0]
        sender.send(message)
        own, one, two = sender.recv(0.0), first.recv(0.0), second.recv(0.0)
        assert own is not None and one is not None and two is not None
        assert not own.is_rx and one.is_rx and two.is_rx
        assert len({id(own), id(one), id(two), id(message)}) == 4
        assert len({id(own.data), id(one.data), id(two.data)}) == 3
    finally:
        for bus in (sender, first, second):
            bus.shutdown()


def _filtered_receptions(receiver_factory: Callable[[BusConfig, tuple[int, ...]], can.BusABC]
                         ) -> list[int | None]:
    config = BusConfig(interface="virtual", channel=f"copy-test-{next(_channels)}")
    receiver = receiver_factory(config, (0x200,))
    sender = open_copying_virtual_bus(config, (), preserve_timestamps=True)
    try:
        sender.send(can.Message(arbitration_id=0x201, is_extended_id=False, data=[1]))
        sender.send(can.Message(arbitration_id=0x200, is_extended_id=False, data=[2]))
        port = BusPort(lambda: receiver, accept_ids=(0x200,))
        received = [port.receive(0.0) for _ in range(3)]
        assert port.filtered_frames == 1
        return [None if message is None else message.arbitration_id for message in received]
    finally:
        sender.shutdown()
        receiver.shutdown()


def test_filters_apply_as_on_virtual_bus() -> None:
    # Software-filtered buses are filtered by BusPort, so a foreign frame does not use up a
    # zero-timeout receive (python-can's BusABC.recv would return None for it).
    copying = _filtered_receptions(lambda config, ids: open_copying_virtual_bus(config, ids))
    plain = _filtered_receptions(lambda config, ids: open_bus(config, ids))
    assert copying == plain == [0x200, None, None]


def test_closed_bus_refuses() -> None:
    bus = CopyingVirtualBus(channel=f"copy-test-{next(_channels)}")
    bus.shutdown()
    with pytest.raises(can.CanOperationError):
        bus.recv(0.0)
    with pytest.raises(can.CanOperationError):
        bus.send(can.Message(arbitration_id=1, data=[0]))


def test_full_queue_is_an_error_like_virtual_bus() -> None:
    channel = f"copy-test-{next(_channels)}"
    sender = CopyingVirtualBus(channel=channel)
    receiver = VirtualBus(channel=channel, rx_queue_size=1)
    try:
        sender.send(can.Message(arbitration_id=1, data=[0]))
        with pytest.raises(can.CanOperationError):
            sender.send(can.Message(arbitration_id=1, data=[0]), timeout=0.0)
    finally:
        sender.shutdown()
        receiver.shutdown()


def test_only_for_virtual_configurations() -> None:
    with pytest.raises(BusError):
        open_copying_virtual_bus(BusConfig(interface="socketcan"), ())
