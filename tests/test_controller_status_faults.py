"""Every fault bit the runtime can raise reaches CAN unclamped (Faults 20|12)."""

from __future__ import annotations

from drivers.can_database import load_database
from drivers.controller_status import ControllerStatusEncoder
from drivers.peer_encoders import ControllerStatusDecoder
from firmware.fault_monitor import Fault


def test_all_fault_bits_round_trip_through_controller_status() -> None:
    database = load_database()
    encoder = ControllerStatusEncoder(database)
    decoder = ControllerStatusDecoder(database)
    every_fault = 0
    for fault in Fault:
        every_fault |= int(fault)
    for index, faults in enumerate([int(fault) for fault in Fault if fault] + [every_fault]):
        message = encoder.message(1, 1, 1, faults, 0, 0.0, index * 0.01)
        assert decoder.handle(message)
        assert decoder.record.faults == faults, Fault(faults)
