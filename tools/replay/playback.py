"""Real-time playback of a log onto a bus, like can-utils' canplayer.

Only the controller's inputs are played (the live controller produces its own outputs);
the recorded timestamps are honoured relative to the first frame.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import can

from firmware.runtime import Runtime
from tools.replay.replay_engine import OUTPUT_IDS


def play(frames: Iterable[can.Message], bus: can.BusABC, include_outputs: bool = False,
         speed: float = 1.0) -> int:
    """Send each frame at its recorded time (scaled by ``speed``); returns frames sent."""
    inputs = frozenset(Runtime.receive_ids())
    start_wall = time.perf_counter()
    start_log: float | None = None
    sent = 0
    for message in frames:
        if message.is_error_frame:
            continue
        if message.arbitration_id not in inputs and not (
                include_outputs and message.arbitration_id in OUTPUT_IDS):
            continue
        if start_log is None:
            start_log = message.timestamp
        delay = (message.timestamp - start_log) / speed - (time.perf_counter() - start_wall)
        if delay > 0:
            time.sleep(delay)
        try:
            bus.send(message)
        except can.CanError:
            continue
        sent += 1
    return sent
