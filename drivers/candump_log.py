"""candump ``-l`` log lines, written deterministically, with an optional size-bounded rotation.

Format (can-utils ``candump -l``, read by ``canplayer``, python-can and ``cantools decode``):
``(1700000000.123456) can0 101#0011223344556677``. Received frames and sent frames are
both written; the direction does not exist in this format, so replay tells them apart by ID.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TextIO

import can

_HEX = [f"{value:02X}" for value in range(256)]
CAN_ERROR_FLAG = 0x20000000  # linux/can.h CAN_ERR_FLAG: candump writes it into the ID


def format_frame(message: can.Message, channel: str, time_offset: float = 0.0) -> str:
    """One candump -l line for ``message`` (six decimals: microsecond timestamps).

    ``time_offset`` is added to the frame's timestamp: the service stamps frames on the
    monotonic clock and logs them on the wall clock, as candump does.
    """
    if message.is_error_frame:
        # as candump: the error class with CAN_ERR_FLAG, so a reader never takes it for data
        identifier = f"{CAN_ERROR_FLAG | (message.arbitration_id & 0x1FFFFFFF):08X}"
    elif message.is_extended_id:
        identifier = f"{message.arbitration_id:08X}"
    else:
        identifier = f"{message.arbitration_id:03X}"
    if message.is_remote_frame and not message.is_error_frame:
        body = "R"
    else:
        data = "".join([_HEX[value] for value in message.data[: message.dlc]])
        if message.is_fd:  # candump: ID##<flags nibble><data>, BRS = 1, ESI = 2
            flags = (1 if message.bitrate_switch else 0) | (2 if message.error_state_indicator else 0)
            body = f"#{flags:X}{data}"
        else:
            body = data
    return f"({message.timestamp + time_offset:.6f}) {channel} {identifier}#{body}\n"


class CandumpWriter:
    """Writes frames to one candump log; ``max_bytes`` > 0 rotates it like logrotate.

    On rotation ``rowpilot.log`` becomes ``rowpilot.log.1`` (older ones shift up to
    ``backups``; the oldest is removed), so the newest traffic is always in ``path``.
    """

    def __init__(self, path: str | Path, channel: str = "can0", max_bytes: int = 0,
                 backups: int = 5, time_offset: float = 0.0) -> None:
        self.path = Path(path)
        self.time_offset = time_offset
        self.channel = channel
        self.max_bytes = max_bytes
        self.backups = backups
        self.frames = 0
        self.rotations = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: TextIO = self.path.open("w", encoding="ascii", newline="\n")
        self._size = 0

    def write(self, message: can.Message) -> None:
        line = format_frame(message, self.channel, self.time_offset)
        if self.max_bytes and self._size + len(line) > self.max_bytes:
            self._rotate()
        self._file.write(line)
        self._size += len(line)
        self.frames += 1

    def _rotate(self) -> None:
        self._file.close()
        if self.backups > 0:
            for index in range(self.backups - 1, 0, -1):
                older = self.path.with_name(f"{self.path.name}.{index}")
                if older.exists():
                    os.replace(older, self.path.with_name(f"{self.path.name}.{index + 1}"))
            os.replace(self.path, self.path.with_name(f"{self.path.name}.1"))
        self._file = self.path.open("w", encoding="ascii", newline="\n")
        self._size = 0
        self.rotations += 1

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            self._file.close()

    def __enter__(self) -> CandumpWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
