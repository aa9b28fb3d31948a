"""Receive filters: only SocketCAN filters in the kernel; on every other interface BusPort
filters before the drain budget, because python-can's software filter ends a zero-timeout
drain at the first foreign frame (a flood of foreign frames then starves the control loop:
scenario frame-flood-10x of tools/reliability)."""

from __future__ import annotations

import itertools

import can

from drivers.can_bus import BusPort, bus_arguments
from firmware.config_schema import BusConfig

RECEIVE_IDS = (0x100, 0x210)
INTERFACES: tuple[str, ...] = BusConfig.__dataclass_fields__["interface"].metadata["choices"]
_channels = itertools.count()


def test_only_socketcan_gets_python_can_filters() -> None:
    for interface in INTERFACES:
        arguments = bus_arguments(BusConfig(interface=interface, channel="can0"), RECEIVE_IDS)
        if interface == "socketcan":
            assert [item["can_id"] for item in arguments["can_filters"]] == list(RECEIVE_IDS)
        else:
            assert arguments["can_filters"] is None, interface


def test_python_can_software_filter_ends_a_zero_timeout_drain() -> None:
    """Why: python-can filters pcan, slcan, gs_usb (and kvaser with several filters) in
    BusABC.recv, as it filters a virtual bus given can_filters."""
    channel = f"rowpilot-filter-{next(_channels)}"
    filters = [{"can_id": frame_id, "can_mask": 0x7FF, "extended": False}
               for frame_id in RECEIVE_IDS]
    sender = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    filtered = can.Bus(interface="virtual", channel=channel, can_filters=filters,
                       ignore_config=True)
    port = BusPort(lambda: can.Bus(interface="virtual", channel=channel, ignore_config=True),
                   accept_ids=RECEIVE_IDS)
    try:
        for frame_id in (0x123, 0x100):
            sender.send(can.Message(arbitration_id=frame_id, data=bytes(8),
                                    is_extended_id=False))
        assert filtered.recv(0.0) is None  # the foreign frame ended the wait
        message = port.receive(0.0)  # the port skips it and goes on
        assert message is not None and message.arbitration_id == 0x100
        assert port.filtered_frames == 1
    finally:
        port.close()
        filtered.shutdown()
        sender.shutdown()


def test_every_interface_but_socketcan_is_filtered_by_the_port() -> None:
    # Neither bus exists here: the open fails (counted) and the filter choice shows.
    slcan = BusPort.from_config(BusConfig(interface="slcan", channel="/nonexistent/ttyACM9"),
                                RECEIVE_IDS)
    socketcan = BusPort.from_config(BusConfig(interface="socketcan", channel="rowpilot-none9"),
                                    RECEIVE_IDS)
    try:
        assert slcan.bus is None and slcan.open_failures == 1
        assert slcan.accept_ids == frozenset(RECEIVE_IDS)
        assert socketcan.accept_ids is None  # CAN_RAW_FILTER in the kernel
    finally:
        slcan.close()
        socketcan.close()
