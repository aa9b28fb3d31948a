"""Every rule of the safety gate, plus a property test over arbitrary requests."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.config_schema import GateConfig, VehicleConfig
from firmware.errors import ConfigError
from firmware.nav_state import Motion
from firmware.safety_gate import Intervention, SafetyGate

VEHICLE = VehicleConfig(max_wheel_speed=1.0)
GATE = GateConfig(max_acceleration=1.0)
PERIOD = 0.01
STEP = GATE.max_acceleration * PERIOD  # 0.01 m/s per cycle


def make_gate() -> SafetyGate:
    return SafetyGate(VEHICLE, GATE, PERIOD)


def ramp_to(gate: SafetyGate, left: float, right: float, motion: Motion = Motion.LINEAR,
            cycles: int = 300) -> None:
    for _ in range(cycles):
        gate.apply(left, right, motion, True, 1.0)


def test_rise_from_rest_is_slew_limited() -> None:
    gate = make_gate()
    output = gate.apply(0.5, 0.5, Motion.LINEAR, True, 1.0)
    assert output.left_mps == pytest.approx(STEP)
    assert output.right_mps == pytest.approx(STEP)
    assert output.interventions & Intervention.SLEW_LIMITED
    assert output.enable


def test_reaches_target_after_ramp_and_stops_intervening() -> None:
    gate = make_gate()
    ramp_to(gate, 0.5, 0.3)
    output = gate.apply(0.5, 0.3, Motion.LINEAR, True, 1.0)
    assert (output.left_mps, output.right_mps) == pytest.approx((0.5, 0.3))
    assert output.interventions == 0


def test_step_towards_zero_passes_at_once() -> None:
    gate = make_gate()
    ramp_to(gate, 0.8, 0.8)
    output = gate.apply(0.1, 0.0, Motion.LINEAR, True, 1.0)
    assert (output.left_mps, output.right_mps) == (pytest.approx(0.1), 0.0)
    assert not output.interventions & Intervention.SLEW_LIMITED


def test_direction_change_drops_to_zero_at_once_then_rises_slowly() -> None:
    gate = make_gate()
    ramp_to(gate, 0.8, 0.8)
    output = gate.apply(-0.8, -0.8, Motion.LINEAR, True, 1.0)
    assert output.left_mps == pytest.approx(-STEP)
    assert output.interventions & Intervention.SLEW_LIMITED
    output = gate.apply(-0.8, -0.8, Motion.LINEAR, True, 1.0)
    assert output.left_mps == pytest.approx(-2 * STEP)


def test_clamps_fractions_and_speed_scale() -> None:
    gate = make_gate()
    ramp_to(gate, 5.0, -5.0, cycles=400)
    output = gate.apply(5.0, -5.0, Motion.LINEAR, True, 1.0)
    assert (output.left_mps, output.right_mps) == pytest.approx((1.0, -1.0))
    assert output.interventions & Intervention.CLAMPED
    output = gate.apply(1.0, 1.0, Motion.LINEAR, True, 7.0)
    assert output.interventions & Intervention.CLAMPED
    assert output.left_mps <= VEHICLE.max_wheel_speed


def test_speed_scale_scales() -> None:
    gate = make_gate()
    ramp_to(gate, 0.8, 0.8)
    output = gate.apply(0.8, 0.8, Motion.LINEAR, True, 0.5)
    assert output.left_mps == pytest.approx(0.4)


def test_not_running_forces_zero_and_disables() -> None:
    gate = make_gate()
    ramp_to(gate, 0.5, 0.5)
    output = gate.apply(0.5, 0.5, Motion.LINEAR, False, 1.0)
    assert (output.left_mps, output.right_mps, output.enable) == (0.0, 0.0, False)
    assert output.interventions & Intervention.NOT_RUNNING
    # After the forced stop the ramp starts again from zero.
    output = gate.apply(0.5, 0.5, Motion.LINEAR, True, 1.0)
    assert output.left_mps == pytest.approx(STEP)


def test_stop_motion_forces_zero() -> None:
    gate = make_gate()
    ramp_to(gate, 0.5, 0.5)
    output = gate.apply(0.5, 0.5, Motion.STOP, True, 1.0)
    assert (output.left_mps, output.right_mps) == (0.0, 0.0)
    assert output.interventions == Intervention.FORCED_STOP
    assert output.enable


def test_rotation_forces_symmetric_opposite_wheels() -> None:
    gate = make_gate()
    ramp_to(gate, -0.2, 0.4, Motion.ROTATION)
    output = gate.apply(-0.2, 0.4, Motion.ROTATION, True, 1.0)
    assert (output.left_mps, output.right_mps) == pytest.approx((-0.3, 0.3))
    assert output.interventions & Intervention.FORCED_ROTATION
    output = gate.apply(0.3, 0.3, Motion.ROTATION, True, 1.0)
    assert (output.left_mps, output.right_mps) == (0.0, 0.0)


def test_rotation_after_unequal_linear_stays_symmetric() -> None:
    gate = make_gate()
    ramp_to(gate, 0.3, 0.5)
    output = gate.apply(-0.25, 0.25, Motion.ROTATION, True, 1.0)
    assert output.left_mps == -output.right_mps
    assert abs(output.left_mps) <= STEP + 1e-12


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_gives_zero(bad: float) -> None:
    gate = make_gate()
    ramp_to(gate, 0.5, 0.5)
    for args in ((bad, 0.5, 1.0), (0.5, bad, 1.0), (0.5, 0.5, bad)):
        output = gate.apply(args[0], args[1], Motion.LINEAR, True, args[2])
        assert (output.left_mps, output.right_mps) == (0.0, 0.0)
        assert output.interventions & Intervention.NON_FINITE


def test_reset_restarts_ramp_from_zero() -> None:
    gate = make_gate()
    ramp_to(gate, 0.5, 0.5)
    gate.reset()
    output = gate.apply(0.5, 0.5, Motion.LINEAR, True, 1.0)
    assert output.left_mps == pytest.approx(STEP)


@pytest.mark.parametrize("period", [0.0, -0.01, math.nan])
def test_bad_period_is_a_config_error(period: float) -> None:
    with pytest.raises(ConfigError):
        SafetyGate(VEHICLE, GATE, period)


fractions = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.floats(-1.5, 1.5)
requests = st.tuples(fractions, fractions, st.sampled_from(list(Motion)), st.booleans(),
                     st.floats(-0.5, 1.5) | st.just(math.nan))


@settings(max_examples=200, deadline=None)
@given(st.lists(requests, min_size=1, max_size=60))
def test_output_always_finite_and_within_limits(sequence: list) -> None:
    gate = make_gate()
    previous_left = previous_right = 0.0
    for left, right, motion, running, scale in sequence:
        output = gate.apply(left, right, motion, running, scale)
        for value, previous in ((output.left_mps, previous_left),
                                (output.right_mps, previous_right)):
            assert math.isfinite(value)
            assert abs(value) <= VEHICLE.max_wheel_speed
            # Speeding up (or reversing) never exceeds one slew step from rest/previous.
            if value * previous <= 0.0:
                assert abs(value) <= STEP + 1e-12
            else:
                assert abs(value) <= abs(previous) + STEP + 1e-12
        if not running or motion == Motion.STOP:
            assert (output.left_mps, output.right_mps) == (0.0, 0.0)
        if motion == Motion.ROTATION:
            assert output.left_mps == -output.right_mps
        assert output.enable == running
        previous_left, previous_right = output.left_mps, output.right_mps
