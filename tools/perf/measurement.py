"""One figure of the performance suite: its runs, its goal and how to reproduce it.

Every figure module of ``tools/perf`` exposes ``measure(runs: int, quick: bool) ->
list[Measurement]``: ``runs`` independent repetitions (at least 5 in a full run), each one
measuring the figure and its anchor side by side, in the same process and moments apart,
because the machines are shared and noisy. ``quick`` only proves the code runs (CI): tiny
sizes, no time is asserted.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from typing import Literal

Direction = Literal["at_least", "at_most", "equal", "report"]


@dataclass(slots=True, frozen=True)
class Goal:
    direction: Direction
    value: float = 0.0

    def holds(self, measured: float) -> bool | None:
        """Whether ``measured`` (the median of the runs) meets the goal; None: report only."""
        if self.direction == "at_least":
            return measured >= self.value
        if self.direction == "at_most":
            return measured <= self.value
        if self.direction == "equal":
            return measured == self.value
        return None

    def text(self) -> str:
        symbols = {"at_least": "≥ ", "at_most": "≤ ", "equal": "= "}
        if self.direction == "report":
            return "report"
        return f"{symbols[self.direction]}{self.value:g}"


@dataclass(slots=True, frozen=True)
class Measurement:
    """One figure (its ``--json`` name) over ``len(values)`` runs."""

    name: str
    values: tuple[float, ...]
    unit: str  # "×", "µs", "MB", "blocks", "ratio", "output units"
    goal: Goal
    anchor: str  # what it is compared with, side by side
    command: str  # the command that reproduces it
    details: dict[str, float | str] = field(default_factory=dict)  # anchor times etc.

    @property
    def minimum(self) -> float:
        return min(self.values)

    @property
    def median(self) -> float:
        return statistics.median(self.values)

    @property
    def maximum(self) -> float:
        return max(self.values)

    def holds(self) -> bool | None:
        return self.goal.holds(self.median)
