"""Shared helpers for the state-machine tests: a step harness and synthetic line geometry."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from firmware.config_schema import GateConfig, NavigationConfig, VehicleConfig
from firmware.nav_state import NavState
from firmware.navigation_inputs import LineObservation, NavigationInputs, NavigationOutput
from firmware.safety_gate import SafetyGate
from firmware.state_machine import NavigationStateMachine
from tools.scripted_rows import KinematicRobot, ScriptedRows, ScriptedRun

PERIOD = 0.01
VEHICLE = VehicleConfig()
# Forward: half body + margin = 1.5 m.
END_LIMIT = 0.5 * VEHICLE.body_length + NavigationConfig().end_of_row_margin


def proportional_steering(position: float, orientation: float) -> tuple[float, float]:
    """A simple pure stand-in for the fuzzy controller (steers back to the centre)."""
    correction = 0.3 * position + 0.8 * orientation
    return 0.5 - correction, 0.5 + correction


class RecordingSteering:
    """Returns fixed fractions and remembers the inputs it was given."""

    def __init__(self, left: float = 0.6, right: float = 0.4) -> None:
        self.left = left
        self.right = right
        self.calls: list[tuple[float, float]] = []

    def __call__(self, position: float, orientation: float) -> tuple[float, float]:
        self.calls.append((position, orientation))
        return self.left, self.right


def set_line(observation: LineObservation, first_x: float, last_x: float, intercept: float,
             heading: float = 0.0) -> None:
    """A row line seen from a robot turned by ``heading``: slope −tan(heading)."""
    slope = -math.tan(heading)
    observation.set_points(first_x, slope * first_x + intercept, last_x,
                           slope * last_x + intercept)


class Harness:
    """Drives one state machine step by step with hand-made inputs and an explicit clock."""

    def __init__(self, steering: Any = None, **navigation: Any) -> None:
        self.navigation = replace(NavigationConfig(), **navigation)
        self.steering = steering if steering is not None else RecordingSteering()
        self.machine = NavigationStateMachine(self.navigation, VEHICLE, self.steering)
        self.inputs = NavigationInputs()
        self.now = 0.0
        self.output: NavigationOutput = self.machine.output

    # inputs --------------------------------------------------------------------------
    def lines(self, first_x: float = -3.0, last_x: float = 3.0, heading: float = 0.0,
              left: float | None = 1.5, right: float | None = -1.5) -> None:
        """A new complete perception cycle with the given lines (None = not valid)."""
        if left is None:
            self.inputs.left.clear()
        else:
            set_line(self.inputs.left, first_x, last_x, left, heading)
        if right is None:
            self.inputs.right.clear()
        else:
            set_line(self.inputs.right, first_x, last_x, right, heading)
        self.inputs.perception_sequence += 1

    def nothing(self) -> None:
        self.lines(left=None, right=None)

    def wheels(self, left: float = 0.0, right: float | None = None) -> None:
        self.inputs.wheel_left_speed = left
        self.inputs.wheel_right_speed = left if right is None else right
        self.inputs.wheel_sequence += 1

    # time ----------------------------------------------------------------------------
    def step(self, seconds: float = PERIOD) -> NavigationOutput:
        self.now += seconds
        self.output = self.machine.step(self.inputs, self.now)
        return self.output

    def steps(self, count: int, *, wheel_status: bool = False) -> NavigationOutput:
        for _ in range(count):
            if wheel_status:
                self.inputs.wheel_sequence += 1
            self.step()
        return self.output

    def settle(self, seconds: float = 0.3) -> NavigationOutput:
        """Wheels reported stopped (new WHEEL_STATUS every step) for ``seconds``."""
        self.inputs.wheel_left_speed = self.inputs.wheel_right_speed = 0.0
        return self.steps(round(seconds / PERIOD), wheel_status=True)

    @property
    def state(self) -> NavState:
        return self.output.state

    # reaching states -----------------------------------------------------------------
    def to_forward(self) -> None:
        self.lines()
        self.step()
        self.settle()
        assert self.state == NavState.FORWARD

    def to_backward(self) -> None:
        self.lines(first_x=-3.0, last_x=-0.5)
        self.step()
        self.settle()
        assert self.state == NavState.BACKWARD

    def end_row_forward(self) -> None:
        for _ in range(self.navigation.end_of_row_cycles):
            self.lines(first_x=-4.0, last_x=-END_LIMIT - 0.1)
            self.step()
        assert self.state == NavState.LINEAR_STOP

    def end_row_backward(self) -> None:
        for _ in range(self.navigation.end_of_row_cycles):
            self.lines(first_x=END_LIMIT + 0.1, last_x=4.0)
            self.step()
        assert self.state == NavState.LINEAR_STOP

    def to_state(self, target: NavState) -> None:
        """Reach ``target`` along the left turn after a forward pass (or the right after
        a backward pass for the RIGHT_* states)."""
        right_turn = target in (NavState.RIGHT_TURN_BEGIN, NavState.RIGHT_TURN_MID,
                                NavState.RIGHT_TURN_MERGE)
        if target == NavState.INITIAL:
            return
        if target == NavState.BACKWARD or right_turn:
            self.to_backward()
        else:
            self.to_forward()
        if self.state == target:
            return
        if right_turn:
            self.end_row_backward()
        else:
            self.end_row_forward()
        if self.state == target:
            return
        self.settle()
        if self.state == target:
            return
        angle = self.navigation.turn_begin_angle + 0.05
        self.lines(first_x=-4.0, last_x=-1.0, heading=-angle if right_turn else angle)
        self.step()
        assert self.state == NavState.ANGULAR_STOP
        if self.state == target:
            return
        self.settle()
        if self.state == target:
            return
        # Turn Mid: the tracked line jumps from a large |b| to a small one.
        self.lines(first_x=-4.0, last_x=-1.0, left=0.8, right=-0.8)
        self.step()
        assert self.state == NavState.LINEAR_STOP, self.state
        self.settle()
        assert self.state == target, self.state


def scripted_run(pattern: str = "serpentine", corridors: int = 3, turn_side: str = "left",
                 start_y: float = 1.5, rows: int = 4, length: float = 8.7,
                 **navigation: Any) -> ScriptedRun:
    config = replace(NavigationConfig(), turn_pattern=pattern, corridors=corridors,
                     turn_side=turn_side, **navigation)
    machine = NavigationStateMachine(config, VEHICLE, proportional_steering)
    gate = SafetyGate(VEHICLE, GateConfig(), PERIOD)
    return ScriptedRun(
        ScriptedRows(rows=rows, length=length), KinematicRobot(y=start_y), machine.step,
        lambda output: gate.apply(output.left, output.right, output.motion, True, 1.0),
        period=PERIOD)


def corridor_of(y: float, spacing: float = 3.0) -> int:
    return math.floor(y / spacing)
