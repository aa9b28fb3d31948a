"""Frame fuzzing (issue 8): 100,000 seeded frames through the drivers, the runtime and the
replay; 0 exceptions, 0 frames accepted that the independent validator refuses.

The full run is ``python -m tools.reliability.frame_fuzz --frames 1000000 --seed 1``
(figures in docs/reliability/frame_fuzzing.md).
"""

from __future__ import annotations

import collections
import itertools
import random
import re
import subprocess
import sys
from pathlib import Path

import can
import cantools
import pytest
from cantools.autosar.end_to_end import compute_profile2_crc

from drivers.can_database import load_database
from drivers.message_state import RejectReason
from drivers.operator_link import OperatorLink
from drivers.peer_encoders import OperatorPeer, PerceptionPeer, WheelStatusPeer
from drivers.perception_board import LineModel
from firmware.config_schema import RuntimeConfig
from tools.reliability.frame_fuzz import failures
from tools.reliability.frame_fuzzer import FD_LENGTHS, FrameFuzzer, FuzzKind
from tools.reliability.fuzz_harness import FuzzReport, drivers_path, run_fuzz
from tools.reliability.reference_validator import (
    ReferenceValidator,
    Verdict,
    load_reference_database,
)

CI_FRAMES = 100_000
SEED = 1


@pytest.fixture(scope="module")
def fuzz_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[FuzzReport, Path]:
    log_path = tmp_path_factory.mktemp("fuzz") / "fuzz.log"
    return run_fuzz(CI_FRAMES, SEED, log_path), log_path


def _copy(message: can.Message, **changes: object) -> can.Message:
    fields: dict[str, object] = {"timestamp": message.timestamp,
                                 "arbitration_id": message.arbitration_id,
                                 "is_extended_id": False, "data": bytearray(message.data),
                                 "dlc": message.dlc}
    fields.update(changes)
    return can.Message(check=False, **fields)  # type: ignore[arg-type]


# -- the validator itself must be able to say no ---------------------------------------------
def test_the_validator_accepts_valid_frames_and_refuses_each_kind_of_bad_one() -> None:
    database = load_database()
    validator = ReferenceValidator()
    start = OperatorPeer(database).message(1, 0, 0.0, counter=4)
    assert validator.check(start).verdict is Verdict.ACCEPTED
    again = OperatorPeer(database).message(1, 0, 0.01, counter=4)
    assert validator.check(again).verdict is Verdict.REPEATED_COUNTER
    flipped = bytearray(start.data)
    flipped[3] ^= 0x10
    bad = {
        Verdict.BAD_CRC: _copy(start, data=flipped),
        Verdict.BAD_DLC: _copy(start, data=bytearray(start.data[:7]), dlc=7),
        Verdict.WRONG_FRAME_TYPE: _copy(start, is_fd=True),
    }
    for expected, message in bad.items():
        assert validator.check(message).verdict is expected, expected
    for flag in ("is_remote_frame", "is_error_frame", "is_extended_id"):
        assert validator.check(_copy(start, **{flag: True})).verdict is Verdict.WRONG_FRAME_TYPE
    assert validator.check(_copy(start, dlc=8, data=bytearray(start.data[:5]))).verdict \
        is Verdict.BAD_DLC
    # Command 9 with a right CRC: outside the DBC range 0..6
    data = bytearray(start.data)
    data[1] = (data[1] & 0x0F) | (9 << 4)
    data[1] = (data[1] & 0xF0) | 5
    data[0] = compute_profile2_crc(bytes(data), 0x10)
    assert validator.check(_copy(start, data=data)).verdict is Verdict.OUT_OF_RANGE
    assert validator.check(_copy(start, arbitration_id=0x011)).verdict is Verdict.FOREIGN


def test_the_validator_assembles_perception_cycles_by_counter() -> None:
    database = load_database()
    peer = PerceptionPeer(database)
    validator = ReferenceValidator()
    line = LineModel(valid=True, first_x=-1.0, first_y=1.5, last_x=3.0, last_y=1.5)
    first = peer.cycle_messages(line, line, 0, 2, 20.0, 0.0)
    second = peer.cycle_messages(line, line, 0, 2, 20.0, 0.03)
    verdicts = [validator.check(message) for message in first]
    assert [verdict.completed_cycle for verdict in verdicts] == [False, False, True]
    # S2 L2 then R1 of a later cycle ... : interleaving drops the unfinished cycle
    third = peer.cycle_messages(line, line, 0, 2, 20.0, 0.06)
    for message in (second[0], second[1], third[2], third[0], third[1]):
        verdict = validator.check(message)
    assert validator.completed_cycles == 2 and validator.dropped_cycles == 1
    assert verdict.completed_cycle


