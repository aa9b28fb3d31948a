"""Configuration files that crashed the loader with a traceback (found by the configuration
fuzzer, tools/reliability/config_fuzzer.py) or were silently misread: each is now refused
with exit code 2 and a message naming the key path."""

from __future__ import annotations

import pytest

from firmware.cli import main
from firmware.config_loader import MAXIMUM_VALUES, load_config, parse_config
from firmware.config_schema import RuntimeConfig
from firmware.errors import ConfigError

ALIAS_BOMB = "".join(
    [f"  - &a{level} [{', '.join([f'*a{level - 1}'] * 10) if level else 'x'}]\n"
     for level in range(7)])  # 10**6 values behind a few lines

REFUSED = [
    # float(int) raised OverflowError
    ("loop:\n  rate_hz: " + "9" * 400 + "\n", "loop.rate_hz: ", "too large for a number"),
    # PyYAML's int() beyond Python's 4300-digit limit raised ValueError
    ("loop:\n  rate_hz: " + "9" * 5000 + "\n", "loop.rate_hz: ", "Exceeds the limit"),
    # an impossible YAML timestamp raised ValueError inside the YAML constructor
    ("bus:\n  channel: 2026-13-45\n", "bus.channel: ", "month must be in 1..12"),
    ("navigation:\n  corridors: !!int twelve\n", "navigation.corridors: ", "unreadable value"),
    # the error preview (json.dumps) raised TypeError on a date key
    ("loop:\n  - {2026-01-01: 1}\n", "loop: ", "expected a mapping (section), got list"),
    # non-finite list items were accepted: an infinite fuzzy term peak
    ("fuzzy:\n  position_peaks: [-1, -0.5, 0, 0.5, .inf]\n", "fuzzy.position_peaks[4]: ",
     "is not a finite number"),
    ("fuzzy:\n  output_peaks: [.nan, -0.6, -0.3, 0, 0.3, 0.6, 1]\n", "fuzzy.output_peaks[0]: ",
     "is not a finite number"),
    # duplicate keys: YAML keeps the last one silently
    ("loop:\n  rate_hz: 100\n  rate_hz: 5000\n", "loop.rate_hz: ", "duplicate key (lines 2 and 3)"),
    ("loop:\n  rate_hz: 50\nvehicle: {}\nloop:\n  lag_window_cycles: 10\n", "loop: ",
     "duplicate key (lines 1 and 4)"),
    # RecursionError in the YAML composer
    ("loop: " + "[" * 5000 + "]" * 5000 + "\n", "unreadable YAML: ", "nested too deeply"),
    # an alias bomb: the error preview serialised all of it
    ("loop:\n" + ALIAS_BOMB, "loop[", f"more than {MAXIMUM_VALUES} values"),
]


@pytest.mark.parametrize(("text", "key", "message"), REFUSED)
def test_bad_input_is_refused_with_the_key(text: str, key: str, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_config(text, source="robot.yaml")
    assert str(caught.value).startswith(f"robot.yaml: {key}")
    assert message in str(caught.value)
    assert len(str(caught.value)) < 400  # a preview, never the whole value


@pytest.mark.parametrize(("text", "key", "message"), REFUSED[:4])
def test_run_exits_2_without_a_traceback(tmp_path, capsys: pytest.CaptureFixture[str],
                                         text: str, key: str, message: str) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    assert main(["run", "--config", str(path), "--interface", "virtual", "--channel",
                 f"bad-input-{tmp_path.name}", "--duration", "0.05"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"rowpilot run: {path}: {key}") and "Traceback" not in error


def test_a_file_that_is_not_utf8_text_is_refused(tmp_path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_bytes(b"loop:\n  rate_hz: 100\n\xff\xfe\x89PNG\x00")
    with pytest.raises(ConfigError, match=r"robot\.yaml: not a text file \(not UTF-8 at byte 21\)"):
        load_config(path)


def test_anchors_aliases_and_merge_keys_stay_valid() -> None:
    config = parse_config(
        "fuzzy:\n  position_terms: &terms [a, b, c, d, e]\n  orientation_terms: *terms\n"
        "  rules: &rules\n" + "".join(f"    - {[['mf', 'mf']] * 5}\n" for _ in range(5)) +
        "navigation: &nav\n  turn_speed: 0.3\n")
    assert config.fuzzy.orientation_terms == ["a", "b", "c", "d", "e"]
    assert config.navigation.turn_speed == 0.3
    merged = parse_config("loop:\n  <<: {rate_hz: 50.0, lag_window_cycles: 10}\n  rate_hz: 20\n")
    assert (merged.loop.rate_hz, merged.loop.lag_window_cycles) == (20.0, 10)


def test_a_normal_date_is_still_a_wrong_type_not_a_string() -> None:
    with pytest.raises(ConfigError, match=r"bus\.channel: expected a string, got datetime\.date"):
        parse_config("bus:\n  channel: 2026-01-01\n")
    assert parse_config("bus:\n  channel: '2026-01-01'\n").bus.channel == "2026-01-01"
    assert parse_config("") == RuntimeConfig()


@pytest.mark.parametrize("channel", ['""', '"can 0"', '"can0\\t"', '"cän"', '"\\ud800"'])
def test_a_channel_no_interface_can_open_is_refused(channel: str) -> None:
    """An empty channel or one with a space made the socketcand handshake wait for ever
    (`rowpilot run` hung before its loop); a non-ASCII one failed only at the bus."""
    with pytest.raises(ConfigError, match=r"^robot\.yaml: bus\.channel: .* is not a channel name"):
        parse_config(f"bus:\n  channel: {channel}\n", source="robot.yaml")


@pytest.mark.parametrize("channel", ["can0", "vcan0", "PCAN_USBBUS1", "/dev/ttyACM0@115200",
                                     "rowpilot-bench-17"])
def test_usual_channels_stay_valid(channel: str) -> None:
    assert parse_config(f"bus:\n  channel: {channel}\n").bus.channel == channel
