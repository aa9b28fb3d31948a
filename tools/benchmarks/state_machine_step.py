"""Cost of one control cycle of the control core: state machine step + safety gate.

Closed loop on the scripted straight-row world (tools/scripted_rows.py) with a simple
proportional steering function in place of the fuzzy table, so the figure is the state
machine and the gate alone. Run: ``python -m tools.benchmarks.state_machine_step``.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time

from firmware.config_schema import GateConfig, NavigationConfig, VehicleConfig
from firmware.navigation_inputs import NavigationInputs
from firmware.safety_gate import SafetyGate
from firmware.state_machine import NavigationStateMachine
from tools.scripted_rows import KinematicRobot, ScriptedRows

PERIOD = 0.01


def steering(position: float, orientation: float) -> tuple[float, float]:
    correction = 0.3 * position + 0.8 * orientation
    return 0.5 - correction, 0.5 + correction


def measure(steps: int) -> list[int]:
    vehicle = VehicleConfig()
    machine = NavigationStateMachine(NavigationConfig(), vehicle, steering)
    gate = SafetyGate(vehicle, GateConfig(), PERIOD)
    world = ScriptedRows(rows=80, length=4.0)  # enough rows to keep turning
    robot = KinematicRobot()
    inputs = NavigationInputs()
    durations: list[int] = [0] * steps
    clock = time.perf_counter_ns
    gc.disable()
    try:
        for cycle in range(steps):
            robot.advance(PERIOD)
            if cycle % 3 == 0:
                world.observe(robot.x, robot.y, robot.heading, inputs.left, inputs.right)
                inputs.perception_sequence += 1
            inputs.wheel_left_speed = robot.left_speed
            inputs.wheel_right_speed = robot.right_speed
            inputs.wheel_sequence += 1
            started = clock()
            output = machine.step(inputs, cycle * PERIOD)
            command = gate.apply(output.left, output.right, output.motion, True, 1.0)
            durations[cycle] = clock() - started
            robot.left_command = command.left_mps
            robot.right_command = command.right_mps
    finally:
        gc.enable()
    print(f"state transitions: {machine.output.transitions}, corridors: "
          f"{machine.output.row_index}")
    return durations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=100_000)
    arguments = parser.parse_args()
    durations = sorted(measure(arguments.steps))
    count = len(durations)
    print(f"steps: {count}")
    print(f"median: {statistics.median(durations) / 1000:.1f} µs, "
          f"p99: {durations[int(count * 0.99)] / 1000:.1f} µs, "
          f"max: {durations[-1] / 1000:.1f} µs per step (state machine + gate)")


if __name__ == "__main__":
    main()
