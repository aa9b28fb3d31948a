"""The simulated robot: differential drive, wheel dynamics and the body footprint.

Each wheel follows its commanded rim speed with a first-order lag (``plant.wheel_lag_s``)
whose rate is capped by ``plant.max_acceleration``. The pose is integrated in fixed
sub-steps of ``plant.integration_step_s`` counted from time 0, so a run is the same for
the same sequence of ``command``/``advance`` calls whatever the caller's timing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firmware.config_schema import VehicleConfig
from tools.bench.field import Field
from tools.bench.scenario_schema import STREAM_PLANT, PlantConfig

CLEARANCE_SEARCH_M = 5.0  # stems farther than this from the body do not count for clearance
# body_gaps() keeps the stems whose gap was within 2·CANDIDATE_MOTION_M of the smallest (or
# of 0) and reuses them while the body has moved at most CANDIDATE_MOTION_M.
CANDIDATE_MOTION_M = 0.1
CANDIDATE_TOLERANCE_M = 1e-9  # far above the rounding of a gap (≈ 1e-15 m)
NOISE_BLOCK = 2048  # encoder noise values drawn at once (an even number: pairs)


@dataclass(slots=True)
class RobotState:
    x: float  # field frame, m
    y: float
    heading: float  # rad, wrapped to [−π, π]
    left_speed: float  # actual wheel rim speeds, m/s
    right_speed: float
    time: float  # simulated time of this state, s
    distance: float  # path length of the body centre so far, m


class RobotModel:
    def __init__(self, vehicle: VehicleConfig, plant: PlantConfig, seed: int) -> None:
        self.vehicle = vehicle
        self.plant = plant
        self.state = RobotState(plant.start_x, plant.start_y,
                                math.remainder(plant.start_heading, math.tau),
                                0.0, 0.0, 0.0, 0.0)
        self._rng = np.random.default_rng([seed, STREAM_PLANT])
        self._step = plant.integration_step_s
        self._steps_done = 0
        lag = plant.wheel_lag_s
        self._lag_gain = 1.0 if lag <= 0.0 else -math.expm1(-self._step / lag)
        self._max_delta = plant.max_acceleration * self._step
        self._command_left = 0.0
        self._command_right = 0.0
        self._half_length = 0.5 * vehicle.body_length
        self._half_width = 0.5 * vehicle.body_width
        self._half_diagonal = math.hypot(self._half_length, self._half_width)
        # contacts() and clearance() of one state share one computation.
        self._footprint_key: tuple[int, float, float, float] | None = None
        self._footprint: tuple[np.ndarray, np.ndarray] = (np.empty(0, np.intp), np.empty(0))
        # body_gaps(): the candidate stems (index, x, y), the pose they were chosen at, the field.
        self._candidates: list[tuple[int, float, float]] = []
        self._candidate_pose = (math.nan, math.nan, math.nan)
        self._candidate_field: Field | None = None
        self._candidate_smallest = math.inf  # the smallest gap at that pose
        self._motion_arm = self._half_diagonal  # a body point's motion per radian of turn
        # Encoder noise drawn in blocks: the same stream as pairs drawn one at a time.
        self._noise: list[float] = []
        self._noise_next = 0

    def command(self, left: float, right: float) -> None:
        """Set the commanded wheel rim speeds (m/s); they hold until the next command."""
        self._command_left = left
        self._command_right = right

    def advance(self, now: float) -> None:
        """Integrate up to simulated time ``now`` (whole sub-steps; a remainder waits)."""
        target = math.floor(now / self._step + 1e-6)
        count = target - self._steps_done
        if count <= 0:
            return
        state = self.state
        step = self._step
        gain = self._lag_gain
        limit = self._max_delta
        track = self.vehicle.track_width
        left, right = state.left_speed, state.right_speed
        command_left, command_right = self._command_left, self._command_right
        x, y, heading, distance = state.x, state.y, state.heading, state.distance
        for _ in range(count):
            change = (command_left - left) * gain
            left += limit if change > limit else (-limit if change < -limit else change)
            change = (command_right - right) * gain
            right += limit if change > limit else (-limit if change < -limit else change)
            speed = 0.5 * (left + right)
            turn = (right - left) / track
            middle = heading + 0.5 * turn * step  # midpoint rule: second order in the step
            x += speed * math.cos(middle) * step
            y += speed * math.sin(middle) * step
            heading += turn * step
            distance += abs(speed) * step
        state.x, state.y, state.distance = x, y, distance
        state.heading = math.remainder(heading, math.tau)
        state.left_speed, state.right_speed = left, right
        self._steps_done = target
        state.time = target * step

    def measured_speeds(self) -> tuple[float, float]:
        """Wheel speeds as the encoders report them (seeded Gaussian noise)."""
        sigma = self.plant.speed_noise
        state = self.state
        if sigma <= 0.0:
            return state.left_speed, state.right_speed
        index = self._noise_next
        if index >= len(self._noise):
            self._noise = self._rng.standard_normal(NOISE_BLOCK).tolist()
            index = 0
        self._noise_next = index + 2
        noise = self._noise
        return state.left_speed + noise[index] * sigma, state.right_speed + noise[index + 1] * sigma

    def corners(self) -> np.ndarray:
        """The body rectangle's corners in the field frame, (4, 2), anticlockwise."""
        state = self.state
        cos_h, sin_h = math.cos(state.heading), math.sin(state.heading)
        local = np.array([[self._half_length, self._half_width],
                          [-self._half_length, self._half_width],
                          [-self._half_length, -self._half_width],
                          [self._half_length, -self._half_width]])
        rotation = np.array([[cos_h, -sin_h], [sin_h, cos_h]])
        return local @ rotation.T + np.array([state.x, state.y])

    def to_robot_frame(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Field-frame points in the robot frame (SPEC §1: x forward, y left)."""
        state = self.state
        cos_h, sin_h = math.cos(state.heading), math.sin(state.heading)
        dx = x - state.x
        dy = y - state.y
        return cos_h * dx + sin_h * dy, -sin_h * dx + cos_h * dy

    def _stem_gaps(self, field: Field) -> tuple[np.ndarray, np.ndarray]:
        """Stems within reach and their surface distance to the body (≤ 0: touching)."""
        state = self.state
        key = (id(field), state.x, state.y, state.heading)  # the pose, even if set by hand
        if key == self._footprint_key:
            return self._footprint
        nearby = field.near(state.x, state.y, self._half_diagonal + CLEARANCE_SEARCH_M)
        along, across = self.to_robot_frame(field.stem_x[nearby], field.stem_y[nearby])
        outside_x = np.maximum(np.abs(along) - self._half_length, 0.0)
        outside_y = np.maximum(np.abs(across) - self._half_width, 0.0)
        self._footprint = nearby, np.hypot(outside_x, outside_y) - field.stem_radius
        self._footprint_key = key
        return self._footprint

    def body_gaps(self, field: Field, ceiling: float = math.inf) -> tuple[list[int], float]:
        """(``contacts``, ``clearance``) as lists and float, the same values, cheaper.

        With ``ceiling``, a pose where provably no stem touches and the clearance is above
        ``ceiling`` returns ``([], math.inf)`` at once (the caller keeps a running minimum).

        Exact by a bound: a rigid move of the body by at most δ per body point changes a
        stem's gap by at most δ. At a refresh all gaps are computed (``_stem_gaps``) and
        the stems within 2·Δ (Δ = ``CANDIDATE_MOTION_M``) of max(smallest gap, 0) kept; while
        the body has moved less than Δ, every other stem has a gap above max(smallest, 0) + Δ,
        so it is neither touching nor the nearest, and only the candidates are computed, with
        the same float operations as ``_stem_gaps`` (a per-element result, whatever the set).
        """
        state = self.state
        x, y, heading = state.x, state.y, state.heading
        start_x, start_y, start_heading = self._candidate_pose
        moved = (math.hypot(x - start_x, y - start_y)
                 + self._motion_arm * abs(math.remainder(heading - start_heading, math.tau)))
        if field is not self._candidate_field:
            return self._refresh_candidates(field)
        # Every gap is ≥ the smallest at the refresh − the motion, however far it moved
        # (a stem beyond the search radius then had a gap above it, see _refresh_candidates).
        if self._candidate_smallest - moved > max(ceiling, 0.0) + CANDIDATE_TOLERANCE_M:
            return [], math.inf
        if not moved < CANDIDATE_MOTION_M:
            return self._refresh_candidates(field)
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        minus_sin = -sin_h
        half_length, half_width = self._half_length, self._half_width
        radius = field.stem_radius
        touching: list[int] = []
        smallest = math.inf
        corners: list[tuple[int, float, float]] = []
        for index, stem_x, stem_y in self._candidates:
            dx = stem_x - x
            dy = stem_y - y
            outside_x = abs(cos_h * dx + sin_h * dy) - half_length
            outside_y = abs(minus_sin * dx + cos_h * dy) - half_width
            if outside_x > 0.0 and outside_y > 0.0:
                corners.append((index, outside_x, outside_y))  # needs numpy's hypot
                continue
            # hypot(a, 0) is a exactly.
            gap = (outside_x if outside_x > 0.0 else
                   (outside_y if outside_y > 0.0 else 0.0)) - radius
            if gap <= 0.0:
                touching.append(index)
            if gap < smallest:
                smallest = gap
        for index, outside_x, outside_y in corners:
            # hypot ≥ the larger leg: only a corner stem that may matter gets computed.
            if max(outside_x, outside_y) - radius > max(smallest, 0.0):
                continue
            gap = float(np.hypot(outside_x, outside_y)) - radius
            if gap <= 0.0:
                touching.append(index)
            if gap < smallest:
                smallest = gap
        return touching, smallest

    def _refresh_candidates(self, field: Field) -> tuple[list[int], float]:
        state = self.state
        nearby, gaps = self._stem_gaps(field)
        self._candidate_field = None
        if not gaps.size:
            return [], math.inf
        smallest = float(gaps.min())
        floor = max(smallest, 0.0)
        contacts = nearby[gaps <= 0.0].tolist()
        # Candidates must stay inside the search radius of every pose they serve; then a
        # stem beyond it has a gap above CLEARANCE_SEARCH_M − radius > smallest + 3Δ.
        if floor + 3.0 * CANDIDATE_MOTION_M + field.stem_radius + 1e-6 < CLEARANCE_SEARCH_M:
            chosen = np.flatnonzero(gaps <= floor + 2.0 * CANDIDATE_MOTION_M
                                    + CANDIDATE_TOLERANCE_M)
            indices = nearby[chosen]
            self._candidates = list(zip(indices.tolist(), field.stem_x[indices].tolist(),
                                        field.stem_y[indices].tolist(), strict=True))
            self._candidate_pose = (state.x, state.y, state.heading)
            self._candidate_smallest = smallest
            self._candidate_field = field
        return contacts, smallest

    def contacts(self, field: Field) -> set[int]:
        """Indices of the stems the body touches now (stem radius counted)."""
        nearby, gaps = self._stem_gaps(field)
        return {int(index) for index in nearby[gaps <= 0.0]}

    def clearance(self, field: Field) -> float:
        """Smallest distance from the body rectangle to a stem surface, m.

        Negative when a stem overlaps the body; ``math.inf`` when no stem lies within
        ``CLEARANCE_SEARCH_M`` of the body.
        """
        _, gaps = self._stem_gaps(field)
        return float(gaps.min()) if gaps.size else math.inf
