"""Whole runs on scripted straight-row geometry (tools/scripted_rows.py), plus allocation
and determinism of the hot path."""

from __future__ import annotations

import itertools
import struct
import tracemalloc
from dataclasses import replace
from pathlib import Path

import pytest
from navigation_test_support import (
    PERIOD,
    VEHICLE,
    corridor_of,
    proportional_steering,
    scripted_run,
)

from firmware.config_schema import FuzzyConfig, GateConfig, NavigationConfig
from firmware.nav_state import Motion, NavState
from firmware.navigation_inputs import NavigationInputs
from firmware.safety_gate import SafetyGate
from firmware.state_machine import NavigationStateMachine
from tools.scripted_rows import KinematicRobot, ScriptedRows, ScriptedRun


def pass_corridors(run: ScriptedRun) -> list[tuple[int, int]]:
    """(state, corridor) of each pass, taken in the middle of the pass."""
    passes: list[tuple[int, int]] = []
    current: list[float] = []
    state = -1
    for row in [*run.trace, None]:
        row_state = row.state if row is not None else -1
        if row_state != state:
            if state in (NavState.FORWARD, NavState.BACKWARD) and current:
                entry = (state, corridor_of(current[len(current) // 2]))
                if not passes or passes[-1] != entry:  # a resumed pass is the same pass
                    passes.append(entry)
            current = []
            state = row_state
        if row is not None:
            current.append(row.y)
    return passes


def ended(output: object) -> bool:
    return output.state == NavState.END or bool(output.fault)  # type: ignore[attr-defined]


def test_serpentine_visits_every_corridor_and_ends() -> None:
    run = scripted_run("serpentine", corridors=3)
    run.run(20_000, until=ended)
    last = run.trace[-1]
    assert last.state == NavState.END and last.fault == 0
    assert last.row_index == 3
    assert pass_corridors(run) == [(NavState.FORWARD, 0), (NavState.BACKWARD, 1),
                                   (NavState.FORWARD, 2)]
    states = {row.state for row in run.trace}
    assert {NavState.LEFT_TURN_BEGIN, NavState.LEFT_TURN_MID, NavState.LEFT_TURN_MERGE,
            NavState.RIGHT_TURN_BEGIN, NavState.RIGHT_TURN_MID,
            NavState.RIGHT_TURN_MERGE} <= states


def test_left_only_shuttles_between_the_first_two_corridors() -> None:
    run = scripted_run("left-only", corridors=4)
    run.run(30_000, until=ended)
    assert run.trace[-1].state == NavState.END
    assert [corridor for _, corridor in pass_corridors(run)] == [0, 1, 0, 1]
    assert {row.state for row in run.trace}.isdisjoint(
        {NavState.RIGHT_TURN_BEGIN, NavState.RIGHT_TURN_MID, NavState.RIGHT_TURN_MERGE})


def test_mirrored_right_turn_serpentine_goes_towards_minus_y() -> None:
    run = scripted_run("serpentine", corridors=3, turn_side="right", start_y=7.5)
    run.run(20_000, until=ended)
    assert run.trace[-1].state == NavState.END
    assert pass_corridors(run) == [(NavState.FORWARD, 2), (NavState.BACKWARD, 1),
                                   (NavState.FORWARD, 0)]
    first_turn = next(row.state for row in run.trace
                      if row.state not in (NavState.INITIAL, NavState.FORWARD,
                                           NavState.LINEAR_STOP))
    assert first_turn == NavState.RIGHT_TURN_BEGIN


def test_end_holds_zero() -> None:
    run = scripted_run("serpentine", corridors=1)
    run.run(20_000, until=ended)
    assert run.trace[-1].state == NavState.END
    run.run(300)
    tail = run.trace[-100:]
    assert all(row.state == NavState.END for row in tail)
    assert abs(run.robot.left_speed) < 1e-9 and abs(run.robot.right_speed) < 1e-9


def test_single_perception_dropouts_change_nothing() -> None:
    """With the default nothing_found_cycles, isolated empty cycles do not stop the robot."""
    reference = scripted_run("serpentine", corridors=3)
    reference.run(20_000, until=ended)
    run = scripted_run("serpentine", corridors=3)
    run.drop_perception = lambda cycle: cycle % 17 == 5
    run.run(20_000, until=ended)
    assert run.trace[-1].state == NavState.END
    assert NavState.INITIAL not in {row.state for row in run.trace[100:]}
    assert pass_corridors(run) == pass_corridors(reference)


def test_resume_through_long_dropouts_still_serpentine() -> None:
    """Dropouts long enough for nothing_found, also mid-turn: resume keeps the progression."""
    run = scripted_run("serpentine", corridors=3, nothing_found_cycles=2)
    run.drop_perception = lambda cycle: cycle % 97 in (40, 41, 42)
    run.run(40_000, until=ended)
    assert run.trace[-1].state == NavState.END, run.trace[-1]
    initial_after_start = [row for row in run.trace[100:] if row.state == NavState.INITIAL]
    assert initial_after_start  # nothing_found did happen
    assert [corridor for _, corridor in pass_corridors(run)] == [0, 1, 2]


def hot_loop_parts() -> tuple[NavigationStateMachine, SafetyGate, ScriptedRows, KinematicRobot,
                              NavigationInputs]:
    machine = NavigationStateMachine(NavigationConfig(corridors=0), VEHICLE,
                                     proportional_steering)
    gate = SafetyGate(VEHICLE, GateConfig(), PERIOD)
    return machine, gate, ScriptedRows(rows=6, length=4.0), KinematicRobot(), NavigationInputs()


def run_hot_loop(parts: tuple[NavigationStateMachine, SafetyGate, ScriptedRows, KinematicRobot,
                              NavigationInputs], start: int, steps: int) -> None:
    machine, gate, world, robot, inputs = parts
    for cycle in range(start, start + steps):
        robot.advance(PERIOD)
        if cycle % 3 == 0:
            world.observe(robot.x, robot.y, robot.heading, inputs.left, inputs.right)
            inputs.perception_sequence += 1
        inputs.wheel_left_speed = robot.left_speed
        inputs.wheel_right_speed = robot.right_speed
        inputs.wheel_sequence += 1
        output = machine.step(inputs, cycle * PERIOD)
        command = gate.apply(output.left, output.right, output.motion, True, 1.0)
        robot.left_command = command.left_mps
        robot.right_command = command.right_mps


def test_hot_path_retains_no_memory() -> None:
    parts = hot_loop_parts()
    run_hot_loop(parts, 0, 2_000)  # warm-up: every state visited once
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        run_hot_loop(parts, 2_000, 10_000)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    own = [tracemalloc.Filter(True, "*/firmware/*")]
    differences = after.filter_traces(own).compare_to(before.filter_traces(own), "filename")
    assert sum(difference.count_diff for difference in differences) <= 0, differences[:5]
    assert parts[0].output.transitions > 20  # the loop did go through many states


def trace_bytes(run: ScriptedRun) -> bytes:
    return b"".join(struct.pack("<dqdddqq", row.time, row.state, row.x, row.y, row.heading,
                                row.row_index, row.fault) for row in run.trace)


def test_two_runs_are_bit_identical() -> None:
    runs = []
    for _ in range(2):
        run = scripted_run("serpentine", corridors=3, nothing_found_cycles=2)
        run.drop_perception = lambda cycle: cycle % 97 in (40, 41, 42)
        run.run(20_000, until=ended)
        runs.append(trace_bytes(run))
    assert runs[0] == runs[1]


def test_rotation_and_linear_never_follow_each_other_directly() -> None:
    run = scripted_run("serpentine", corridors=3)
    run.run(20_000, until=ended)
    machine_states = [row.state for row in run.trace]
    motions = [Motion.LINEAR if state in (1, 2, 6, 9) else
               Motion.ROTATION if state in (5, 7, 8, 10) else Motion.STOP
               for state in machine_states]
    for previous, current in itertools.pairwise(motions):
        assert previous == current or Motion.STOP in (previous, current)


def test_serpentine_with_the_real_fuzzy_controller(tmp_path: Path) -> None:
    """The injected steering is the compiled fuzzy table in the runtime: same progression."""
    pytest.importorskip("skfuzzy")
    from firmware.fuzzy_controller import load_fuzzy_controller

    controller = load_fuzzy_controller(replace(FuzzyConfig(), cache_dir=str(tmp_path)))
    machine = NavigationStateMachine(NavigationConfig(corridors=3), VEHICLE, controller)
    gate = SafetyGate(VEHICLE, GateConfig(), PERIOD)
    run = ScriptedRun(ScriptedRows(), KinematicRobot(), machine.step,
                      lambda output: gate.apply(output.left, output.right, output.motion, True,
                                                1.0))
    run.run(20_000, until=ended)
    assert run.trace[-1].state == NavState.END and run.trace[-1].fault == 0
    assert pass_corridors(run) == [(NavState.FORWARD, 0), (NavState.BACKWARD, 1),
                                   (NavState.FORWARD, 2)]
    # Centred in each corridor (rows 3 m apart) within a few centimetres mid-pass.
    middle = [row.y for row in run.trace if row.state in (NavState.FORWARD, NavState.BACKWARD)
              and 3.0 < row.x < 6.0]
    assert all(abs(y - (1.5 + 3.0 * corridor_of(y))) < 0.1 for y in middle)
