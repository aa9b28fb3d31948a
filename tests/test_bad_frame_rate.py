"""The bad-frame rate counts frames refused for their own content, not the valid frames of a
perception cycle that one bad frame left incomplete (found by tools/reliability's
crc-corruption-1pct scenario: one corrupted frame counted four times, and 1 % corruption of
the perception frames raised BAD_FRAMES on some seeds)."""

from __future__ import annotations

from drivers.can_database import load_database
from drivers.message_state import RejectReason
from drivers.peer_encoders import PerceptionPeer
from drivers.perception_board import LineModel
from firmware.config_schema import RuntimeConfig
from firmware.fault_monitor import Fault
from firmware.runtime import NullPort, Runtime

PERCEPTION_PERIOD = 0.025  # 40 Hz


def _line(y: float) -> LineModel:
    return LineModel(valid=True, first_x=-1.0, first_y=y, last_x=3.0, last_y=y)


def _run(cycles: int, corrupt: set[int]) -> tuple[Runtime, bool]:
    """``cycles`` perception cycles; the STATUS frame of those in ``corrupt`` has a bad CRC.
    Returns the runtime and whether BAD_FRAMES was ever raised."""
    runtime = Runtime(RuntimeConfig(), NullPort(), steering=lambda _p, _o: (0.0, 0.0))
    peer = PerceptionPeer(load_database())
    raised = False
    for index in range(cycles):
        now = index * PERCEPTION_PERIOD
        frames = peer.cycle_messages(_line(1.5), _line(-1.5), 0, 2, 10.0, now)
        if index in corrupt:
            frames[0].data[0] ^= 0x5A
        for frame in frames:
            runtime.receive(frame, now)
        runtime.step(now)
        raised |= bool(runtime.faults.active & Fault.BAD_FRAMES)
    return runtime, raised


def test_one_corrupted_frame_is_one_bad_frame() -> None:
    corrupt = set(range(3, 40, 5))  # 8 corrupted frames in one second
    runtime, raised = _run(40, corrupt)
    status = runtime.perception.states[0x100]
    assert status.rejects[RejectReason.BAD_CRC] == len(corrupt)
    assert runtime.bad_frames == len(corrupt)
    # still counted by reason: the two valid frames of each lost cycle, and the cycle
    assert runtime.rejected_frames == 4 * len(corrupt)
    assert not raised  # 8 ≤ bad_frame_limit (20): before, 32 counts raised BAD_FRAMES


def test_more_bad_frames_than_the_limit_in_a_window_raise_bad_frames() -> None:
    limit = RuntimeConfig().timeouts.bad_frame_limit
    _, raised = _run(40, set(range(5, 5 + limit + 1)))  # limit + 1 within one second
    assert raised
