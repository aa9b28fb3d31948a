"""Optional guards beyond the document: each key off by default (the document's behaviour).

``pass_line_max_distance``: a pass ignores a line that is the next row out, seen through a gap
in the near row. ``turn_mid_min_offset`` / ``turn_mid_max_offset``: odometry across the rows
bounds where Turn Mid's intercept switch may fire.
"""

from __future__ import annotations

import math

import pytest
from navigation_test_support import END_LIMIT, Harness, RecordingSteering, set_line

from firmware import line_geometry as geometry
from firmware.config_schema import NavigationConfig
from firmware.nav_state import NavState
from firmware.navigation_inputs import LineObservation

BEGIN = math.pi / 3.5
MID_SPEED = 0.25  # m/s measured in Turn Mid: 2.5 mm per 10 ms step


def test_new_guards_are_off_by_default() -> None:
    navigation = NavigationConfig()
    assert navigation.pass_line_max_distance == 0.0
    assert navigation.turn_mid_min_offset == 0.0
    assert navigation.turn_mid_max_offset == 0.0


# --------------------------------------------------------------------------- pass line limit
def _near_left_far_right(harness: Harness) -> None:
    """Left row 0.4 m away; the right line is a row 2.5 m out, turned 0.3 rad."""
    set_line(harness.inputs.left, -3.0, 3.0, 0.4)
    set_line(harness.inputs.right, -3.0, 3.0, -2.5, heading=0.3)
    harness.inputs.perception_sequence += 1
    harness.step()


def test_pass_steers_on_a_far_line_by_default() -> None:
    steering = RecordingSteering()
    harness = Harness(steering=steering)
    harness.to_forward()
    _near_left_far_right(harness)
    left, right = harness.inputs.left, harness.inputs.right
    assert steering.calls[-1] == (geometry.fuzzy_position(left, right, 1.5),
                                  geometry.fuzzy_orientation(left, right, False))


@pytest.mark.parametrize("backward", [False, True])
def test_pass_treats_a_line_beyond_the_limit_as_missing(backward: bool) -> None:
    steering = RecordingSteering()
    harness = Harness(steering=steering, pass_line_max_distance=1.0)
    if backward:
        harness.to_backward()
        harness.lines(first_x=-3.0, last_x=-0.5, left=0.4, right=-2.5)
    else:
        harness.to_forward()
    _near_left_far_right(harness)
    left, right, missing = harness.inputs.left, harness.inputs.right, LineObservation()
    # Position as if the far line were missing; its slope (rows are parallel) still counts.
    expected = (geometry.fuzzy_position(left, missing, 1.5),
                geometry.fuzzy_orientation(left, right, backward))
    assert steering.calls[-1] == pytest.approx(expected)
    assert expected[0] != pytest.approx(
        geometry.fuzzy_position(left, harness.inputs.right, 1.5))


def test_pass_line_limit_is_a_perpendicular_distance() -> None:
    # |b| 1.1 at 30°: 1.1·cos 30° = 0.95 m from the robot, inside a 1.0 m limit.
    steering = RecordingSteering()
    harness = Harness(steering=steering, pass_line_max_distance=1.0)
    harness.to_forward()
    set_line(harness.inputs.left, -3.0, 3.0, 1.1, heading=math.radians(30))
    set_line(harness.inputs.right, -3.0, 3.0, -0.5, heading=math.radians(30))
    harness.inputs.perception_sequence += 1
    harness.step()
    left, right = harness.inputs.left, harness.inputs.right
    assert steering.calls[-1] == pytest.approx((geometry.fuzzy_position(left, right, 1.5),
                                                geometry.fuzzy_orientation(left, right, False)))


def test_only_far_lines_steer_centred_on_their_slope_without_a_row_end() -> None:
    steering = RecordingSteering()
    harness = Harness(steering=steering, pass_line_max_distance=1.0, end_of_row_cycles=1)
    harness.lines(left=0.5, right=-0.5)
    harness.step()
    harness.settle()
    assert harness.state == NavState.FORWARD
    harness.lines(first_x=-4.0, last_x=-END_LIMIT - 0.1, heading=0.2, left=2.0, right=-2.0)
    harness.step()  # far lines that have ended
    assert harness.state == NavState.FORWARD  # not nothing_found, not the end of the row
    assert steering.calls[-1] == pytest.approx((0.0, -0.2))


@pytest.mark.parametrize(("limit", "expected"), [
    (0.0, NavState.FORWARD),  # the document: the far row goes on, so the corridor does
    (1.0, NavState.LINEAR_STOP),  # the far row is no row of the corridor
])
def test_end_of_row_ignores_a_far_line(limit: float, expected: NavState) -> None:
    harness = Harness(end_of_row_rule="all", end_of_row_cycles=1,
                      pass_line_max_distance=limit)
    harness.to_forward()
    set_line(harness.inputs.left, -4.0, -END_LIMIT - 0.5, 0.5)  # the near row has ended
    set_line(harness.inputs.right, -4.0, 2.0, -2.5)  # a far row through a gap goes on
    harness.inputs.perception_sequence += 1
    harness.step()
    assert harness.state == expected


# --------------------------------------------------------------------------- Turn Mid offsets
def _mid(side: str = "left", lines_at_entry: bool = True, entry: float = 2.0,
         **navigation: object) -> Harness:
    """Turn Mid after a forward pass; entry heading BEGIN + 0.1, tracked |b| ``entry``."""
    harness = Harness(turn_side=side, end_of_row_cycles=1, **navigation)
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    sign = 1 if harness.state == NavState.LEFT_TURN_BEGIN else -1
    harness.lines(first_x=-4.0, last_x=-1.0, heading=sign * (BEGIN + 0.1), left=entry,
                  right=-entry)
    harness.step()
    if not lines_at_entry:
        harness.nothing()
    harness.settle()
    assert harness.state in (NavState.LEFT_TURN_MID, NavState.RIGHT_TURN_MID)
    return harness


