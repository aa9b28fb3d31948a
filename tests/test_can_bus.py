"""open_bus and BusPort on python-can virtual buses: filters, failures, error frames."""

from __future__ import annotations

import can
import pytest
from can_test_support import virtual_pair

from drivers.can_bus import CAN_ERROR_BUS_OFF, BusPort, bus_arguments
from firmware.config_schema import BusConfig
from firmware.errors import BusError


def test_arguments_per_interface() -> None:
    socketcand = bus_arguments(BusConfig(interface="socketcand", channel="vcan0", port=4000),
                               [0x101, 0x100])
    assert socketcand["host"] == "127.0.0.1" and socketcand["port"] == 4000
    assert socketcand["ignore_config"] is True
    assert socketcand["can_filters"] is None  # filtered in BusPort (see bus_arguments)
    socketcan = bus_arguments(BusConfig(), [0x210])
    assert socketcan["interface"] == "socketcan" and "bitrate" not in socketcan
    assert socketcan["can_filters"] == [{"can_id": 0x210, "can_mask": 0x7FF, "extended": False}]
    pcan = bus_arguments(BusConfig(interface="pcan", channel="PCAN_USBBUS1"), [0x210])
    assert pcan["bitrate"] == 500_000


def test_port_filters_to_subscribed_ids_without_ending_the_drain() -> None:
    config = BusConfig(interface="virtual", channel="rowpilot-bus-filter")
    port = BusPort.from_config(config, [0x100, 0x210], preserve_timestamps=True)
    sender = can.Bus(interface="virtual", channel=config.channel, preserve_timestamps=True,
                     ignore_config=True)
    try:
        for frame_id in (0x123, 0x100, 0x7FF, 0x210):
            sender.send(can.Message(arbitration_id=frame_id, data=bytes(8),
                                    is_extended_id=False, timestamp=frame_id / 1000))
        # Zero timeout, as the runtime drains: foreign frames must not end the drain.
        received = [port.receive(0.0) for _ in range(2)]
        assert [m.arbitration_id for m in received if m] == [0x100, 0x210]
        assert received[0] is not None and received[0].timestamp == pytest.approx(0.256)
        assert port.filtered_frames == 2
        assert port.receive(0.0) is None
    finally:
        sender.shutdown()
        port.close()


def test_send_failure_counted_never_raised() -> None:
    with virtual_pair() as (sender, _receiver):
        port = BusPort(lambda: sender)
        frame = can.Message(arbitration_id=0x200, data=bytes(8), is_extended_id=False)
        assert port.send(frame) and port.send_failures == 0
        sender.shutdown()  # the interface goes down
        assert port.send(frame) is False
        assert port.send_failures == 1 and "CanOperationError" in port.last_error


def test_full_receive_buffer_counted() -> None:
    channel = "rowpilot-bus-full"
    sender = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    receiver = can.Bus(interface="virtual", channel=channel, ignore_config=True,
                       rx_queue_size=1)
    try:
        port = BusPort(lambda: sender)
        frame = can.Message(arbitration_id=0x200, data=bytes(8), is_extended_id=False)
        results = [port.send(frame) for _ in range(3)]
        assert results == [True, False, False] and port.send_failures == 2
        assert port.healthy  # transient: not yet a reason to reopen
    finally:
        sender.shutdown()
        receiver.shutdown()


def test_error_frames_counted_and_skipped() -> None:
    with virtual_pair() as (sender, receiver):
        port = BusPort(lambda: receiver)
        sender.send(can.Message(arbitration_id=CAN_ERROR_BUS_OFF, is_error_frame=True,
                                is_extended_id=True, data=bytes(8)))
        sender.send(can.Message(arbitration_id=0x004, is_error_frame=True,
                                is_extended_id=True, data=bytes([0, 0x20, 0, 0, 0, 0, 0, 0])))
        sender.send(can.Message(arbitration_id=0x210, data=bytes(8), is_extended_id=False))
        received = port.receive(timeout=1.0)
        assert received is not None and received.arbitration_id == 0x210
        assert port.error_frames == 2
        assert port.bus_off_events == 1 and port.error_passive_events == 1


def test_receive_failure_and_reopen_with_backoff() -> None:
    channel = "rowpilot-bus-reopen"
    attempts: list[float] = []
    failing = [False]

    def factory() -> can.BusABC:
        attempts.append(0.0)
        if failing[0]:
            raise BusError("interface down")
        return can.Bus(interface="virtual", channel=channel, ignore_config=True)

    port = BusPort(factory, backoff_initial_s=0.1, backoff_max_s=0.3)
    assert port.healthy and port.bus is not None
    port.bus.shutdown()
    assert port.receive(timeout=0.0) is None  # recv on a closed bus raises inside
    assert not port.healthy and port.receive_failures == 1
    failing[0] = True
    # attempts at 0.0 (fails, wait 0.1), 0.05 (too early), 0.1 (fails, wait 0.2),
    # 0.31 (fails, wait 0.3 = max), 0.61 (fails), then the interface is back
    outcomes = [port.reopen(now) for now in (0.0, 0.05, 0.1, 0.2, 0.31, 0.55, 0.61)]
    assert outcomes == [False] * 7
    assert len(attempts) == 1 + 4 and port.open_failures == 4
    failing[0] = False
    assert port.reopen(0.85) is False  # back-off capped at 0.3 s: next try at 0.91
    assert port.reopen(0.92) is True and port.healthy and port.reopens == 1
    assert port.reopen(0.93) is True and len(attempts) == 6
    port.close()
