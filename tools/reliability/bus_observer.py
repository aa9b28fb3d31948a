"""A listener on the loopback hub that keeps every frame with its arrival time.

The signal trials judge the controller by what the motor driver sees: the frames on the hub,
not the controller's own account. The observer is one socketcand client read by a thread;
``sync()`` makes sure every frame a finished controller sent has been read: the hub forwards
a client's frames in order before it drops the closed client, so once the controller's
connection is gone, a marker frame sent afterwards by another client arrives behind them.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import can

from drivers.socketcand_handshake import SocketcandBus

MARKER_ID = 0x7FF  # not in the contract: the controller ignores it


@dataclass(slots=True, frozen=True)
class ObservedFrame:
    arrival: float  # time.monotonic() when the observer read it
    message: can.Message


def hub_bus(port: int) -> can.BusABC:
    # the project's client: python-can's refuses a frame that arrives with the rawmode ok
    return SocketcandBus(channel="can0", host="127.0.0.1", port=port, tcp_tune=True)


class BusObserver:
    """Every frame on the hub since ``start()``, in arrival order (``frames``)."""

    def __init__(self, port: int) -> None:
        self.frames: list[ObservedFrame] = []
        self._bus = hub_bus(port)
        self._port = port
        self._condition = threading.Condition()
        self._running = True
        self._marker_sequence = 0
        self._thread = threading.Thread(target=self._read, name="bus-observer", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=5.0)
        self._bus.shutdown()

    def __enter__(self) -> BusObserver:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _read(self) -> None:
        while self._running:
            try:
                message = self._bus.recv(0.1)
            except (can.CanError, OSError):
                return
            if message is None:
                continue
            frame = ObservedFrame(time.monotonic(), message)
            with self._condition:
                self.frames.append(frame)
                self._condition.notify_all()

    def count(self) -> int:
        with self._condition:
            return len(self.frames)

    def wait_for(self, predicate: Callable[[ObservedFrame], bool], start: int,
                 deadline: float, stop: Callable[[], bool] = lambda: False
                 ) -> int | None:
        """The index of the first frame from ``start`` on that satisfies ``predicate``;
        None when ``deadline`` (monotonic) passes or ``stop()`` becomes true first."""
        index = start
        with self._condition:
            while True:
                while index < len(self.frames):
                    index += 1
                    if predicate(self.frames[index - 1]):
                        return index - 1
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or stop():
                    return None
                self._condition.wait(min(remaining, 0.05))

    def sync(self, deadline: float) -> int:
        """Send a marker and wait for it; returns its index: every frame that reached the
        hub before the marker was sent has an index below it."""
        self._marker_sequence += 1
        payload = self._marker_sequence.to_bytes(4, "little")
        start = self.count()
        # a client of its own for the moment only: one left open would never be read, and
        # a full socket would block the hub's forwarding
        marker_bus = hub_bus(self._port)
        try:
            marker_bus.send(can.Message(arbitration_id=MARKER_ID, data=payload,
                                        is_extended_id=False))
        finally:
            marker_bus.shutdown()
        found = self.wait_for(lambda frame: frame.message.arbitration_id == MARKER_ID
                              and bytes(frame.message.data) == payload, start, deadline)
        if found is None:
            raise TimeoutError("the observer never saw its marker frame")
        return found

    def frame(self, index: int) -> ObservedFrame:
        with self._condition:
            return self.frames[index]

    def slice(self, start: int, stop: int) -> list[ObservedFrame]:
        with self._condition:
            return self.frames[start:stop]