def _move(harness: Harness, steps: int) -> None:
    harness.wheels(MID_SPEED)
    harness.steps(steps, wheel_status=True)


def _steps_for(lateral: float, heading: float) -> int:
    return math.ceil(lateral / math.sin(heading) / (MID_SPEED * 0.01))


def test_max_offset_switches_after_the_lateral_travel() -> None:
    harness = _mid(turn_mid_max_offset=0.5)
    needed = _steps_for(0.5, BEGIN + 0.1)
    _move(harness, needed - 5)  # |b| stays 2.0: the intercept rule never fires
    assert harness.state == NavState.LEFT_TURN_MID
    _move(harness, 10)
    assert harness.state == NavState.LINEAR_STOP
    harness.settle()
    assert harness.state == NavState.LEFT_TURN_MERGE


@pytest.mark.parametrize("side", ["left", "right"])
def test_max_offset_off_keeps_moving(side: str) -> None:
    harness = _mid(side)
    _move(harness, 3 * _steps_for(0.5, BEGIN + 0.1))
    assert harness.state in (NavState.LEFT_TURN_MID, NavState.RIGHT_TURN_MID)


def test_max_offset_uses_the_begin_angle_without_lines_at_entry() -> None:
    with_lines = _mid(turn_mid_max_offset=0.5)
    without = _mid(lines_at_entry=False, turn_mid_max_offset=0.5)
    between = (_steps_for(0.5, BEGIN + 0.1) + _steps_for(0.5, BEGIN)) // 2
    _move(with_lines, between)
    _move(without, between)
    assert with_lines.state == NavState.LINEAR_STOP  # sin(BEGIN + 0.1) per metre
    assert without.state == NavState.LEFT_TURN_MID  # sin(BEGIN) per metre: not yet
    _move(without, _steps_for(0.5, BEGIN) - between + 2)
    assert without.state == NavState.LINEAR_STOP


def _tracked(harness: Harness, magnitude: float) -> None:
    harness.lines(first_x=-4.0, last_x=-1.0, left=2.0, right=-magnitude)
    harness.step()


def test_min_offset_holds_an_early_switch() -> None:
    document = _mid()
    _tracked(document, 0.8)  # 0.8 ≤ 0.6 · 2.0: the document switches at once
    assert document.state == NavState.LINEAR_STOP
    harness = _mid(turn_mid_min_offset=0.3)
    _tracked(harness, 0.8)  # not yet 0.3 m across: a noisy fit, not the next row
    assert harness.state == NavState.LEFT_TURN_MID
    _move(harness, _steps_for(0.3, BEGIN + 0.1) - 3)
    _tracked(harness, 0.8)
    assert harness.state == NavState.LEFT_TURN_MID
    _move(harness, 5)
    _tracked(harness, 0.8)
    assert harness.state == NavState.LINEAR_STOP


def test_min_offset_keeps_the_stored_intercept_rule() -> None:
    # Held switches change nothing else: the lagging maximum still follows growth.
    harness = _mid(turn_mid_min_offset=0.3)
    _move(harness, _steps_for(0.3, BEGIN + 0.1) + 2)
    _tracked(harness, 3.0)  # ≥ 1.1 · 2.0: stored
    _tracked(harness, 1.5)  # 1.5 ≤ 0.6 · 3.0 switches (against 2.0 it would not: 1.5 > 1.2)
    assert harness.state == NavState.LINEAR_STOP


def test_resumed_turn_mid_keeps_its_lateral_travel() -> None:
    harness = _mid(turn_mid_max_offset=0.5, nothing_found_cycles=1)
    needed = _steps_for(0.5, BEGIN + 0.1)
    _move(harness, needed // 2)
    harness.nothing()
    harness.step()
    assert harness.state == NavState.INITIAL
    harness.settle()
    harness.lines(first_x=-4.0, last_x=-1.0, left=2.0, right=-2.0)
    harness.step()
    harness.settle()
    assert harness.state == NavState.LEFT_TURN_MID
    _move(harness, needed - needed // 2 + 2)
    assert harness.state == NavState.LINEAR_STOP


def test_turn_mid_stores_no_far_line() -> None:
    # Entry |b| 3.5 at BEGIN + 0.1 is 3.5·cos(BEGIN + 0.1) = 1.89 m away: beyond 1.6 m, a row
    # seen through a gap in the one just left. Then a far 4.0, a near 1.4 and a drop to 0.8.
    document = _mid(entry=3.5)
    _tracked(document, 4.0)  # ≥ 1.1 · 3.5: stored
    _tracked(document, 1.4)  # ≤ 0.6 · 4.0: the document switches against a far row's value
    assert document.state == NavState.LINEAR_STOP
    harness = _mid(entry=3.5, pass_line_max_distance=1.6)
    for magnitude in (4.0, 1.4, 1.5):  # 4.0 far: not stored; 1.4 is; 1.5 < 1.1 · 1.4
        _tracked(harness, magnitude)
        assert harness.state == NavState.LEFT_TURN_MID
    _tracked(harness, 0.8)  # ≤ 0.6 · 1.4
    assert harness.state == NavState.LINEAR_STOP
