"""MotorDriver, OperatorLink and ControllerStatusEncoder on a python-can virtual bus."""

from __future__ import annotations

import math

import pytest
from can_test_support import reference_crc, through_bus, virtual_pair, with_data

from drivers.can_database import load_database
from drivers.controller_status import ControllerStatusEncoder
from drivers.message_state import RejectReason
from drivers.motor_driver import MotorDriver
from drivers.operator_link import OperatorLink
from drivers.peer_encoders import (
    ControllerStatusDecoder,
    OperatorPeer,
    WheelCommandDecoder,
    WheelStatusPeer,
)
from firmware.supervisor import OperatorCommand

WHEEL_STATUS = 0x210


def test_wheel_command_reuses_one_message_and_round_trips() -> None:
    database = load_database()
    driver = MotorDriver(database)
    decoder = WheelCommandDecoder(database)
    with virtual_pair() as (sender, receiver):
        first = driver.command_message(0.5, -0.25, True, timestamp=1.0)
        assert decoder.handle(through_bus(sender, receiver, first))
        record = decoder.record
        assert record.enable and record.left_speed == pytest.approx(0.5)
        assert record.right_speed == pytest.approx(-0.25) and record.receive_time == 1.0
        second = driver.command_message(40.0, -math.inf, False, timestamp=1.01)
        assert second is first
        assert decoder.handle(through_bus(sender, receiver, second))
        assert not record.enable
        assert record.left_speed == pytest.approx(32.767)  # clamped to the DBC range
        assert record.right_speed == pytest.approx(-32.768)
        assert record.counter == 1 and record.sequence == 2
        assert driver.clamped_commands == 2


def test_wheel_status_feedback() -> None:
    database = load_database()
    driver = MotorDriver(database)
    peer = WheelStatusPeer(database)
    with virtual_pair() as (sender, receiver):
        frame = peer.message(0.31, -0.02, True, True, 1 | 8, timestamp=2.5)
        assert driver.handle(through_bus(sender, receiver, frame))
    feedback = driver.feedback
    assert feedback.left_speed == pytest.approx(0.31)
    assert feedback.right_speed == pytest.approx(-0.02)
    assert feedback.enabled and feedback.fault and feedback.fault_code == 9
    assert feedback.receive_time == 2.5 and feedback.sequence == 1
    assert driver.age(3.0) == pytest.approx(0.5)


def test_wheel_status_rejects_every_reason() -> None:
    database = load_database()
    driver = MotorDriver(database)
    peer = WheelStatusPeer(database)
    good = peer.message(0.1, 0.1, True, False, 0, timestamp=1.0, counter=15)
    wrapped = peer.message(0.2, 0.2, True, False, 0, timestamp=1.01)  # counter 0 after 15
    repeat = peer.message(0.3, 0.3, True, False, 0, timestamp=1.02, counter=0)
    out_of_range = bytearray(peer.message(0.3, 0.3, True, False, 0, 1.03, counter=1).data)
    out_of_range[2] = 64  # FaultCode has bits up to 32
    out_of_range[0] = reference_crc(out_of_range, 0x31)
    bad_crc = bytearray(good.data)
    bad_crc[3] ^= 0x80
    frames = [
        good, wrapped, repeat, with_data(good, out_of_range), with_data(good, bad_crc),
        with_data(good, good.data[:4]), with_data(good, good.data, is_extended_id=True),
        with_data(good, good.data, is_fd=True), with_data(good, b"", is_remote_frame=True),
    ]
    with virtual_pair() as (sender, receiver):
        results = [driver.handle(through_bus(sender, receiver, frame)) for frame in frames]
    assert results == [True, True] + [False] * 7
    state = driver.states[WHEEL_STATUS]
    assert state.rejects[RejectReason.REPEATED_COUNTER] == 1
    assert state.rejects[RejectReason.OUT_OF_RANGE] == 1
    assert state.rejects[RejectReason.BAD_CRC] == 1
    assert state.rejects[RejectReason.BAD_DLC] == 1
    assert state.rejects[RejectReason.WRONG_FRAME_TYPE] == 3
    assert state.accepted == 2 and state.counter_jumps == 0 and state.last_counter == 0
    # nothing rejected reached the feedback
    assert driver.feedback.left_speed == pytest.approx(0.2) and driver.feedback.fault_code == 0


def test_operator_link() -> None:
    database = load_database()
    link = OperatorLink(database)
    peer = OperatorPeer(database)
    bad = bytearray(peer.message(OperatorCommand.START, 3, 0.9, counter=9).data)
    bad[1] = (bad[1] & 0x0F) | (12 << 4)  # no such command
    bad[0] = reference_crc(bad, 0x10)
    with virtual_pair() as (sender, receiver):
        assert not link.handle(through_bus(sender, receiver,
                                           with_data(peer.message(1, 0, 0.9), bad)))
        assert link.handle(through_bus(sender, receiver,
                                       peer.message(OperatorCommand.START, 3, 1.0)))
    assert link.command.command == OperatorCommand.START and link.command.row_count == 3
    assert link.command.receive_time == 1.0 and link.command.sequence == 1
    assert link.state.rejects[RejectReason.OUT_OF_RANGE] == 1


def test_controller_status_round_trip() -> None:
    database = load_database()
    encoder = ControllerStatusEncoder(database)
    decoder = ControllerStatusDecoder(database)
    with virtual_pair() as (sender, receiver):
        frame = encoder.message(6, 1, -1, 1 | 256, 2, 37.5, timestamp=3.0)
        assert decoder.handle(through_bus(sender, receiver, frame))
        record = decoder.record
        assert (record.nav_state, record.supervisor, record.sense) == (6, 1, 1)
        assert (record.faults, record.row_index) == (257, 2)
        assert record.cycle_load_percent == 37.5 and record.receive_time == 3.0
        again = encoder.message(1, 1, 1, 0, 300, 250.0, timestamp=3.01)
        assert again is frame
        assert decoder.handle(through_bus(sender, receiver, again))
        assert record.sense == 0 and record.row_index == 255
        assert record.cycle_load_percent == 127.5
