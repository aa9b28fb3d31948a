"""Heading, fuzzy inputs and guards computed from line observations (SPEC §1, §3, §4)."""

from __future__ import annotations

import math

import pytest

from firmware import line_geometry as geometry
from firmware.navigation_inputs import LineObservation


def line(first_x: float, first_y: float, last_x: float, last_y: float) -> LineObservation:
    observation = LineObservation()
    observation.set_points(first_x, first_y, last_x, last_y)
    return observation


MISSING = LineObservation()


def test_set_points_orders_ends_and_derives_slope_and_intercept() -> None:
    observation = line(3.0, 2.0, -1.0, 0.0)  # given last-first
    assert (observation.first_x, observation.last_x) == (-1.0, 3.0)
    assert observation.slope == pytest.approx(0.5)
    assert observation.intercept == pytest.approx(0.5)
    assert observation.valid


@pytest.mark.parametrize("extent", [0.0, 0.05, 0.0999])
def test_degenerate_line_is_not_valid(extent: float) -> None:
    observation = line(1.0, 1.0, 1.0 + extent, 1.0)
    assert not observation.valid


def test_nan_line_is_not_valid() -> None:
    assert not line(math.nan, 0.0, 1.0, 0.0).valid


def test_heading_is_minus_atan_of_mean_slope() -> None:
    # Robot turned anticlockwise by 0.3 rad: the lines appear turned clockwise.
    slope = -math.tan(0.3)
    left = line(-2.0, 1.5 - 2.0 * slope, 2.0, 1.5 + 2.0 * slope)
    right = line(-2.0, -1.5 - 2.0 * slope, 2.0, -1.5 + 2.0 * slope)
    assert geometry.heading(left, right) == pytest.approx(0.3)
    assert geometry.heading(left, MISSING) == pytest.approx(0.3)
    assert geometry.heading(MISSING, right) == pytest.approx(0.3)
    assert geometry.heading(MISSING, MISSING) == 0.0
    assert geometry.fuzzy_orientation(left, right, backward=False) == pytest.approx(-0.3)
    assert geometry.fuzzy_orientation(left, right, backward=True) == pytest.approx(0.3)


def test_heading_uses_mean_of_two_slopes() -> None:
    left = line(0.0, 1.0, 1.0, 1.2)
    right = line(0.0, -1.0, 1.0, -1.0)
    assert geometry.heading(left, right) == pytest.approx(-math.atan(0.1))


@pytest.mark.parametrize(
    ("left_b", "right_b", "expected"),
    [(1.5, -1.5, 0.0), (0.5, -1.5, 1 / 3 - 1), (1.5, -0.5, 1 - 1 / 3), (0.0, -1.0, -1.0),
     (1.0, 0.0, 1.0)],
)
def test_position_from_intercepts(left_b: float, right_b: float, expected: float) -> None:
    left = line(-1.0, left_b, 1.0, left_b)
    right = line(-1.0, right_b, 1.0, right_b)
    assert geometry.fuzzy_position(left, right, 1.5) == pytest.approx(expected)


def test_position_single_line_uses_configured_distance() -> None:
    left = line(-1.0, 0.75, 1.0, 0.75)
    right = line(-1.0, -0.75, 1.0, -0.75)
    # Only the left line, 0.75 m away; missing right taken as 1.5 m: nearer the left line.
    assert geometry.fuzzy_position(left, MISSING, 1.5) == pytest.approx(0.75 / 1.5 - 1)
    assert geometry.fuzzy_position(MISSING, right, 1.5) == pytest.approx(1 - 0.75 / 1.5)
    assert geometry.fuzzy_position(left, MISSING, 0.75) == pytest.approx(0.0)
    assert geometry.fuzzy_position(MISSING, MISSING, 1.5) == 0.0


def test_guards() -> None:
    behind = line(-4.0, 1.5, -1.6, 1.5)
    ahead = line(1.6, 1.5, 4.0, 1.5)
    around = line(-3.0, -1.5, 3.0, -1.5)
    assert geometry.lines_behind(behind, MISSING)
    assert not geometry.lines_behind(ahead, around)
    assert geometry.end_of_row_forward(behind, around, 1.5)
    assert not geometry.end_of_row_forward(MISSING, around, 1.5)
    assert geometry.end_of_row_backward(MISSING, ahead, 1.5)
    assert not geometry.end_of_row_backward(around, MISSING, 1.5)
    invalid_behind = line(-4.0, 1.5, -1.6, 1.5)
    invalid_behind.valid = False
    assert not geometry.end_of_row_forward(invalid_behind, MISSING, 1.5)
