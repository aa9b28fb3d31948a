"""SIGTERM and SIGINT as a request to stop, caught from the first line of `rowpilot run`.

Until a handler is installed, Python's defaults apply: SIGTERM kills the process (status
-15, no last frame) and SIGINT raises KeyboardInterrupt wherever the start-up happens to be.
The CLI installs this handler first thing when the command is ``run`` (the service again,
the same request) — before the heavy imports, the configuration, the fuzzy table and the
bus; only the interpreter's own start-up (and ``site``) comes before. Each start-up step
checks ``requested``: before the bus is open it ends with exit 0 and
nothing sent, after that the loop ends at once and sends its last frame (speeds 0, Enable 0).
A signal that arrives during a blocking call (the bus's connect) only sets the flag: the
call resumes (PEP 475) and the check after it sees the request.

Once the service is done (the stop frames sent), ``ignore_further()`` sets the signals to
SIG_IGN: Python's finalization puts every signal with a Python handler back to SIG_DFL, so a
second SIGTERM in the last milliseconds would otherwise end a clean stop with status -15.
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
        self._previous: dict[int, object] = {}

    def handle(self, signal_number: int, frame: FrameType | None = None) -> None:
        if not self.requested:
            self.signal_number = signal_number
        self.requested = True

    def install(self) -> StopRequest:
        for number in STOP_SIGNALS:
            self._previous[number] = signal.signal(number, self.handle)
        return self

    def restore(self) -> None:
        """The handlers from before ``install()`` (a caller in the same process goes on)."""
        global _PROCESS_REQUEST
        for number, handler in self._previous.items():
            signal.signal(number, handler)  # type: ignore[arg-type]
        if _PROCESS_REQUEST is self:
            _PROCESS_REQUEST = None

    @staticmethod
    def ignore_further() -> None:
        """The process is ending cleanly: later stop signals change nothing (see above)."""
        for number in STOP_SIGNALS:
            signal.signal(number, signal.SIG_IGN)

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signal_number).name if self.signal_number else "none"


_PROCESS_REQUEST: StopRequest | None = None


def install_for_process() -> StopRequest:
    """The process's one stop request, installed at the first call: `rowpilot run`'s main
    calls it before parsing its arguments, the service again (the same request, so a
    signal in between is not lost)."""
    global _PROCESS_REQUEST
    if _PROCESS_REQUEST is None:
        _PROCESS_REQUEST = StopRequest().install()
    return _PROCESS_REQUEST