def test_the_validator_reads_the_dbc_itself_and_agrees_on_the_crc() -> None:
    database = load_reference_database()
    assert {message.frame_id for message in database.messages
            if "CONTROLLER" in message.receivers} == {0x010, 0x100, 0x101, 0x102, 0x210}
    frame = WheelStatusPeer(load_database()).message(0.5, -0.5, True, False, 0, 0.0)
    assert compute_profile2_crc(bytes(frame.data), 0x31) == frame.data[0]
    assert isinstance(database, cantools.database.Database)


# -- the generator ---------------------------------------------------------------------------
def test_the_generator_is_a_pure_function_of_its_seed() -> None:
    def signature(seed: int) -> list[tuple[object, ...]]:
        return [(frame.kind, frame.message.arbitration_id, bytes(frame.message.data),
                 frame.message.dlc, frame.message.is_fd, frame.message.timestamp)
                for frame in FrameFuzzer(seed).frames(3000)]

    assert signature(7) == signature(7)
    assert signature(7) != signature(8)


def test_the_generator_covers_every_kind_dlc_flag_and_fd_length() -> None:
    frames = list(FrameFuzzer(SEED).frames(30_000))
    kinds = collections.Counter(frame.kind for frame in frames)
    assert set(kinds) == set(FuzzKind)
    classic = {frame.message.dlc for frame in frames if not frame.message.is_fd
               and not frame.message.is_remote_frame}
    assert set(range(9)) <= classic
    assert {frame.message.dlc for frame in frames if frame.message.is_fd} == set(FD_LENGTHS)
    for flag in ("is_fd", "is_remote_frame", "is_error_frame", "is_extended_id"):
        assert any(getattr(frame.message, flag) for frame in frames), flag
    ids = {frame.message.arbitration_id for frame in frames if frame.kind is FuzzKind.FOREIGN_ID}
    assert {0x00F, 0x011, 0x0FF, 0x103, 0x20F, 0x211}.issubset(ids) or len(ids) > 200


def test_every_flip_of_up_to_three_bits_is_a_bad_crc_in_the_drivers() -> None:
    """CRC-8/AUTOSAR (0x2F) has Hamming distance 4 over 64 bits: all 1- and 2-bit flips
    (exhaustive) and 3-bit flips (sampled) of a valid frame are refused, by the drivers and
    by the validator; only 4-bit flips can pass (the accepted bit flips of the run)."""
    database = load_database()
    path = drivers_path()
    perception = PerceptionPeer(database)
    line = LineModel(valid=True, first_x=-1.0, first_y=1.5, last_x=3.0, last_y=1.5)
    frames = [*perception.cycle_messages(line, None, 1, 2, 30.0, 0.0),
              WheelStatusPeer(database).message(0.4, 0.5, True, False, 0, 0.0),
              OperatorPeer(database).message(1, 3, 0.0)]
    draw = random.Random(3)
    patterns = [(bit,) for bit in range(64)]
    patterns += list(itertools.combinations(range(64), 2))
    patterns += [tuple(draw.sample(range(64), 3)) for _ in range(1500)]
    validator = ReferenceValidator()
    states = [state for owner in (path.perception, path.motor, path.operator)
              for state in owner.states.values()]
    for frame in frames:
        for pattern in patterns:
            data = bytearray(frame.data)
            for bit in pattern:
                data[bit >> 3] ^= 1 << (bit & 7)
            flipped = _copy(frame, data=data)
            assert validator.check(flipped).verdict is Verdict.BAD_CRC
            path.perception.handle(flipped)
            path.motor.handle(flipped)
            path.operator.handle(flipped)
    assert sum(state.accepted for state in states) == 0
    assert sum(state.rejects[RejectReason.BAD_CRC] for state in states) == \
        len(frames) * len(patterns)


