"""What a bench run measures, from the simulated robot's true pose and the CAN status.

Corridor j lies between rows j and j + 1 (y from j·spacing to (j + 1)·spacing) over
x ∈ [0, length]. A pass is a traversal of one corridor from one end to the other with the
body centre inside the corridor's band; ``corridors_completed`` counts passes and
``corridors_visited`` the distinct corridors they covered. Cross-track error is measured
inside the rows from 2 m after each row entry, against the corridor's centre line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from firmware.fault_monitor import Fault
from firmware.nav_state import PASS_STATES, TURN_MERGE_STATES, NavState
from tools.bench.field import Field
from tools.bench.robot_model import RobotModel
from tools.bench.scenario_schema import ScenarioConfig

CROSS_TRACK_SETTLE_M = 2.0


@dataclass(slots=True)
class BenchMetrics:
    corridors_expected: int
    corridors_completed: int = 0
    corridors_visited: list[int] = field(default_factory=list)
    turns_completed: int = 0
    plant_contacts: int = 0
    min_clearance_m: float = math.inf
    cross_track_rms_m: float = 0.0
    cross_track_max_m: float = 0.0
    entry_heading_error_deg_max: float = 0.0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    faults: list[str] = field(default_factory=list)
    final_state: str = "INITIAL"
    final_supervisor: str = "DISARMED"
    perception_cycles: int = 0
    perception_dropped: int = 0
    frames_rejected: int = 0

    def as_dict(self) -> dict[str, object]:
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


class MetricsRecorder:
    def __init__(self, scenario: ScenarioConfig, field_model: Field, expected: int) -> None:
        self.field = field_model
        self.spacing = scenario.field.spacing
        self.length = scenario.field.length
        self.corridor_count = scenario.field.rows - 1
        self.metrics = BenchMetrics(corridors_expected=expected)
        self._contacts: set[int] = set()
        self._squares = 0.0
        self._samples = 0
        self._inside = False
        self._entry_corridor = -1
        self._entry_side = 0  # −1 entered at x = 0, +1 at x = length
        self._entry_distance = 0.0
        self._visited: set[int] = set()
        self._faults = 0
        self._last_state = NavState.INITIAL
        self._last_moving = NavState.INITIAL

    def _corridor(self, y: float) -> int:
        index = math.floor(y / self.spacing)
        return index if 0 <= index < self.corridor_count else -1

    def update(self, robot: RobotModel, nav_state: int, faults: int) -> None:
        state = robot.state
        # = contacts(), clearance(); a pose that cannot lower the minimum is skipped.
        touching, clearance = robot.body_gaps(self.field, self.metrics.min_clearance_m)
        if touching:
            self._contacts.update(touching)
        if clearance < self.metrics.min_clearance_m:
            self.metrics.min_clearance_m = clearance
        self._faults |= faults
        self._track_state(nav_state)

        corridor = self._corridor(state.y)
        inside = 0.0 <= state.x <= self.length and corridor >= 0
        if inside and not self._inside:
            self._enter(corridor, state.x, state.heading, state.distance)
        elif not inside and self._inside:
            self._leave(corridor, state.x)
        self._inside = inside
        settled = state.distance - self._entry_distance >= CROSS_TRACK_SETTLE_M
        if inside and corridor == self._entry_corridor and settled:
            error = state.y - (corridor + 0.5) * self.spacing
            self._squares += error * error
            self._samples += 1
            self.metrics.cross_track_max_m = max(self.metrics.cross_track_max_m, abs(error))

    def _enter(self, corridor: int, x: float, heading: float, distance: float) -> None:
        self._entry_corridor = corridor
        self._entry_side = -1 if x < 0.5 * self.length else 1
        self._entry_distance = distance
        error = abs(math.degrees(math.remainder(heading, math.pi)))
        self.metrics.entry_heading_error_deg_max = max(
            self.metrics.entry_heading_error_deg_max, error)

    def _leave(self, corridor: int, x: float) -> None:
        exit_side = -1 if x < 0.0 else 1
        if corridor == self._entry_corridor and exit_side == -self._entry_side:
            self.metrics.corridors_completed += 1
            self._visited.add(corridor)
        self._entry_corridor = -1

    def _track_state(self, nav_state: int) -> None:
        try:
            state = NavState(nav_state)
        except ValueError:
            return
        if state is self._last_state:
            return
        # A turn is complete when a pass starts after Turn Merge (its angular stop between).
        if state in PASS_STATES and self._last_moving in TURN_MERGE_STATES:
            self.metrics.turns_completed += 1
        if state not in (NavState.LINEAR_STOP, NavState.ANGULAR_STOP):
            self._last_moving = state
        self._last_state = state

    def finish(self, sim_time: float, wall_time: float, final_state: int, supervisor: str
               ) -> BenchMetrics:
        metrics = self.metrics
        metrics.plant_contacts = len(self._contacts)
        metrics.cross_track_rms_m = math.sqrt(self._squares / self._samples) if self._samples else 0.0
        metrics.corridors_visited = sorted(self._visited)
        metrics.sim_time_s = round(sim_time, 6)
        metrics.wall_time_s = round(wall_time, 3)
        metrics.faults = [fault.name or "?" for fault in Fault if fault and self._faults & fault]
        metrics.final_state = NavState(final_state).name
        metrics.final_supervisor = supervisor
        if math.isinf(metrics.min_clearance_m):
            metrics.min_clearance_m = -1.0
        return metrics
