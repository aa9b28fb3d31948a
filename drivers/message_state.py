"""Per-message receive state (like opendbc's parser): counters, rejects by reason, age."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum


class RejectReason(IntEnum):
    """Why a received frame (or an assembled cycle) was refused."""

    WRONG_FRAME_TYPE = 0  # extended, remote, FD or error frame on one of our IDs
    BAD_DLC = 1
    BAD_CRC = 2
    REPEATED_COUNTER = 3
    OUT_OF_RANGE = 4
    INCOMPLETE_CYCLE = 5  # an accepted frame whose perception cycle never completed


REJECT_REASON_COUNT = len(RejectReason)
COUNTER_MODULO = 16
_INCOMPLETE_CYCLE = RejectReason.INCOMPLETE_CYCLE


def _zero_rejects() -> list[int]:
    return [0] * REJECT_REASON_COUNT


@dataclass(slots=True)
class MessageState:
    """Receive statistics of one message ID; mutated in place, never reallocated."""

    frame_id: int
    name: str
    last_counter: int = -1  # -1: nothing accepted yet
    accepted: int = 0
    counter_jumps: int = 0  # accepted frames whose counter was not last + 1 (lost frames)
    rejects: list[int] = field(default_factory=_zero_rejects)
    last_receive_time: float = -math.inf
    last_reject: RejectReason | None = None
    # Rejects for the frame's own content: every reason but INCOMPLETE_CYCLE (the valid
    # frames of a perception cycle that never completed). The runtime's bad-frame count
    # reads it every cycle, without summing the lists.
    refused: int = 0

    def age(self, now: float) -> float:
        """Seconds since the last accepted frame (inf before any)."""
        return now - self.last_receive_time

    @property
    def reject_total(self) -> int:
        return sum(self.rejects)

    def reject(self, reason: RejectReason) -> RejectReason:
        self.rejects[reason] += 1
        if reason != _INCOMPLETE_CYCLE:
            self.refused += 1
        self.last_reject = reason
        return reason

    def accept_counter(self, counter: int, receive_time: float) -> bool:
        """Record an accepted counter; False (and counted) when it repeats the last one."""
        last = self.last_counter
        if counter == last:
            self.reject(RejectReason.REPEATED_COUNTER)
            return False
        if last >= 0 and counter != (last + 1) % COUNTER_MODULO:
            self.counter_jumps += 1
        self.last_counter = counter
        self.accepted += 1
        self.last_receive_time = receive_time
        return True

    def rejects_by_name(self) -> dict[str, int]:
        return {reason.name: self.rejects[reason] for reason in RejectReason}
