"""Reading CAN logs for replay: candump ``-l`` natively, every other python-can format by suffix.

What happens to bad input (documented in the README):
- candump ``.log`` (and ``.log.gz``): a garbled or truncated line is skipped and counted
  (``skipped_lines``, with the first bad line's number and text), the rest replays.
- other formats (``.asc``, ``.blf``, ``.trc``, ``.csv``, ``.gz`` of them) are read with
  ``can.LogReader``; an unreadable file or record ends the input with a ``LogFormatError``
  naming the file and the number of frames read before it — nothing is replayed from it.
- a log with no frames at all is a ``LogFormatError``.
"""

from __future__ import annotations

import gzip
import io
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import can

from firmware.errors import LogFormatError

CANDUMP_SUFFIX = ".log"
CAN_ERROR_FLAG = 0x20000000
SUPPORTED_SUFFIXES = (".log", ".asc", ".blf", ".trc", ".csv", ".mf4")


@dataclass(slots=True)
class LogStatistics:
    frames: int = 0
    skipped_lines: int = 0
    first_skipped: str = ""  # "line 17: (12.3) can0 10#zz"
    error_frames: int = 0


@dataclass(slots=True)
class LogSource:
    """An input log: iterate ``frames()`` once; ``statistics`` fills as it goes."""

    path: Path
    statistics: LogStatistics = field(default_factory=LogStatistics)

    @property
    def format(self) -> str:
        suffixes = [suffix.lower() for suffix in self.path.suffixes]
        if suffixes and suffixes[-1] == ".gz":
            suffixes = suffixes[:-1]
        return suffixes[-1] if suffixes else ""

    def frames(self) -> Iterator[can.Message]:
        if self.format not in SUPPORTED_SUFFIXES:
            raise LogFormatError(
                f"{self.path}: unknown log format {''.join(self.path.suffixes) or '(no suffix)'} "
                f"(supported: {', '.join(SUPPORTED_SUFFIXES)}, optionally .gz)")
        if not self.path.is_file():
            raise LogFormatError(f"{self.path}: no such log file")
        if self.format == CANDUMP_SUFFIX:
            yield from self._candump_frames()
        else:
            yield from self._python_can_frames()
        if self.statistics.frames == 0:
            raise LogFormatError(f"{self.path}: the log holds no CAN frames")

    def _open_text(self) -> TextIO:
        if self.path.suffix.lower() == ".gz":
            return io.TextIOWrapper(gzip.open(self.path, "rb"), encoding="ascii", errors="replace")
        return self.path.open("r", encoding="ascii", errors="replace")

    def _candump_frames(self) -> Iterator[can.Message]:
        statistics = self.statistics
        try:
            with self._open_text() as lines:
                for number, line in enumerate(lines, start=1):
                    message = parse_candump_line(line)
                    if message is None:
                        if line.strip():
                            statistics.skipped_lines += 1
                            if not statistics.first_skipped:
                                statistics.first_skipped = f"line {number}: {line.strip()[:60]}"
                        continue
                    if message.is_error_frame:
                        statistics.error_frames += 1
                    statistics.frames += 1
                    yield message
        except (OSError, EOFError, gzip.BadGzipFile) as error:
            raise LogFormatError(f"{self.path}: unreadable after {statistics.frames} frames: "
                                 f"{error}") from error

    def _python_can_frames(self) -> Iterator[can.Message]:
        statistics = self.statistics
        try:
            reader = can.LogReader(self.path)
        except Exception as error:  # readers parse headers on open and raise what they hit
            raise LogFormatError(f"{self.path}: cannot open as {self.format}: "
                                 f"{type(error).__name__}: {error}") from error
        try:
            with reader:
                for message in reader:
                    if message.is_error_frame:
                        statistics.error_frames += 1
                    statistics.frames += 1
                    yield message
        except Exception as error:  # a foreign format's reader may raise anything on bad bytes
            raise LogFormatError(f"{self.path}: unreadable after {statistics.frames} frames "
                                 f"({type(error).__name__}: {error})") from error


