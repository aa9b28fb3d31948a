"""Preallocated records exchanged between the runtime and the navigation state machine.

The runtime owns one ``NavigationInputs`` and fills it in place every control cycle; the
state machine owns one ``NavigationOutput`` and overwrites it on every step. Nothing here
allocates per cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from firmware.nav_state import Motion, NavigationFault, NavState


class LineRecord(Protocol):
    """Any line record with these fields (drivers.perception_board.LineModel among them)."""

    valid: bool
    first_x: float
    first_y: float
    last_x: float
    last_y: float
    slope: float
    intercept: float


# SPEC §1: a line whose LastX − FirstX is below this is degenerate and not valid.
MIN_LINE_EXTENT_X = 0.1


@dataclass(slots=True)
class LineObservation:
    """One row line in the robot frame: first point = smaller x, last point = larger x."""

    valid: bool = False
    first_x: float = 0.0
    first_y: float = 0.0
    last_x: float = 0.0
    last_y: float = 0.0
    slope: float = 0.0
    intercept: float = 0.0

    def set_points(self, first_x: float, first_y: float, last_x: float, last_y: float) -> bool:
        """Store a segment (ends in any order), derive slope/intercept; False if degenerate."""
        if last_x < first_x:
            first_x, first_y, last_x, last_y = last_x, last_y, first_x, first_y
        self.first_x = first_x
        self.first_y = first_y
        self.last_x = last_x
        self.last_y = last_y
        extent = last_x - first_x
        if not extent >= MIN_LINE_EXTENT_X:  # also refuses NaN
            self.valid = False
            self.slope = 0.0
            self.intercept = 0.0
            return False
        self.slope = (last_y - first_y) / extent
        self.intercept = first_y - self.slope * first_x
        self.valid = True
        return True

    def copy_from(self, source: LineRecord) -> None:
        """Take every field of another line record (the drivers' snapshot, a scratch copy)."""
        self.valid = source.valid
        self.first_x = source.first_x
        self.first_y = source.first_y
        self.last_x = source.last_x
        self.last_y = source.last_y
        self.slope = source.slope
        self.intercept = source.intercept

    def clear(self) -> None:
        self.valid = False
        self.first_x = self.first_y = self.last_x = self.last_y = 0.0
        self.slope = self.intercept = 0.0


@dataclass(slots=True)
class NavigationInputs:
    """What the state machine sees in one control cycle (filled in place by the runtime)."""

    left: LineObservation = field(default_factory=LineObservation)
    right: LineObservation = field(default_factory=LineObservation)
    # +1 on each new complete perception cycle; line guards run only when it changes.
    perception_sequence: int = 0
    wheel_left_speed: float = 0.0  # measured rim speed, m/s
    wheel_right_speed: float = 0.0
    # +1 on each new WHEEL_STATUS; stop detection counts only statuses after a state entry.
    wheel_sequence: int = 0
    # Non-zero: corridors to drive (RowCount of the last START); overrides the configuration.
    row_count_override: int = 0


@dataclass(slots=True)
class NavigationOutput:
    """The state machine's decision for one control cycle (one preallocated instance)."""

    state: NavState = NavState.INITIAL
    left: float = 0.0  # wheel fractions in [−1, 1] of vehicle.max_wheel_speed
    right: float = 0.0
    motion: Motion = Motion.STOP
    sense: int = 1  # +1 forward, −1 backward: direction of the current or last pass
    row_index: int = 0  # corridors completed (end-of-row guards fired)
    fault: NavigationFault = NavigationFault.NONE
    transitions: int = 0  # state changes since the last start
