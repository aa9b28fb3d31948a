"""A tiny deterministic kinematic world for state-machine tests: straight rows, ideal lines.

Not the bench (no noise, no plants, no CAN): rows are straight segments ``y = k·spacing``,
``0 ≤ x ≤ length``; the "line finder" returns, for a robot pose, the nearest row with a
positive robot-frame intercept as the left line and the nearest with a negative one as the
right line, clipped to the sensor range. The plant follows the commanded wheel speeds with
an acceleration limit. Used by tests to drive whole passes and turns.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from firmware.navigation_inputs import LineObservation, NavigationInputs, NavigationOutput
from firmware.safety_gate import GateOutput


@dataclass(slots=True)
class ScriptedRows:
    rows: int = 4
    spacing: float = 3.0
    length: float = 8.7
    sensor_range: float = 4.0

    def observe(self, x: float, y: float, heading: float, left: LineObservation,
                right: LineObservation) -> None:
        """Fill ``left``/``right`` with the lines seen from pose (x, y, heading)."""
        left.clear()
        right.clear()
        cosine = math.cos(heading)
        sine = math.sin(heading)
        best_left = math.inf
        best_right = math.inf
        for index in range(self.rows):
            row_y = index * self.spacing
            offset_y = row_y - y
            if abs(offset_y) >= self.sensor_range:
                continue
            reach = math.sqrt(self.sensor_range ** 2 - offset_y ** 2)
            start = max(0.0, x - reach)
            end = min(self.length, x + reach)
            if end <= start:
                continue
            # Row ends in the robot frame.
            x1 = cosine * (start - x) + sine * offset_y
            y1 = -sine * (start - x) + cosine * offset_y
            x2 = cosine * (end - x) + sine * offset_y
            y2 = -sine * (end - x) + cosine * offset_y
            intercept = offset_y / cosine if abs(cosine) > 1e-9 else math.copysign(1e9, offset_y)
            if intercept > 0.0 and intercept < best_left:
                if left.set_points(x1, y1, x2, y2):
                    best_left = intercept
            elif intercept < 0.0 and -intercept < best_right and right.set_points(x1, y1, x2, y2):
                best_right = -intercept


@dataclass(slots=True)
class KinematicRobot:
    x: float = 1.0
    y: float = 1.5
    heading: float = 0.0
    track_width: float = 1.2
    acceleration: float = 2.0  # m/s², rim speed change per second
    left_speed: float = 0.0  # actual (= measured) rim speeds
    right_speed: float = 0.0
    left_command: float = 0.0
    right_command: float = 0.0

    def advance(self, period: float) -> None:
        limit = self.acceleration * period
        self.left_speed += max(-limit, min(limit, self.left_command - self.left_speed))
        self.right_speed += max(-limit, min(limit, self.right_command - self.right_speed))
        speed = 0.5 * (self.left_speed + self.right_speed)
        turn_rate = (self.right_speed - self.left_speed) / self.track_width
        self.heading += turn_rate * period
        self.x += speed * math.cos(self.heading) * period
        self.y += speed * math.sin(self.heading) * period


@dataclass(slots=True)
class TraceRow:
    time: float
    state: int
    x: float
    y: float
    heading: float
    row_index: int
    fault: int


@dataclass(slots=True)
class ScriptedRun:
    """Closed loop: world → inputs → state machine → gate → robot, at a fixed period."""

    world: ScriptedRows
    robot: KinematicRobot
    step: Callable[[NavigationInputs, float], NavigationOutput]
    gate: Callable[[NavigationOutput], GateOutput]
    period: float = 0.01
    perception_every: int = 3  # control steps per perception cycle (≈ 33 Hz)
    wheel_every: int = 1
    drop_perception: Callable[[int], bool] = lambda cycle: False
    inputs: NavigationInputs = field(default_factory=NavigationInputs)
    trace: list[TraceRow] = field(default_factory=list)
    cycle: int = 0

    def run(self, steps: int, until: Callable[[NavigationOutput], bool] | None = None) -> None:
        robot = self.robot
        inputs = self.inputs
        for _ in range(steps):
            now = self.cycle * self.period
            if self.cycle > 0:
                robot.advance(self.period)
            if self.cycle % self.perception_every == 0:
                number = self.cycle // self.perception_every
                if self.drop_perception(number):
                    inputs.left.clear()
                    inputs.right.clear()
                else:
                    self.world.observe(robot.x, robot.y, robot.heading, inputs.left,
                                       inputs.right)
                inputs.perception_sequence += 1
            if self.cycle % self.wheel_every == 0:
                inputs.wheel_left_speed = robot.left_speed
                inputs.wheel_right_speed = robot.right_speed
                inputs.wheel_sequence += 1
            output = self.step(inputs, now)
            command = self.gate(output)
            robot.left_command = command.left_mps
            robot.right_command = command.right_mps
            self.trace.append(TraceRow(now, int(output.state), robot.x, robot.y, robot.heading,
                                       output.row_index, int(output.fault)))
            self.cycle += 1
            if until is not None and until(output):
                return
