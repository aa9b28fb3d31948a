"""SIGTERM and SIGINT as a request to stop, caught from the first line of `rowpilot run`.

Until a handler is installed, Python's defaults apply: SIGTERM kills the process (status
-15, no last frame) and SIGINT raises KeyboardInterrupt wherever the start-up happens to be.
The service installs this handler before its heavy imports, configuration, fuzzy table and
bus; each start-up step checks ``requested``: before the bus is open it ends with exit 0 and
nothing sent, after that the loop ends at once and sends its last frame (speeds 0, Enable 0).
A signal that arrives during a blocking call (the bus's connect) only sets the flag: the
call resumes (PEP 475) and the check after it sees the request.
"""

from __future__ import annotations

import signal
from types import FrameType

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class StopRequest:
    """Set by the first stop signal; later ones change nothing (also during the last frame)."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_number = 0

    def handle(self, signal_number: int, frame: FrameType | None = None) -> None:
        if not self.requested:
            self.signal_number = signal_number
        self.requested = True

    def install(self) -> StopRequest:
        for number in STOP_SIGNALS:
            signal.signal(number, self.handle)
        return self

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signal_number).name if self.signal_number else "none"
