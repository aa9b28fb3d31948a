"""Decode + validate of one perception frame against cantools' plain decode.

    python -m tools.benchmarks.frame_decode [--frames N] [--repeat R]

Prints µs per frame (best of R runs over N frames) and the ratio to
``db.decode_message(frame_id, data)`` measured in the same run. Goal: ≤ 1.5×.
"""

from __future__ import annotations

import argparse
import platform
import sys
import timeit
from collections.abc import Callable

import can
import cantools
from cantools.autosar.end_to_end import compute_profile2_crc

from drivers.can_database import load_database
from drivers.e2e_crc import profile2_crc8
from drivers.frame_receiver import receive_frame, state_for
from drivers.message_codec import MessageCodec
from drivers.peer_encoders import PerceptionPeer
from drivers.perception_board import LineModel, PerceptionBoard

GOAL_RATIO = 1.5


def _best_microseconds(cases: dict[str, tuple[Callable[[], None], int]],
                       repeat: int) -> dict[str, float]:
    """Best time per frame of each case; the cases take turns in every round so that a
    busy machine slows all of them alike (the ratios are what matter)."""
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(repeat):
        for name, (function, frames) in cases.items():
            seconds = timeit.timeit(function, number=1)
            best[name] = min(best[name], seconds / frames * 1e6)
    return best


def run(frames: int, repeat: int) -> dict[str, float]:
    database = load_database()
    peer = PerceptionPeer(database)
    left = LineModel(True, -1.2, 1.48, 3.4, 1.41)
    right = LineModel(True, -1.1, -1.52, 3.3, -1.57)
    cycles = [peer.cycle_messages(left, right, 0, 2, 12, timestamp=k * 0.025)
              for k in range(16)]  # counters 0..15: no frame is a repeat of the last one
    line_frames = [cycle[1] for cycle in cycles]
    all_frames = [frame for cycle in cycles for frame in cycle]
    frame_id = line_frames[0].arbitration_id
    payloads = [bytes(frame.data) for frame in line_frames]
    codec = MessageCodec(database.get_message_by_frame_id(frame_id))
    state = state_for(codec)
    values = codec.new_values()
    board = PerceptionBoard(database)
    laps = max(1, frames // len(line_frames))
    count = laps * len(line_frames)
    line_stream: list[can.Message] = line_frames * laps
    payload_stream = payloads * laps
    board_stream = all_frames * max(1, frames // len(all_frames))
    data_id = codec.data_id

    def cantools_decode() -> None:
        for data in payload_stream:
            database.decode_message(frame_id, data)

    def cantools_decode_with_e2e() -> None:
        for data in payload_stream:
            database.decode_message(frame_id, data)
            compute_profile2_crc(data, data_id)

    def codec_decode() -> None:
        for data in payload_stream:
            codec.decode_into(data, values)

    def codec_validate() -> None:
        for message in line_stream:
            receive_frame(codec, state, message, values)

    def board_handle() -> None:
        for message in board_stream:
            board.handle(message)

    def table_crc() -> None:
        for data in payload_stream:
            profile2_crc8(data, data_id)

    def cantools_crc() -> None:
        for data in payload_stream:
            compute_profile2_crc(data, data_id)

    cases: dict[str, tuple[Callable[[], None], int]] = {
        "cantools decode_message": (cantools_decode, count),
        "cantools decode_message + compute_profile2_crc":
            (cantools_decode_with_e2e, count),
        "MessageCodec.decode_into (DLC, CRC, ranges)":
            (codec_decode, count),
        "receive_frame (frame type, DLC, CRC, ranges, counter)":
            (codec_validate, count),
        "PerceptionBoard.handle (validate + cycle assembly)":
            (board_handle, len(board_stream)),
        "table CRC profile2_crc8": (table_crc, count),
        "cantools compute_profile2_crc": (cantools_crc, count),
    }
    results = _best_microseconds(cases, repeat)
    if state.reject_total or board.snapshot.sequence == 0:  # measured the accepting path
        raise RuntimeError(f"benchmark frames were rejected: {state.rejects_by_name()}")
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.benchmarks.frame_decode",
                                     description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--repeat", type=int, default=7)
    arguments = parser.parse_args(argv)
    results = run(arguments.frames, arguments.repeat)
    reference = results["cantools decode_message"]
    print(f"python {platform.python_version()} on {platform.machine()}, "
          f"cantools {cantools.__version__}, python-can {can.__version__}; "
          f"best of {arguments.repeat} x {arguments.frames} PERCEPTION_LEFT_LINE frames")
    print(f"| {'measurement':<56} | µs/frame | × cantools decode |")
    print(f"|{'-' * 58}|---------:|------------------:|")
    for name, microseconds in results.items():
        print(f"| {name:<56} | {microseconds:8.2f} | {microseconds / reference:17.2f} |")
    ratio = results["receive_frame (frame type, DLC, CRC, ranges, counter)"] / reference
    verdict = "meets" if ratio <= GOAL_RATIO else "MISSES"
    print(f"decode+validate = {ratio:.2f}× cantools decode_message: {verdict} the "
          f"≤ {GOAL_RATIO}× goal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