# -- the harness must be able to fail ----------------------------------------------------------
def test_a_driver_with_a_wider_range_than_the_contract_is_caught() -> None:
    """A mutant OperatorLink whose Command range is 0..15 accepts out-of-range frames; the
    harness must report them as false accepts (so a zero means something)."""
    text = load_reference_database().as_dbc_string()
    mutant_text = text.replace("Command : 12|4@1+ (1,0) [0|6]", "Command : 12|4@1+ (1,0) [0|15]")
    assert mutant_text != text
    mutant = cantools.database.load_string(mutant_text, database_format="dbc")
    assert isinstance(mutant, cantools.database.Database)
    path = drivers_path()
    weak = OperatorLink(mutant)
    path.operator = weak
    path.observer.states[weak.state.frame_id] = weak.state
    validator = ReferenceValidator()
    for frame in FrameFuzzer(SEED).frames(20_000):
        verdict = validator.check(frame.message)
        path.feed(frame, verdict, validator.last_cycle)
    assert path.report.kinds[FuzzKind.OUT_OF_RANGE.name].false_accepts > 0
    assert path.report.exceptions == 0


# -- the CI run ------------------------------------------------------------------------------
def test_fuzzed_frames_raise_nothing_and_nothing_refused_is_accepted(
        fuzz_run: tuple[FuzzReport, Path]) -> None:
    report, _ = fuzz_run
    assert failures(report) == []
    for name, path in report.paths.items():
        assert path.exceptions == 0, (name, path.first_exception)
        assert path.false_accepts == 0 and path.false_rejects == 0, name
        assert path.cycles == path.validator_cycles > 1000, name
    drivers = report.paths["drivers"]
    assert set(drivers.kinds) == {kind.name for kind in FuzzKind}
    assert drivers.kinds["VALID"].accepted > 0.9 * drivers.kinds["VALID"].generated
    for reason in ("WRONG_FRAME_TYPE", "BAD_DLC", "BAD_CRC", "REPEATED_COUNTER", "OUT_OF_RANGE"):
        assert sum(tally.rejects[reason] for tally in drivers.kinds.values()) > 100, reason
    for kind in ("FD", "REMOTE", "ERROR_FLAG", "SHORT_DLC", "DLC_DATA_MISMATCH", "OUT_OF_RANGE"):
        assert drivers.kinds[kind].accepted == 0, kind
    assert drivers.kinds["FOREIGN_ID"].ignored == drivers.kinds["FOREIGN_ID"].generated
    runtime = report.paths["runtime"]
    assert runtime.supervisor_violations == 0 and runtime.unsafe_outputs == 0


def test_the_service_receive_path_over_a_virtual_bus_decides_as_the_validator(
        fuzz_run: tuple[FuzzReport, Path]) -> None:
    report, _ = fuzz_run
    bus = report.bus
    assert bus is not None and bus.exceptions == 0, bus and bus.first_exception
    assert bus.frames_sent == CI_FRAMES
    assert bus.accepted == bus.validator_accepted
    assert bus.rejects == bus.validator_rejects
    assert bus.cycles == bus.validator_cycles > 1000
    assert bus.error_frames == bus.error_frames_sent > 1000  # counted by the port, not a driver
    assert bus.filtered_frames > 1000
    assert bus.max_frames_per_cycle <= RuntimeConfig().loop.max_frames_per_cycle


def test_the_replay_decides_as_the_validator(fuzz_run: tuple[FuzzReport, Path]) -> None:
    report, _ = fuzz_run
    replay = report.replay
    assert replay is not None and not replay.exception
    assert replay.frames_read == CI_FRAMES and replay.skipped_lines == 0
    assert replay.accepted == replay.validator_accepted
    assert replay.rejects == replay.validator_rejects
    assert replay.cycles == replay.validator_cycles > 1000


def test_rowpilot_replay_on_the_fuzzed_log_exits_0_and_counts_the_rejects(
        fuzz_run: tuple[FuzzReport, Path]) -> None:
    report, log_path = fuzz_run
    assert report.replay is not None
    completed = subprocess.run([sys.executable, "-m", "firmware.cli", "replay", str(log_path),
                                "--summary"],
                               capture_output=True, text=True, timeout=120, check=False)
    assert completed.returncode == 0, completed.stderr
    assert "Traceback" not in completed.stderr + completed.stdout
    printed: dict[str, dict[str, int]] = {}
    for match in re.finditer(r"^  ([A-Z_]+): (.+)$", completed.stdout, re.MULTILINE):
        counts = dict(re.findall(r"([A-Z_]+) (\d+)", match.group(2)))
        printed[match.group(1)] = {reason: int(count) for reason, count in counts.items()
                                   if reason != RejectReason.INCOMPLETE_CYCLE.name}
    expected = {name: counts for name, counts in report.replay.validator_rejects.items()
                if counts}
    assert printed == expected
