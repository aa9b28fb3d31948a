"""candump replay: round trip, determinism, reference check, bad logs, formats, playback."""

from __future__ import annotations

import dataclasses
import gzip
import subprocess
import sys
import threading
from pathlib import Path

import can
import pytest

from firmware.config_schema import RuntimeConfig
from firmware.errors import LogFormatError
from tools.bench.bench_runner import run_bench
from tools.bench.scenarios import load_scenario
from tools.replay.log_input import LogSource, parse_candump_line
from tools.replay.playback import play
from tools.replay.reference_check import first_divergence, read_reference, write_candump
from tools.replay.replay_engine import CONTROLLER_STATUS_ID, WHEEL_COMMAND_ID, ReplayEngine

ROWPILOT = [sys.executable, "-m", "firmware.cli"]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 16 s bench run of the seed scenario: start, a forward pass, the end of the row."""
    path = tmp_path_factory.mktemp("replay") / "seed.log"
    scenario = load_scenario("seed")
    scenario = dataclasses.replace(
        scenario, bench=dataclasses.replace(scenario.bench, max_sim_time_s=16.0))
    run_bench(scenario, log_path=str(path))
    return path


def replay(path: Path, config: RuntimeConfig | None = None):
    engine = ReplayEngine(config or RuntimeConfig())
    return engine.run(LogSource(path).frames())


def run_cli(*arguments: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*ROWPILOT, *arguments], capture_output=True, text=True, check=False,
                          timeout=120)


def test_round_trip_reproduces_the_recorded_controller_frames(recording: Path) -> None:
    result = replay(recording)
    assert result.outputs, "the replay sent nothing"
    assert result.outputs == result.recorded_outputs
    names = {state for _, _, state in result.transitions}
    assert "FORWARD" in names and "LINEAR_STOP" in names


def test_cli_check_against_the_recording_itself(recording: Path) -> None:
    completed = run_cli("replay", str(recording), "--check", str(recording))
    assert completed.returncode == 0, completed.stderr
    assert "matches" in completed.stdout


def test_output_is_byte_identical_across_runs(recording: Path, tmp_path: Path) -> None:
    first, second = tmp_path / "first.log", tmp_path / "second.log"
    for out in (first, second):
        completed = run_cli("replay", str(recording), "--out", str(out))
        assert completed.returncode == 0, completed.stderr
    assert first.read_bytes() == second.read_bytes()
    # The output is a candump -l log that python-can reads back.
    frames = list(can.LogReader(str(first)))
    assert {frame.arbitration_id for frame in frames} == {WHEEL_COMMAND_ID, CONTROLLER_STATUS_ID}


def test_outputs_are_stamped_on_the_cycle_grid(recording: Path) -> None:
    result = replay(recording)
    start = result.outputs[0].time_us
    assert all((frame.time_us - start) % 10_000 == 0 for frame in result.outputs)


def test_a_changed_configuration_is_reported_as_a_readable_divergence(
        recording: Path, tmp_path: Path) -> None:
    reference = tmp_path / "reference.log"
    assert run_cli("replay", str(recording), "--update", str(reference)).returncode == 0
    config = tmp_path / "slower.yaml"
    config.write_text("vehicle:\n  max_wheel_speed: 0.8\n")
    completed = run_cli("replay", str(recording), "--config", str(config), "--check",
                        str(reference))
    assert completed.returncode == 1
    assert "first divergence" in completed.stderr
    assert "WHEEL_COMMAND" in completed.stderr
    assert "Speed" in completed.stderr and "expected" in completed.stderr


def test_divergence_names_message_and_signal() -> None:
    from tools.replay.replay_engine import OutputFrame

    expected = [OutputFrame(0, CONTROLLER_STATUS_ID, bytes.fromhex("0000010000000000"))]
    got = [OutputFrame(0, CONTROLLER_STATUS_ID, bytes.fromhex("0000020000000000"))]
    divergence = first_divergence(expected, got)
    assert divergence is not None
    assert divergence.message == "CONTROLLER_STATUS"
    assert divergence.signal == "Supervisor"
    assert (divergence.expected, divergence.got) == ("1", "2")
    shorter = first_divergence(expected + expected, expected)
    assert shorter is not None and shorter.signal == "frames"


def test_same_outputs_from_asc_and_gzip_as_from_candump(recording: Path, tmp_path: Path) -> None:
    asc = tmp_path / "seed.asc"
    with can.ASCWriter(str(asc)) as writer:
        for message in can.LogReader(str(recording)):
            writer.on_message_received(message)
    gz = tmp_path / "seed.log.gz"
    gz.write_bytes(gzip.compress(recording.read_bytes()))
    reference = replay(recording).outputs
    assert replay(gz).outputs == reference
    asc_outputs = replay(asc).outputs
    assert [(frame.frame_id, frame.data) for frame in asc_outputs] == [
        (frame.frame_id, frame.data) for frame in reference]


def test_garbled_and_truncated_lines_are_counted_and_skipped(recording: Path,
                                                           tmp_path: Path) -> None:
    lines = recording.read_text().splitlines(keepends=True)
    damaged = tmp_path / "damaged.log"
    damaged.write_text("".join(lines[:200]) + "this is not a frame\n(12.5) vcan0 101#ZZ\n"
                       + "".join(lines[200:400]) + lines[400][:9])
    source = LogSource(damaged)
    result = ReplayEngine(RuntimeConfig()).run(source.frames())
    assert source.statistics.skipped_lines == 3
    assert source.statistics.first_skipped.startswith("line 201: this is not a frame")
    assert result.input_frames > 0
    completed = run_cli("replay", str(damaged), "--summary")
    assert completed.returncode == 0
    assert "skipped 3 unreadable lines" in completed.stdout
    assert "Traceback" not in completed.stderr


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("empty.log", b"", "holds no CAN frames"),
        ("blank.log", b"\n\n", "holds no CAN frames"),
        ("noise.log", b"hello\nworld\n", "holds no CAN frames"),
        ("broken.blf", b"LOGG\x00\x01garbage", "seed"),
        ("broken.asc", b"date Mon Jan 1\nbase hex timestamps absolute\n 1.0 1 zz Rx d 8\n",
         "seed"),
        ("frames.xyz", b"1 2 3\n", "unknown log format .xyz"),
    ],
)
def test_bad_logs_give_a_clear_error_and_no_traceback(tmp_path: Path, name: str, content: bytes,
                                                      message: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    completed = run_cli("replay", str(path))
    assert completed.returncode == 2, completed.stdout
    assert "Traceback" not in completed.stderr
    assert str(path) in completed.stderr
    if message != "seed":
        assert message in completed.stderr


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(LogFormatError, match="no such log file"):
        list(LogSource(tmp_path / "absent.log").frames())


def test_other_ids_are_ignored_and_recorded_outputs_kept_apart(recording: Path,
                                                              tmp_path: Path) -> None:
    lines = recording.read_text().splitlines(keepends=True)
    foreign = tmp_path / "foreign.log"
    foreign.write_text("".join(line for line in lines[:300])
                       + "(0.004000) vcan0 7DF#0201000000000000\n"
                       + "".join(lines[300:]))
    result = replay(foreign)
    assert result.ignored_frames == 1
    assert result.outputs == result.recorded_outputs


def test_summary_lists_transitions_faults_and_rejects(recording: Path, tmp_path: Path) -> None:
    lines = recording.read_text().splitlines(keepends=True)
    corrupted = tmp_path / "corrupted.log"
    # Flip a CRC bit of one perception status frame: it must be rejected by reason.
    index = next(i for i, line in enumerate(lines) if " 100#" in line and i > 100)
    stamp, channel, frame = lines[index].split()
    identifier, data = frame.split("#")
    data = f"{int(data[:2], 16) ^ 0x01:02X}{data[2:]}"
    lines[index] = f"{stamp} {channel} {identifier}#{data}\n"
    corrupted.write_text("".join(lines))
    completed = run_cli("replay", str(corrupted), "--summary")
    assert completed.returncode == 0, completed.stderr
    output = completed.stdout
    assert "INITIAL -> FORWARD" in output
    assert "DISARMED -> RUNNING" in output
    assert "PERCEPTION_STATUS: BAD_CRC 1" in output
    assert "perception cycles dropped" in output


def test_candump_line_parser_handles_every_frame_kind() -> None:
    remote = parse_candump_line("(1.5) can0 123#R\n")
    assert remote is not None and remote.is_remote_frame and remote.dlc == 0
    extended = parse_candump_line("(1.5) can0 12345678#00")
    assert extended is not None and extended.is_extended_id
    fd = parse_candump_line("(1.5) can0 123##1AABB")
    assert fd is not None and fd.is_fd and fd.bitrate_switch and bytes(fd.data) == b"\xaa\xbb"
    error = parse_candump_line("(1.5) can0 20000080#0000000000000000")
    assert error is not None and error.is_error_frame
    for bad in ("", "(1.5) can0", "1.5 can0 123#00", "(x) can0 123#00", "(1.5) can0 123#0",
                "(1.5) can0 123456789#00", "(nan) can0 123#00"):
        assert parse_candump_line(bad) is None, bad


def test_candump_line_parser_takes_hex_digits_only_as_an_id() -> None:
    """int(text, 16) alone would read a sign, a 0x prefix or underscores as an ID."""
    valid = parse_candump_line("(1.5) can0 1A2#0011223344556677")
    assert valid is not None and valid.arbitration_id == 0x1A2
    for identifier in ("-12", "+12", "0x1", "1_2", "-1", "0x123", "1_234567"):
        for data in ("0011223344556677", "00"):  # the 8-byte fast path and the general one
            line = f"(1.5) can0 {identifier}#{data}"
            assert parse_candump_line(line) is None, line


def test_playback_honours_timestamps_and_sends_only_inputs(recording: Path,
                                                          tmp_path: Path) -> None:
    lines = [line for line in recording.read_text().splitlines(keepends=True)
             if line.startswith("(0.")][:400]  # the first 0.3 s or so
    short = tmp_path / "short.log"
    short.write_text("".join(lines))
    channel = f"playback-{id(short)}"
    receiver = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    sender = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    received: list[can.Message] = []
    done = threading.Event()

    def collect() -> None:
        while not done.is_set():
            message = receiver.recv(0.05)
            if message is not None:
                received.append(message)

    thread = threading.Thread(target=collect)
    thread.start()
    try:
        sent = play(LogSource(short).frames(), sender)
    finally:
        done.set()
        thread.join()
        sender.shutdown()
        receiver.shutdown()
    inputs = [line for line in lines if " 200#" not in line and " 300#" not in line]
    assert sent == len(inputs) == len(received)
    assert all(message.arbitration_id not in (WHEEL_COMMAND_ID, CONTROLLER_STATUS_ID)
               for message in received)
    recorded_span = float(inputs[-1].split()[0][1:-1]) - float(inputs[0].split()[0][1:-1])
    played_span = received[-1].timestamp - received[0].timestamp
    assert played_span >= recorded_span * 0.9


def test_reference_round_trip_through_write_and_read(recording: Path, tmp_path: Path) -> None:
    outputs = replay(recording).outputs
    path = tmp_path / "out.log"
    write_candump(outputs, path)
    assert read_reference(path) == outputs
