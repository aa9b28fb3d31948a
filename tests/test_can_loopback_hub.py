"""The loopback hub connects python-can socketcand buses in different processes."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from collections.abc import Iterator

import can
import pytest

from drivers.can_bus import BusPort, open_bus
from drivers.can_database import load_database
from drivers.peer_encoders import PerceptionPeer
from drivers.perception_board import LineModel, PerceptionBoard
from drivers.socketcand_timestamps import sendtime_command
from firmware.config_schema import BusConfig
from tools.loopback_hub import LoopbackHub, format_frame, parse_send


@pytest.fixture()
def hub() -> Iterator[LoopbackHub]:
    with LoopbackHub(port=0) as running:
        yield running


def _client(hub: LoopbackHub, channel: str = "vcan0") -> can.BusABC:
    return can.Bus(interface="socketcand", host="127.0.0.1", port=hub.port, channel=channel,
                   ignore_config=True)


def _receive_all(bus: can.BusABC, count: int) -> list[can.Message]:
    received: list[can.Message] = []
    for _ in range(count):
        message = bus.recv(timeout=5.0)
        assert message is not None, f"only {len(received)} of {count} frames arrived"
        received.append(message)
    return received


def test_protocol_text() -> None:
    assert parse_send("send 101 8 1 2 3 4 5 6 7 ff") == ("101", None, bytes([1, 2, 3, 4, 5, 6,
                                                                            7, 255]))
    assert parse_send("sendtime 12345678 12.500000 2 a b") == ("12345678", 12.5, b"\x0a\x0b")
    assert format_frame("101", 1.25, b"\x01\xab") == "< frame 101 1.250000 01AB >"
    with pytest.raises(ValueError):
        parse_send("send 101 3 1 2")
    with pytest.raises(ValueError):
        parse_send("send 800 0")
    message = can.Message(arbitration_id=0x10, data=b"\x01\x02", is_extended_id=False,
                          timestamp=3.0)
    assert sendtime_command(message) == "< sendtime 010 3.000000 2 01 02 >"


def test_refuses_non_loopback() -> None:
    with pytest.raises(ValueError):
        LoopbackHub(host="0.0.0.0")


SENDER = textwrap.dedent("""
    import can, sys
    from drivers.socketcand_timestamps import TimestampedSocketcandBus
    port = int(sys.argv[1])
    plain = can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="vcan0",
                    ignore_config=True)
    plain.send(can.Message(arbitration_id=0x100, data=bytes(range(8)), is_extended_id=False))
    plain.send(can.Message(arbitration_id=0x1ABCDEF, data=b"\\x05", is_extended_id=True))
    stamped = TimestampedSocketcandBus(channel="vcan0", host="127.0.0.1", port=port)
    stamped.send(can.Message(arbitration_id=0x210, data=bytes(8), is_extended_id=False,
                             timestamp=12.345678))
    plain.shutdown()
    stamped.shutdown()
""")


def test_frames_cross_processes(hub: LoopbackHub) -> None:
    receiver = _client(hub)
    elsewhere = _client(hub, channel="vcan1")
    try:
        subprocess.run([sys.executable, "-c", SENDER, str(hub.port)], check=True, timeout=30)
        # frames from different connections may interleave in any order
        by_id = {message.arbitration_id: message for message in _receive_all(receiver, 3)}
        plain, extended, stamped = by_id[0x100], by_id[0x1ABCDEF], by_id[0x210]
        assert plain.arbitration_id == 0x100 and not plain.is_extended_id
        assert bytes(plain.data) == bytes(range(8)) and plain.dlc == 8
        assert extended.arbitration_id == 0x1ABCDEF and extended.is_extended_id
        assert bytes(extended.data) == b"\x05"
        assert stamped.arbitration_id == 0x210
        assert stamped.timestamp == pytest.approx(12.345678, abs=1e-6)  # sender's clock kept
        assert elsewhere.recv(timeout=0.1) is None  # other channel: nothing
    finally:
        receiver.shutdown()
        elsewhere.shutdown()


def test_no_echo_to_the_sender(hub: LoopbackHub) -> None:
    first, second = _client(hub), _client(hub)
    try:
        first.send(can.Message(arbitration_id=0x300, data=bytes(8), is_extended_id=False))
        assert _receive_all(second, 1)[0].arbitration_id == 0x300
        assert first.recv(timeout=0.1) is None
    finally:
        first.shutdown()
        second.shutdown()


def test_perception_cycle_through_the_hub(hub: LoopbackHub) -> None:
    database = load_database()
    board = PerceptionBoard(database)
    config = BusConfig(interface="socketcand", channel="vcan0", port=hub.port)
    receiver = BusPort.from_config(config, board.receive_ids)
    sender = open_bus(config, [], preserve_timestamps=True)
    try:
        peer = PerceptionPeer(database)
        line = LineModel(True, -1.0, 1.5, 3.0, 1.5)
        for frame in peer.cycle_messages(line, None, 0, 1, 8, timestamp=0.025):
            sender.send(frame)
        sender.send(can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False))
        frames = [receiver.receive(5.0) for _ in range(3)]
        completed = [board.handle(message) for message in frames if message is not None]
        assert completed == [False, False, True]
        assert board.snapshot.receive_time == pytest.approx(0.025)
        assert board.snapshot.left.valid and board.snapshot.left.intercept == pytest.approx(1.5)
        assert receiver.receive(0.2) is None  # 0x555 filtered out (counted)
        assert receiver.filtered_frames == 1
    finally:
        receiver.close()
        sender.shutdown()
