"""Writing replay outputs as candump logs and comparing them with a reference."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from drivers.can_database import load_database
from firmware.time_base import MICROSECONDS
from tools.replay.log_input import LogSource
from tools.replay.replay_engine import OUTPUT_IDS, OutputFrame


def format_output_line(frame: OutputFrame, channel: str) -> str:
    seconds, micros = divmod(frame.time_us, MICROSECONDS)
    return f"({seconds}.{micros:06d}) {channel} {frame.frame_id:03X}#{frame.data.hex().upper()}\n"


def write_candump(frames: Sequence[OutputFrame], path: str | Path, channel: str = "can0") -> None:
    """The frames as a ``candump -l`` log (byte-identical for identical frames)."""
    with open(path, "w", encoding="ascii", newline="\n") as output:
        output.writelines(format_output_line(frame, channel) for frame in frames)


def read_reference(path: str | Path) -> list[OutputFrame]:
    """The controller frames of a log: a replay reference, or a whole recording (whose
    inputs are skipped) — so a recording can be checked against itself (round trip)."""
    source = LogSource(Path(path))
    return [OutputFrame(round(message.timestamp * MICROSECONDS), message.arbitration_id,
                        bytes(message.data)) for message in source.frames()
            if message.arbitration_id in OUTPUT_IDS and not message.is_extended_id]


E2E_SIGNALS = ("Crc", "Counter")


@dataclass(slots=True, frozen=True)
class Divergence:
    index: int
    time: float
    message: str
    signal: str
    expected: str
    got: str

    def describe(self) -> str:
        return (f"first divergence at frame {self.index} (t = {self.time:.6f} s), {self.message}"
                f" {self.signal}: expected {self.expected}, got {self.got}")


def first_divergence(expected: Sequence[OutputFrame], got: Sequence[OutputFrame]
                     ) -> Divergence | None:
    """The first frame where two output sequences differ, named by message and signal."""
    database = load_database()
    for index, (want, have) in enumerate(zip(expected, got, strict=False)):
        if want == have:
            continue
        time = want.time_us / MICROSECONDS
        if want.time_us != have.time_us:
            return Divergence(index, time, _name(database, want.frame_id), "time",
                              f"{want.time_us / MICROSECONDS:.6f}", f"{have.time_us / MICROSECONDS:.6f}")
        if want.frame_id != have.frame_id:
            return Divergence(index, time, "frame", "id", _name(database, want.frame_id),
                              _name(database, have.frame_id))
        message = database.get_message_by_frame_id(want.frame_id)
        wanted = dict(message.decode(want.data, decode_choices=False))  # type: ignore[arg-type]
        had = dict(message.decode(have.data, decode_choices=False))  # type: ignore[arg-type]
        # Payload signals first: a changed speed also changes the Crc, and the speed is the news.
        signals = sorted(message.signals, key=lambda signal: signal.name in E2E_SIGNALS)
        for signal in signals:
            if wanted[signal.name] != had[signal.name]:
                return Divergence(index, time, message.name, signal.name,
                                  str(wanted[signal.name]), str(had[signal.name]))
        return Divergence(index, time, message.name, "data", want.data.hex(), have.data.hex())
    if len(expected) != len(got):
        index = min(len(expected), len(got))
        longer = expected if len(expected) > len(got) else got
        time = longer[index].time_us / MICROSECONDS
        return Divergence(index, time, _name(database, longer[index].frame_id), "frames",
                          f"{len(expected)} frames", f"{len(got)} frames")
    return None


def _name(database: object, frame_id: int) -> str:
    try:
        return database.get_message_by_frame_id(frame_id).name  # type: ignore[attr-defined]
    except KeyError:
        return f"0x{frame_id:03X}"