_CLASSIC_FRAME_LENGTH = len("123#0011223344556677")
# The IDs of the fast path by their text: a log holds a handful of them, and a dict hit costs
# a quarter of int(text, 16). Filled on first sight with what int() gives (bounded: 3 chars).
_STANDARD_IDS: dict[str, int] = {}
# int(text, 16) also takes a sign, a 0x prefix and underscores ("-12", "0x1", "1_2"): an ID
# is hex digits only.
_HEX_DIGITS = frozenset("0123456789abcdefABCDEF")


def parse_candump_line(line: str) -> can.Message | None:
    """One ``candump -l`` line as a message, or None when it is not a valid frame line."""
    parts = line.split()
    # Fast path: a classic standard-ID frame with 8 data bytes, nearly every line of a log.
    # (split() never yields an empty part, so [0] and [-1] exist.)
    if len(parts) == 3:
        stamp, channel, frame = parts
        if (len(frame) == _CLASSIC_FRAME_LENGTH and frame[3] == "#" and stamp[0] == "("
                and stamp[-1] == ")"):
            identifier = frame[:3]
            try:
                timestamp = float(stamp[1:-1])
                can_id = _STANDARD_IDS.get(identifier)
                if can_id is None:
                    if not _HEX_DIGITS.issuperset(identifier):
                        return None
                    can_id = _STANDARD_IDS[identifier] = int(identifier, 16)
                # 16 characters and no whitespace (split): 8 bytes, or ValueError
                payload = bytearray.fromhex(frame[4:])  # can.Message keeps a bytearray as is
            except ValueError:
                return None
            if not math.isfinite(timestamp):
                return None
            # Positional: keyword arguments cost more than the rest of the constructor in
            # Python 3.11 (0.34 µs against 0.73 µs a message, a million of them per replay).
            # (timestamp, arbitration_id, is_extended_id, is_remote_frame, is_error_frame,
            # channel, dlc, data); the other fields keep their defaults, check is False.
            return can.Message(timestamp, can_id, False, False, False, channel, 8, payload)
    return _parse_general(parts)


def _parse_general(parts: list[str]) -> can.Message | None:
    if len(parts) < 3 or len(parts) > 4:
        return None
    stamp, channel, frame = parts[0], parts[1], parts[2]
    if len(stamp) < 3 or stamp[0] != "(" or stamp[-1] != ")":
        return None
    identifier, separator, data = frame.partition("#")
    if not separator or not 1 <= len(identifier) <= 8 or not _HEX_DIGITS.issuperset(identifier):
        return None
    try:
        timestamp = float(stamp[1:-1])
        can_id = int(identifier, 16)
        is_fd = brs = esi = is_remote = False
        dlc = 0
        payload: bytes | None
        if data.startswith("#"):  # CAN FD: ##<flags><data>
            flags = int(data[1], 16)
            is_fd, brs, esi = True, bool(flags & 1), bool(flags & 2)
            data = data[2:]
        if data[:1] in ("R", "r"):
            is_remote = True
            dlc = int(data[1:]) if len(data) > 1 else 0
            payload = None
        else:
            payload = bytes.fromhex(data)
            dlc = len(payload)
    except (ValueError, IndexError):
        return None
    if not math.isfinite(timestamp):
        return None
    if can_id & CAN_ERROR_FLAG:
        return can.Message(timestamp=timestamp, is_error_frame=True, channel=channel)
    return can.Message(timestamp=timestamp, arbitration_id=can_id & 0x1FFFFFFF,
                       is_extended_id=len(identifier) > 3, is_remote_frame=is_remote,
                       is_fd=is_fd, bitrate_switch=brs, error_state_indicator=esi, dlc=dlc,
                       data=payload, channel=channel, check=False)
