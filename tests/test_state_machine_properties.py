"""Property tests: random line and wheel sequences, invariants of the state machine."""

from __future__ import annotations

import math
import random
from dataclasses import replace

from hypothesis import given, settings
from hypothesis import strategies as st
from navigation_test_support import PERIOD, VEHICLE, proportional_steering, set_line

from firmware.config_schema import GateConfig, NavigationConfig
from firmware.nav_state import Motion, NavState
from firmware.navigation_inputs import LineObservation, NavigationInputs
from firmware.safety_gate import SafetyGate
from firmware.state_machine import NavigationStateMachine

STEPS = 1_500


def random_line(generator: random.Random, observation: LineObservation, sign: float,
                heading: float) -> None:
    if generator.random() < 0.15:
        observation.clear()
        return
    first_x = generator.uniform(-5.0, 4.0)
    last_x = first_x + generator.uniform(0.0, 6.0)  # sometimes degenerate (< 0.1 m)
    set_line(observation, first_x, last_x, sign * generator.uniform(0.1, 4.0), heading)


def drive(seed: int, navigation: NavigationConfig) -> list[tuple[float, ...]]:
    generator = random.Random(seed)
    machine = NavigationStateMachine(navigation, VEHICLE, proportional_steering)
    gate = SafetyGate(VEHICLE, GateConfig(), PERIOD)
    inputs = NavigationInputs()
    records: list[tuple[float, ...]] = []
    heading = 0.0
    for cycle in range(STEPS):
        now = cycle * PERIOD
        if generator.random() < 0.4:
            if generator.random() < 0.1:
                inputs.left.clear()
                inputs.right.clear()
            else:
                heading = max(-1.3, min(1.3, heading + generator.gauss(0.0, 0.2)))
                random_line(generator, inputs.left, 1.0, heading)
                random_line(generator, inputs.right, -1.0, heading)
            inputs.perception_sequence += 1
        if generator.random() < 0.7:
            if generator.random() < 0.6:
                inputs.wheel_left_speed = generator.uniform(-0.03, 0.03)
                inputs.wheel_right_speed = generator.uniform(-0.03, 0.03)
            else:
                inputs.wheel_left_speed = generator.uniform(-1.0, 1.0)
                inputs.wheel_right_speed = generator.uniform(-1.0, 1.0)
            inputs.wheel_sequence += 1
        output = machine.step(inputs, now)
        command = gate.apply(output.left, output.right, output.motion, True, 1.0)
        records.append((now, float(output.state), float(output.motion), output.left,
                        output.right, inputs.wheel_left_speed, inputs.wheel_right_speed,
                        float(inputs.wheel_sequence), command.left_mps, command.right_mps))
    return records


configurations = st.builds(
    lambda cycles, rows, dwell, reentry, pattern: replace(
        NavigationConfig(), nothing_found_cycles=cycles, end_of_row_cycles=rows,
        stop_dwell_s=dwell, reentry=reentry, turn_pattern=pattern, stop_timeout_s=60.0),
    st.integers(1, 4), st.integers(1, 3), st.sampled_from([0.0, 0.05, 0.2]),
    st.sampled_from(["resume", "document"]), st.sampled_from(["serpentine", "left-only"]))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), configurations)
def test_invariants_on_random_sequences(seed: int, navigation: NavigationConfig) -> None:
    records = drive(seed, navigation)
    threshold = navigation.stop_speed_threshold
    stop_began = 0  # index of the first step of the current STOP stretch
    for index, record in enumerate(records):
        now, state, motion, left, right, _, _, _, command_left, \
            command_right = record
        for value in (left, right, command_left, command_right):
            assert math.isfinite(value)
        assert abs(left) <= 1.0 and abs(right) <= 1.0
        assert abs(command_left) <= VEHICLE.max_wheel_speed
        assert abs(command_right) <= VEHICLE.max_wheel_speed
        if motion == Motion.STOP:
            assert (left, right) == (0.0, 0.0)
            assert (command_left, command_right) == (0.0, 0.0)
        if motion == Motion.ROTATION:
            assert left == -right and abs(left) == navigation.turn_speed
            assert command_left == -command_right
        if index == 0:
            continue
        previous_motion = records[index - 1][2]
        if previous_motion != motion:
            # Linear and rotation never follow each other directly.
            assert Motion.STOP in (previous_motion, motion), (index, state)
        if motion == Motion.STOP and previous_motion != Motion.STOP:
            stop_began = index
        if motion != Motion.STOP and previous_motion == Motion.STOP:
            # A motion starts only after the wheels were measured stopped for the dwell,
            # on WHEEL_STATUS received during this stop.
            window = [row for row in records[stop_began:index + 1]
                      if row[0] >= now - navigation.stop_dwell_s - 1e-9]
            assert window[-1][7] != records[stop_began][7] or stop_began == 0
            assert all(abs(row[5]) < threshold and abs(row[6]) < threshold
                       for row in window), (index, state)
            assert now - records[stop_began][0] >= navigation.stop_dwell_s - 1e-9


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_random_sequences_are_deterministic(seed: int) -> None:
    navigation = NavigationConfig()
    assert drive(seed, navigation) == drive(seed, navigation)


def test_random_sequences_reach_many_states() -> None:
    """Guards the property test itself: the random inputs do exercise the machine."""
    seen: set[int] = set()
    for seed in range(20):
        seen |= {int(record[1]) for record in drive(seed, replace(
            NavigationConfig(), stop_timeout_s=60.0, stop_dwell_s=0.0))}
    assert {NavState.FORWARD, NavState.BACKWARD, NavState.LINEAR_STOP,
            NavState.ANGULAR_STOP} <= seen
    assert seen & {NavState.LEFT_TURN_MID, NavState.RIGHT_TURN_MID}
