"""PerceptionBoard on a python-can virtual bus: cycle assembly and every reject reason."""

from __future__ import annotations

import math

import can
import pytest
from can_test_support import reference_crc, through_bus, virtual_pair, with_data

from drivers.can_database import load_database
from drivers.message_state import RejectReason
from drivers.peer_encoders import PerceptionPeer
from drivers.perception_board import LineModel, PerceptionBoard

STATUS, LEFT, RIGHT = 0x100, 0x101, 0x102
LEFT_LINE = LineModel(True, -1.0, 1.5, 3.0, 1.3)
RIGHT_LINE = LineModel(True, -1.0, -1.5, 3.0, -1.7)


@pytest.fixture()
def board() -> PerceptionBoard:
    return PerceptionBoard(load_database())


@pytest.fixture()
def peer() -> PerceptionPeer:
    return PerceptionPeer(load_database())


def _feed(board: PerceptionBoard, frames: list[can.Message]) -> list[bool]:
    with virtual_pair() as (sender, receiver):
        return [board.handle(through_bus(sender, receiver, frame)) for frame in frames]


def test_complete_cycle_publishes_snapshot(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    assert board.age(10.0) == math.inf
    frames = list(peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 1, 2, 17, timestamp=4.25))
    assert _feed(board, frames) == [False, False, True]
    snapshot = board.snapshot
    assert snapshot.sequence == 1 and snapshot.counter == 0
    assert snapshot.receive_time == 4.25 and board.age(4.5) == pytest.approx(0.25)
    assert snapshot.sensor_state == 1 and snapshot.line_count == 2
    assert snapshot.latency_ms == 17
    assert snapshot.left.valid and snapshot.right.valid
    assert snapshot.left.slope == pytest.approx(-0.05)
    assert snapshot.left.intercept == pytest.approx(1.45)
    assert snapshot.right.intercept == pytest.approx(-1.55)
    assert (snapshot.left.first_x, snapshot.left.last_y) == pytest.approx((-1.0, 1.3))


def test_frames_in_any_order(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    status, left, right = peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, timestamp=1.0)
    assert _feed(board, [right, status, left]) == [False, False, True]
    assert board.snapshot.left.valid


def test_snapshot_is_the_same_object_each_cycle(board: PerceptionBoard,
                                               peer: PerceptionPeer) -> None:
    snapshot, left_model = board.snapshot, board.snapshot.left
    for cycle in range(3):
        _feed(board, list(peer.cycle_messages(LEFT_LINE, None, 0, 1, 5, timestamp=cycle)))
    assert board.snapshot is snapshot and board.snapshot.left is left_model
    assert snapshot.sequence == 3 and not snapshot.right.valid


def test_counter_wraps_from_15_to_0(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    frames: list[can.Message] = []
    for cycle in range(18):
        frames.extend(peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, timestamp=cycle * 0.025))
    results = _feed(board, frames)
    assert sum(results) == 18
    assert board.snapshot.counter == 1  # 0..15, 0, 1
    for state in board.states.values():
        assert state.counter_jumps == 0 and state.reject_total == 0


def test_repeated_counter_rejected(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    first = list(peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, timestamp=1.0, counter=7))
    again = list(peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, timestamp=1.1, counter=7))
    assert _feed(board, first + again) == [False, False, True, False, False, False]
    for state in board.states.values():
        assert state.rejects[RejectReason.REPEATED_COUNTER] == 1
    assert board.snapshot.sequence == 1


def test_lost_frames_count_as_counter_jumps(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    first = list(peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, timestamp=1.0, counter=3))
    later = list(peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, timestamp=1.1, counter=6))
    assert _feed(board, first + later)[-1] is True
    assert all(state.counter_jumps == 1 for state in board.states.values())


