"""An error frame written to a candump log stays an error frame when it is read back.

Before the fix ``format_frame`` wrote an error frame as a data frame on its error-class
ID, so a log replayed an error frame carrying a valid payload as an accepted frame.
"""

from __future__ import annotations

from pathlib import Path

import can

from drivers.can_database import load_database
from drivers.candump_log import CandumpWriter, format_frame
from drivers.peer_encoders import OperatorPeer
from tools.replay.log_input import LogSource, parse_candump_line


def _error_twin_of_a_valid_command() -> can.Message:
    valid = OperatorPeer(load_database()).message(1, 0, 1.0)  # a valid START
    return can.Message(timestamp=1.0, arbitration_id=valid.arbitration_id, is_error_frame=True,
                       data=valid.data, dlc=8)


def test_an_error_frame_is_written_with_the_error_flag_as_candump_does() -> None:
    line = format_frame(_error_twin_of_a_valid_command(), "can0")
    identifier = line.split()[2].partition("#")[0]
    assert identifier == "20000010"
    parsed = parse_candump_line(line)
    assert parsed is not None and parsed.is_error_frame


def test_a_logged_error_frame_never_replays_as_data(tmp_path: Path) -> None:
    path = tmp_path / "errors.log"
    with CandumpWriter(path) as writer:
        writer.write(_error_twin_of_a_valid_command())
        writer.write(OperatorPeer(load_database()).message(0, 0, 1.01))
    frames = list(LogSource(path).frames())
    assert [frame.is_error_frame for frame in frames] == [True, False]
    python_can = list(can.LogReader(path))
    assert python_can[1].arbitration_id == 0x010 and not python_can[1].is_error_frame
