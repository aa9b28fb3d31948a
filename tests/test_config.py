"""Configuration: defaults round-trip, and every kind of bad file is refused with a clear message."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from firmware.config_loader import config_hash, load_config, parse_config, render_defaults
from firmware.config_schema import RuntimeConfig
from firmware.errors import ConfigError


def test_rendered_defaults_parse_back_to_the_defaults() -> None:
    assert parse_config(render_defaults()) == RuntimeConfig()


def test_every_key_of_the_default_file_has_a_comment() -> None:
    lines = render_defaults().splitlines()
    for index, line in enumerate(lines):
        if line.startswith("  ") and not line.startswith("  #"):
            assert lines[index - 1].startswith("  # "), f"no comment above {line!r}"


def test_document_values_are_the_defaults() -> None:
    config = RuntimeConfig()
    assert config.navigation.turn_begin_angle == pytest.approx(math.pi / 3.5)
    assert config.navigation.turn_merge_angle == pytest.approx(math.pi / 6)
    assert (config.navigation.intercept_update_ratio, config.navigation.intercept_switch_ratio,
            config.navigation.intercept_switch_min) == (1.1, 0.6, 0.5)
    assert config.navigation.turn_speed == 0.25
    assert config.navigation.single_line_distance == 1.5
    assert (config.navigation.stop_speed_threshold, config.navigation.stop_dwell_s,
            config.navigation.stop_timeout_s) == (0.02, 0.2, 2.0)
    assert config.loop.rate_hz == 100.0


def test_partial_file_keeps_other_defaults() -> None:
    config = parse_config("navigation:\n  turn_pattern: left-only\n  corridors: 3\n")
    assert config.navigation.turn_pattern == "left-only"
    assert config.navigation.corridors == 3
    assert config.navigation.turn_speed == 0.25
    assert config.vehicle == RuntimeConfig().vehicle


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("loop:\n  rate_hz: 5\n", "loop.rate_hz: 5.0 (float) is out of range (allowed 10.0 .. 1000.0)"),
        ("loop:\n  rate_hz: 2000\n", "loop.rate_hz: 2000.0 (float) is out of range"),
        ("navigation:\n  turn_pattern: zigzag\n",
         "navigation.turn_pattern: 'zigzag' is not allowed (one of: serpentine, left-only)"),
        ("bus:\n  bitrat: 500000\n", "bus.bitrat: unknown key (allowed here: interface"),
        ("wheels:\n  left: 1\n", "wheels: unknown key"),
        ("loop: [1, 2]\n", "loop: expected a mapping (section), got list"),
        ("vehicle:\n  body_length: yes\n", "vehicle.body_length: expected a number, got True (bool)"),
        ("vehicle:\n  body_length: .nan\n", "vehicle.body_length: nan (float) is not a finite number"),
        ("navigation:\n  corridors: 2.5\n", "navigation.corridors: expected an integer, got 2.5 (float)"),
        ("navigation:\n  corridors: -1\n", "navigation.corridors: -1 (int) is out of range"),
        ("realtime:\n  mlockall: 1\n", "realtime.mlockall: expected true or false, got 1 (int)"),
        ("bus:\n  channel: 7\n", "bus.channel: expected a string, got 7 (int)"),
        ("fuzzy:\n  position_peaks: [1, x]\n", "fuzzy.position_peaks[1]: expected a number, got 'x'"),
        ("loop:\n  rate_hz: [\n", "unreadable YAML at line"),
        ("- a\n- b\n", "the top level must be a mapping of sections, got list"),
        ("bus:\n  host: 10.0.0.1\n", "bus.host: '10.0.0.1' is not allowed"),
    ],
)
def test_bad_files_are_refused_with_the_key_path(text: str, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_config(text, source="robot.yaml")
    assert str(caught.value).startswith("robot.yaml: ")
    assert message in str(caught.value)


def test_unreadable_file_names_the_path(tmp_path) -> None:
    missing = tmp_path / "missing.yaml"
    with pytest.raises(ConfigError, match=r"missing\.yaml: cannot read the configuration file"):
        load_config(missing)


def test_empty_file_is_all_defaults(tmp_path) -> None:
    path = tmp_path / "empty.yaml"
    path.write_text("")
    assert load_config(path) == RuntimeConfig()


def test_hash_changes_with_any_value() -> None:
    base = config_hash(RuntimeConfig())
    assert base == config_hash(parse_config(""))
    assert base != config_hash(parse_config("gate:\n  max_acceleration: 2.0\n"))


def test_check_config_command_exit_codes(tmp_path) -> None:
    good = tmp_path / "good.yaml"
    good.write_text("loop:\n  rate_hz: 50\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text("loop:\n  rate_hz: 5\n")
    run = [sys.executable, "-m", "firmware.cli", "check-config"]
    ok = subprocess.run([*run, str(good)], capture_output=True, text=True, check=False)
    assert ok.returncode == 0, ok.stderr
    refused = subprocess.run([*run, str(bad)], capture_output=True, text=True, check=False)
    assert refused.returncode == 2
    assert "loop.rate_hz" in refused.stderr
    assert "Traceback" not in refused.stderr


# -- refused by `rowpilot run` before any bus is opened --------------------------------------
RUN_REFUSALS = [
    ("loop:\n  rate_hz: 5\n", "loop.rate_hz: 5.0 (float) is out of range (allowed 10.0 .. 1000.0)"),
    ("bus:\n  bitrat: 500000\n", "bus.bitrat: unknown key"),
    ("timeouts:\n  perception_s: fast\n", "timeouts.perception_s: expected a number, got 'fast'"),
    ("loop:\n  rate_hz: [\n", "unreadable YAML at line"),
    ("recorder:\n  backups: -1\n", "recorder.backups: -1 (int) is out of range"),
]


def _run_in_process(arguments: list[str]) -> int:
    from firmware.cli import main

    return main(arguments)


@pytest.mark.parametrize(("text", "message"), RUN_REFUSALS)
def test_run_refuses_a_bad_configuration_before_opening_the_bus(
        tmp_path, capsys: pytest.CaptureFixture[str], text: str, message: str) -> None:
    """Exit code 2, one stderr line naming the key path, and no frame on the configured bus
    (a virtual channel this test listens on)."""
    import can

    channel = f"rowpilot-config-refusal-{tmp_path.name}"
    path = tmp_path / "bad.yaml"
    # The bus comes from the command line: a `bus:` section here and one in `text` would be
    # a duplicate key (refused; YAML alone would silently keep only the last one).
    path.write_text("realtime:\n  freeze_gc: false\n" + text)
    listener = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    try:
        assert _run_in_process(["run", "--config", str(path), "--interface", "virtual",
                                "--channel", channel, "--duration", "0.05"]) == 2
        assert listener.recv(0.2) is None
    finally:
        listener.shutdown()
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("rowpilot run: ") and message in lines[0]
    assert "Traceback" not in lines[0]


def test_run_with_a_good_configuration_opens_the_bus_and_logs_version_and_hash(
        tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    """The counterpart of the refusals: the same file without the bad key sends frames."""
    import logging

    import can

    from firmware import __version__

    channel = f"rowpilot-config-good-{tmp_path.name}"
    path = tmp_path / "good.yaml"
    path.write_text(f"bus:\n  interface: virtual\n  channel: {channel}\n"
                    "realtime:\n  freeze_gc: false\n")
    listener = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    try:
        assert _run_in_process(["run", "--config", str(path), "--duration", "0.05"]) == 0
        assert listener.recv(0.5) is not None
    finally:
        listener.shutdown()
        logging.getLogger("rowpilot").propagate = True
    output = capsys.readouterr().out
    expected_hash = config_hash(load_config(path))
    start_line = next(line for line in output.splitlines() if "starting" in line)
    assert f"rowpilot {__version__} starting" in start_line
    assert f"hash {expected_hash}" in start_line


def test_version_option_prints_the_version() -> None:
    from firmware import __version__

    result = subprocess.run([sys.executable, "-m", "firmware.cli", "--version"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0
    assert result.stdout.strip() == f"rowpilot {__version__}"