def test_mixed_cycle_dropped_and_counted(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    status_a, left_a, _right_a = peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, 1.0, 4)
    status_b, left_b, right_b = peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, 1.1, 5)
    # STATUS and LEFT of cycle 4, then RIGHT of cycle 5: 4 is dropped, 5 completes later
    results = _feed(board, [status_a, left_a, right_b, status_b, left_b])
    assert results == [False, False, False, False, True]
    assert board.dropped_cycles == 1
    assert board.states[STATUS].rejects[RejectReason.INCOMPLETE_CYCLE] == 1
    assert board.states[LEFT].rejects[RejectReason.INCOMPLETE_CYCLE] == 1
    assert board.states[RIGHT].rejects[RejectReason.INCOMPLETE_CYCLE] == 0
    assert board.snapshot.counter == 5 and board.snapshot.sequence == 1


def test_incomplete_cycle_never_published(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    status, left, _right = peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, 1.0)
    following = list(peer.cycle_messages(None, None, 2, 0, 5, 1.1))
    assert _feed(board, [status, left, *following]) == [False, False, False, False, True]
    assert board.dropped_cycles == 1
    assert not board.snapshot.left.valid and board.snapshot.sensor_state == 2


def test_degenerate_line_not_valid(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    short = LineModel(True, 1.0, 1.5, 1.095, 1.5)
    exactly = LineModel(True, 1.0, -1.5, 1.1, -1.5)
    _feed(board, list(peer.cycle_messages(short, exactly, 0, 2, 5, 1.0)))
    assert not board.snapshot.left.valid
    assert board.snapshot.right.valid  # 0.1 m exactly is long enough
    assert board.degenerate_lines == 1
    reversed_line = LineModel(True, 2.0, 1.5, 1.0, 1.5)
    _feed(board, list(peer.cycle_messages(reversed_line, None, 0, 1, 5, 1.1)))
    assert not board.snapshot.left.valid and board.degenerate_lines == 2


def test_line_with_valid_bit_zero_carries_no_model(board: PerceptionBoard,
                                                  peer: PerceptionPeer) -> None:
    status, left, right = peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, 1.0)
    # clear LeftValid in the status frame; the left frame still has coordinates
    data = bytearray(status.data)
    data[1] &= ~(1 << 4) & 0xFF
    data[0] = reference_crc(data, 0x20)
    assert _feed(board, [with_data(status, data), left, right])[-1] is True
    left_model = board.snapshot.left
    assert not left_model.valid and left_model.first_x == 0.0 and left_model.slope == 0.0
    assert board.snapshot.right.valid


@pytest.mark.parametrize(("flags", "reason"), [
    ({"is_extended_id": True}, RejectReason.WRONG_FRAME_TYPE),
    ({"is_remote_frame": True}, RejectReason.WRONG_FRAME_TYPE),
    ({"is_fd": True}, RejectReason.WRONG_FRAME_TYPE),
    ({"is_error_frame": True}, RejectReason.WRONG_FRAME_TYPE),
])
def test_wrong_frame_types_on_our_ids(board: PerceptionBoard, peer: PerceptionPeer,
                                      flags: dict[str, bool], reason: RejectReason) -> None:
    status, left, right = peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, 1.0)
    data = b"" if flags.get("is_remote_frame") else status.data
    odd = with_data(status, data, **flags)
    if flags.get("is_remote_frame"):
        odd.dlc = 8
    assert _feed(board, [odd, status, left, right]) == [False, False, False, True]
    assert board.states[STATUS].rejects[reason] == 1
    assert board.states[STATUS].reject_total == 1


def test_bad_dlc_and_bad_crc(board: PerceptionBoard, peer: PerceptionPeer) -> None:
    status, left, right = peer.cycle_messages(LEFT_LINE, RIGHT_LINE, 0, 2, 5, 1.0)
    short = with_data(left, left.data[:6])
    corrupted_data = bytearray(right.data)
    corrupted_data[6] ^= 0x01
    corrupted = with_data(right, corrupted_data)
    assert _feed(board, [status, short, corrupted]) == [False, False, False]
    assert board.states[LEFT].rejects[RejectReason.BAD_DLC] == 1
    assert board.states[RIGHT].rejects[RejectReason.BAD_CRC] == 1
    assert board.snapshot.sequence == 0
    assert _feed(board, [left, right]) == [False, True]


def test_foreign_ids_ignored(board: PerceptionBoard) -> None:
    board.handle(can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False))
    assert board.foreign_frames == 1
    assert all(state.reject_total == 0 for state in board.states.values())
