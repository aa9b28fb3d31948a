"""Pure geometry on the two row lines (SPEC §1, §3, §4): heading, fuzzy inputs, guards.

All functions read ``LineObservation`` records and allocate nothing but floats.
"""

from __future__ import annotations

import math

from firmware.navigation_inputs import LineObservation


def any_valid(left: LineObservation, right: LineObservation) -> bool:
    return left.valid or right.valid


def mean_slope(left: LineObservation, right: LineObservation) -> float:
    """Mean slope of the valid lines; 0.0 when none is valid (callers check validity)."""
    if left.valid and right.valid:
        return 0.5 * (left.slope + right.slope)
    if left.valid:
        return left.slope
    if right.valid:
        return right.slope
    return 0.0


def heading(left: LineObservation, right: LineObservation) -> float:
    """Robot heading θ relative to the rows: −atan(mean slope), anticlockwise positive."""
    return -math.atan(mean_slope(left, right))


def fuzzy_orientation(left: LineObservation, right: LineObservation, backward: bool) -> float:
    """Fuzzy orientation input: atan(mean slope), negated when driving backward."""
    orientation = math.atan(mean_slope(left, right))
    return -orientation if backward else orientation


def fuzzy_position(left: LineObservation, right: LineObservation,
                   single_line_distance: float) -> float:
    """Fuzzy position input: −1 on the left line, 0 centred, +1 on the right line.

    |b|min/|b|max − 1, negated when the right line is the nearer one; a missing line's |b|
    is the single-line distance.
    """
    left_distance = abs(left.intercept) if left.valid else single_line_distance
    right_distance = abs(right.intercept) if right.valid else single_line_distance
    larger = max(left_distance, right_distance)
    if not larger > 0.0:
        return 0.0
    position = min(left_distance, right_distance) / larger - 1.0
    return -position if right_distance < left_distance else position


def lines_behind(left: LineObservation, right: LineObservation) -> bool:
    """The document's start rule: any valid line's last point lies behind (x < 0)."""
    return (left.valid and left.last_x < 0.0) or (right.valid and right.last_x < 0.0)


def end_of_row_forward(left: LineObservation, right: LineObservation, limit: float,
                       every: bool = False) -> bool:
    """Driving forward: a valid line ends more than ``limit`` behind the body centre.

    ``every``: only when every valid line does (and at least one is valid).
    """
    left_ended = left.valid and left.last_x < -limit
    right_ended = right.valid and right.last_x < -limit
    if every:
        return (left_ended or right_ended) and (left_ended or not left.valid) \
            and (right_ended or not right.valid)
    return left_ended or right_ended


def end_of_row_backward(left: LineObservation, right: LineObservation, limit: float,
                        every: bool = False) -> bool:
    """Driving backward: a valid line starts more than ``limit`` ahead of the body centre.

    ``every``: only when every valid line does (and at least one is valid).
    """
    left_ended = left.valid and left.first_x > limit
    right_ended = right.valid and right.first_x > limit
    if every:
        return (left_ended or right_ended) and (left_ended or not left.valid) \
            and (right_ended or not right.valid)
    return left_ended or right_ended
