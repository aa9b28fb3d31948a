"""Random frames at the drivers: never an exception, accepted values always in range."""

from __future__ import annotations

import can
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.can_database import load_database
from drivers.e2e_crc import profile2_crc
from drivers.motor_driver import MotorDriver
from drivers.operator_link import OperatorLink
from drivers.perception_board import LineModel, PerceptionBoard

DATABASE = load_database()
DATA_IDS = {0x010: 0x10, 0x100: 0x20, 0x101: 0x21, 0x102: 0x22, 0x210: 0x31}


@st.composite
def frames(draw: st.DrawFn) -> can.Message:
    frame_id = draw(st.sampled_from([*DATA_IDS, 0x100, 0x101, 0x102, 0x200, 0x300, 0x7FF]))
    timestamp = draw(st.floats(0.0, 1e6))
    # counters from a small set, so that three frames of one cycle often match
    counter = draw(st.sampled_from([0, 1, 1, 2, 2, *range(16)]))
    if draw(st.sampled_from([True, True, False])):
        # well-formed frame with random content: exercises ranges and cycle assembly
        data = bytearray(draw(st.binary(min_size=8, max_size=8)))
        data[1] = (data[1] & 0xF0) | counter
        if frame_id in DATA_IDS:
            data[0] = profile2_crc(data, DATA_IDS[frame_id])
        return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False,
                           timestamp=timestamp)
    length = draw(st.sampled_from([8, 0, 1, 7, 9, 12, 64]))
    data = bytearray(draw(st.binary(min_size=length, max_size=length)))
    if length == 8 and frame_id in DATA_IDS and draw(st.booleans()):
        data[0] = profile2_crc(data, DATA_IDS[frame_id])
    return can.Message(
        arbitration_id=frame_id, data=data, dlc=draw(st.sampled_from([len(data), 8, 15])),
        is_extended_id=draw(st.booleans()), is_remote_frame=draw(st.booleans()),
        is_fd=draw(st.booleans()), is_error_frame=draw(st.booleans()),
        timestamp=timestamp, check=False)


@st.composite
def cycles(draw: st.DrawFn) -> list[can.Message]:
    """Three well-formed perception frames with random content and one Counter."""
    counter = draw(st.integers(0, 15))
    timestamp = draw(st.floats(0.0, 1e6))
    messages = []
    for frame_id in draw(st.permutations([0x100, 0x101, 0x102])):
        data = bytearray(draw(st.binary(min_size=8, max_size=8)))
        data[1] = (data[1] & 0xF0) | counter
        data[0] = profile2_crc(data, DATA_IDS[frame_id])
        messages.append(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False,
                                    timestamp=timestamp))
    return messages


def _assert_line_in_range(line: LineModel, board: PerceptionBoard) -> None:
    codec = board.codecs[1]
    low, high = codec.minimums[codec.index("FirstX")], codec.maximums[codec.index("FirstX")]
    for value in (line.first_x, line.first_y, line.last_x, line.last_y):
        assert low <= value <= high
    if line.valid:
        assert line.last_x - line.first_x >= 0.1 - 1e-9
        assert abs(line.first_y - (line.slope * line.first_x + line.intercept)) < 1e-6


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(frames().map(lambda message: [message]), cycles()),
                min_size=1, max_size=40))
def test_random_frames_at_the_drivers(groups: list[list[can.Message]]) -> None:
    messages = [message for group in groups for message in group]
    board = PerceptionBoard(DATABASE)
    motor = MotorDriver(DATABASE)
    operator = OperatorLink(DATABASE)
    cycles = 0
    for message in messages:
        cycles += board.handle(message)
        if motor.handle(message):
            feedback = motor.feedback
            codec = motor.status_codec
            speed = codec.index("LeftSpeed")
            assert codec.minimums[speed] <= feedback.left_speed <= codec.maximums[speed]
            assert codec.minimums[speed] <= feedback.right_speed <= codec.maximums[speed]
            assert 0 <= feedback.fault_code <= 63
            assert feedback.receive_time == message.timestamp
        if operator.handle(message):
            assert 0 <= operator.command.command <= 6
        snapshot = board.snapshot
        assert 0 <= snapshot.sensor_state <= 3 and 0 <= snapshot.line_count <= 255
        assert 0 <= snapshot.latency_ms <= 65535
        _assert_line_in_range(snapshot.left, board)
        _assert_line_in_range(snapshot.right, board)
    assert board.snapshot.sequence == cycles
    accepted = sum(state.accepted for state in board.states.values())
    incomplete = sum(state.rejects[5] for state in board.states.values())
    # every accepted perception frame ends up in a cycle, a dropped cycle or the pending one
    assert 3 * cycles + incomplete <= accepted <= 3 * cycles + incomplete + 2
