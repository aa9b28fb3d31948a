"""Guards beyond the document around the headland, off by default.

``end_of_row_max_jump``: a pass dead-reckons a row end that jumps towards "ended" (a post
hidden beside the body). ``turn_begin_min_rotation``: Turn Begin trusts θ from the lines only
after wheel odometry has rotated a share of the angle.
"""

from __future__ import annotations

import math

import pytest
from navigation_test_support import END_LIMIT, VEHICLE, Harness

from firmware.config_schema import NavigationConfig
from firmware.nav_state import NavState

BEGIN = math.pi / 3.5
SPEED = 0.5  # m/s measured in a pass: 5 mm per 10 ms step


def test_headland_guards_are_off_by_default() -> None:
    navigation = NavigationConfig()
    assert navigation.end_of_row_max_jump == 0.0
    assert navigation.turn_begin_min_rotation == 0.0


# --------------------------------------------------------------------------- row end jump
def _pass(backward: bool, **navigation: object) -> Harness:
    harness = Harness(end_of_row_cycles=1, **navigation)
    if backward:
        harness.to_backward()
    else:
        harness.to_forward()
    return harness


def _row_end(harness: Harness, end: float, backward: bool) -> None:
    """A new cycle whose lines end (forward) or start (backward) at ``end`` ahead."""
    if backward:
        harness.lines(first_x=-end, last_x=4.0)
    else:
        harness.lines(first_x=-4.0, last_x=end)
    harness.step()


def _drive(harness: Harness, metres: float) -> None:
    harness.wheels(SPEED)
    harness.steps(round(metres / (SPEED * 0.01)), wheel_status=True)


@pytest.mark.parametrize("backward", [False, True])
def test_document_ends_the_row_on_a_jump(backward: bool) -> None:
    harness = _pass(backward)
    _row_end(harness, 0.5, backward)
    _row_end(harness, -END_LIMIT - 0.1, backward)  # jumped 2.1 m: the guard fires at once
    assert harness.state == NavState.LINEAR_STOP


@pytest.mark.parametrize("backward", [False, True])
def test_a_jumped_row_end_is_dead_reckoned(backward: bool) -> None:
    harness = _pass(backward, end_of_row_max_jump=1.0)
    _row_end(harness, 0.5, backward)  # trusted: 0.5 m ahead at 0 m of travel
    _row_end(harness, -END_LIMIT - 0.1, backward)  # a 2.1 m jump: expected 0.5
    state = NavState.BACKWARD if backward else NavState.FORWARD
    assert harness.state == state
    _drive(harness, 1.0)
    _row_end(harness, -END_LIMIT - 1.1, backward)  # expected −0.5: not beyond −1.5
    assert harness.state == state
    _drive(harness, 1.1)
    _row_end(harness, -END_LIMIT - 2.2, backward)  # expected −1.6: the row has ended
    assert harness.state == NavState.LINEAR_STOP


def test_a_row_end_moving_with_the_travel_fires_where_the_document_does() -> None:
    harness = _pass(False, end_of_row_max_jump=1.0)
    end = 0.52  # cycles at ..., −1.48, −1.53
    while harness.state == NavState.FORWARD and end > -3.0:
        _drive(harness, 0.05)
        end -= 0.05
        _row_end(harness, end, False)
    assert harness.state == NavState.LINEAR_STOP
    assert end == pytest.approx(-END_LIMIT - 0.03)


def test_a_resumed_pass_trusts_its_first_row_end() -> None:
    harness = _pass(False, end_of_row_max_jump=1.0, nothing_found_cycles=1)
    _row_end(harness, 3.0, False)
    harness.nothing()
    harness.step()
    assert harness.state == NavState.INITIAL
    harness.settle()
    _row_end(harness, 3.0, False)
    harness.settle()
    assert harness.state == NavState.FORWARD  # resumed: the tracker starts afresh
    _row_end(harness, -END_LIMIT - 0.1, False)
    assert harness.state == NavState.LINEAR_STOP


# --------------------------------------------------------------------------- Turn Begin
def _begin(**navigation: object) -> Harness:
    harness = Harness(end_of_row_cycles=1, **navigation)
    harness.to_state(NavState.LEFT_TURN_BEGIN)
    return harness


def _false_heading(harness: Harness) -> None:
    """One cycle's line joining stems of two rows: θ past the angle before any rotation."""
    harness.lines(first_x=-4.0, last_x=-1.0, heading=BEGIN + 0.1)
    harness.step()


def _rotate(harness: Harness, angle: float) -> None:
    wheel = 0.25
    harness.wheels(-wheel, wheel)
    rate = 2.0 * wheel / VEHICLE.track_width
    harness.steps(math.ceil(angle / rate / 0.01), wheel_status=True)


def test_document_turn_begin_ends_on_one_false_heading() -> None:
    harness = _begin()
    _false_heading(harness)
    assert harness.state == NavState.ANGULAR_STOP


def test_turn_begin_trusts_heading_only_after_odometry_rotation() -> None:
    harness = _begin(turn_begin_min_rotation=0.5)
    _false_heading(harness)
    assert harness.state == NavState.LEFT_TURN_BEGIN
    _rotate(harness, 0.45 * BEGIN)
    _false_heading(harness)
    assert harness.state == NavState.LEFT_TURN_BEGIN
    _rotate(harness, 0.1 * BEGIN)
    harness.lines(first_x=-4.0, last_x=-1.0, heading=0.5 * BEGIN)  # θ not there yet
    harness.step()
    assert harness.state == NavState.LEFT_TURN_BEGIN
    _false_heading(harness)  # past half the angle by odometry: θ decides
    assert harness.state == NavState.ANGULAR_STOP
