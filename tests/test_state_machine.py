"""Table tests of every state, transition and guard of the navigation state machine."""

from __future__ import annotations

import math

import pytest
from navigation_test_support import END_LIMIT, Harness, RecordingSteering, set_line

from firmware.nav_state import Motion, NavigationFault, NavState

TURN = 0.25
BEGIN = math.pi / 3.5
MERGE = math.pi / 6


# --------------------------------------------------------------------------- INITIAL
def test_initial_holds_zero_without_lines() -> None:
    harness = Harness()
    harness.settle(1.0)
    assert harness.state == NavState.INITIAL
    assert (harness.output.left, harness.output.right, harness.output.motion) == (0, 0,
                                                                                  Motion.STOP)


@pytest.mark.parametrize(("first_x", "last_x", "expected", "sense"), [
    (-3.0, 3.0, NavState.FORWARD, 1),
    (0.5, 3.0, NavState.FORWARD, 1),
    (-3.0, -0.1, NavState.BACKWARD, -1),
])
def test_initial_document_start_rule(first_x: float, last_x: float, expected: NavState,
                                     sense: int) -> None:
    harness = Harness()
    harness.lines(first_x=first_x, last_x=last_x)
    harness.settle()
    assert harness.state == expected
    assert harness.output.sense == sense
    assert harness.output.motion == Motion.LINEAR


def test_initial_start_rule_any_line_behind() -> None:
    harness = Harness()
    harness.lines(first_x=-3.0, last_x=3.0, right=None)
    harness.inputs.right.set_points(-3.0, -1.5, -0.2, -1.5)
    harness.settle()
    assert harness.state == NavState.BACKWARD


def test_initial_waits_for_wheel_status_after_entry() -> None:
    harness = Harness()
    harness.wheels(0.0)  # a status before the first step: not after entry
    harness.lines()
    harness.steps(100)  # no new WHEEL_STATUS
    assert harness.state == NavState.INITIAL


def test_initial_waits_until_wheels_stopped_for_dwell() -> None:
    harness = Harness()
    harness.lines()
    harness.step()
    harness.wheels(0.05, 0.0)  # above the threshold
    harness.steps(50, wheel_status=True)
    assert harness.state == NavState.INITIAL
    harness.wheels(0.019, -0.019)
    harness.steps(19, wheel_status=True)  # 0.19 s below the threshold
    assert harness.state == NavState.INITIAL
    harness.steps(2, wheel_status=True)
    assert harness.state == NavState.FORWARD


def test_initial_dwell_restarts_when_speed_rises() -> None:
    harness = Harness()
    harness.lines()
    harness.step()
    harness.wheels(0.0)
    harness.steps(15, wheel_status=True)
    harness.wheels(0.03)
    harness.step()
    harness.wheels(0.0)
    harness.steps(15, wheel_status=True)
    assert harness.state == NavState.INITIAL
    harness.steps(10, wheel_status=True)
    assert harness.state == NavState.FORWARD


def test_initial_line_found_after_wheels_stopped() -> None:
    harness = Harness()
    harness.settle()
    assert harness.state == NavState.INITIAL
    harness.lines()
    harness.step()
    assert harness.state == NavState.FORWARD


# --------------------------------------------------------------------------- passes
def test_forward_uses_steering_and_sense() -> None:
    steering = RecordingSteering(0.7, 0.3)
    harness = Harness(steering)
    harness.to_forward()
    harness.lines(left=1.0, right=-2.0, heading=0.1)
    output = harness.step()
    assert (output.left, output.right, output.sense) == (0.7, 0.3, 1)
    position, orientation = steering.calls[-1]
    assert position == pytest.approx(0.5 - 1.0)  # nearer the left line
    assert orientation == pytest.approx(-0.1)  # atan(slope) = −heading


def test_backward_negates_orientation_and_outputs() -> None:
    steering = RecordingSteering(0.7, 0.3)
    harness = Harness(steering)
    harness.to_backward()
    harness.lines(first_x=-3.0, last_x=-0.5, left=1.0, right=-2.0, heading=0.1)
    output = harness.step()
    assert (output.left, output.right, output.sense) == (-0.7, -0.3, -1)
    position, orientation = steering.calls[-1]
    assert position == pytest.approx(-0.5)
    assert orientation == pytest.approx(0.1)


def test_single_line_uses_single_line_distance() -> None:
    steering = RecordingSteering()
    harness = Harness(steering, single_line_distance=1.5)
    harness.to_forward()
    harness.lines(left=None, right=-0.5)
    harness.step()
    assert steering.calls[-1][0] == pytest.approx(1 - 0.5 / 1.5)
    harness.lines(left=0.75, right=None)
    harness.step()
    assert steering.calls[-1][0] == pytest.approx(0.75 / 1.5 - 1)


def test_pass_holds_last_command_through_an_empty_cycle() -> None:
    steering = RecordingSteering(0.7, 0.3)
    harness = Harness(steering)
    harness.to_forward()
    calls = len(steering.calls)
    harness.nothing()
    output = harness.step()
    assert (output.state, output.left, output.right) == (NavState.FORWARD, 0.7, 0.3)
    assert len(steering.calls) == calls


def test_non_finite_steering_gives_zero() -> None:
    harness = Harness(RecordingSteering(math.nan, math.inf))
    harness.to_forward()
    output = harness.step()
    assert (output.left, output.right) == (0.0, 0.0)


@pytest.mark.parametrize("cycles", [1, 2, 4])
def test_forward_end_of_row_needs_consecutive_cycles(cycles: int) -> None:
    harness = Harness(end_of_row_cycles=cycles)
    harness.to_forward()
    for _ in range(cycles - 1):
        harness.lines(first_x=-4.0, last_x=-END_LIMIT - 0.1)
        harness.step()
        harness.steps(5)  # steps without a new cycle do not count
        assert harness.state == NavState.FORWARD
    harness.lines(first_x=-4.0, last_x=-END_LIMIT - 0.1)
    output = harness.step()
    assert output.state == NavState.LINEAR_STOP
    assert (output.left, output.right, output.motion) == (0.0, 0.0, Motion.STOP)
    assert output.row_index == 1


def test_end_of_row_count_resets_on_a_non_firing_cycle() -> None:
    harness = Harness(end_of_row_cycles=2)
    harness.to_forward()
    harness.lines(first_x=-4.0, last_x=-END_LIMIT - 0.1)
    harness.step()
    harness.lines(first_x=-4.0, last_x=-END_LIMIT + 0.1)  # not far enough
    harness.step()
    harness.lines(first_x=-4.0, last_x=-END_LIMIT - 0.1)
    harness.step()
    assert harness.state == NavState.FORWARD
    harness.lines(first_x=-4.0, last_x=-END_LIMIT - 0.1)
    harness.step()
    assert harness.state == NavState.LINEAR_STOP


def test_end_of_row_margin_from_config() -> None:
    harness = Harness(end_of_row_margin=1.0, end_of_row_cycles=1)
    harness.to_forward()
    harness.lines(first_x=-4.0, last_x=-1.8)  # beyond 1.5 but not 2.0
    harness.step()
    assert harness.state == NavState.FORWARD
    harness.lines(first_x=-4.0, last_x=-2.1)
    harness.step()
    assert harness.state == NavState.LINEAR_STOP


def test_backward_end_of_row_on_first_point() -> None:
    harness = Harness(end_of_row_cycles=1)
    harness.to_backward()
    harness.lines(first_x=END_LIMIT - 0.1, last_x=4.0)
    harness.step()
    assert harness.state == NavState.BACKWARD
    harness.lines(first_x=END_LIMIT + 0.1, last_x=4.0)
    harness.step()
    assert harness.state == NavState.LINEAR_STOP


@pytest.mark.parametrize(("pattern", "side", "backward", "expected"), [
    ("serpentine", "left", False, NavState.LEFT_TURN_BEGIN),
    ("serpentine", "left", True, NavState.RIGHT_TURN_BEGIN),
    ("serpentine", "right", False, NavState.RIGHT_TURN_BEGIN),
    ("serpentine", "right", True, NavState.LEFT_TURN_BEGIN),
    ("left-only", "left", False, NavState.LEFT_TURN_BEGIN),
    ("left-only", "left", True, NavState.LEFT_TURN_BEGIN),
])
def test_turn_side_after_a_pass(pattern: str, side: str, backward: bool,
                                expected: NavState) -> None:
    harness = Harness(turn_pattern=pattern, turn_side=side)
    if backward:
        harness.to_backward()
        harness.end_row_backward()
    else:
        harness.to_forward()
        harness.end_row_forward()
    harness.settle()
    assert harness.state == expected
    assert harness.output.motion == Motion.ROTATION


# --------------------------------------------------------------------------- stop states
def test_linear_stop_ignores_statuses_from_before_entry() -> None:
    harness = Harness()
    harness.to_forward()
    harness.wheels(0.0)  # the wheels already read zero before the stop state is entered
    harness.end_row_forward()
    harness.steps(100)  # no WHEEL_STATUS after entry
    assert harness.state == NavState.LINEAR_STOP
    harness.settle(0.25)
    assert harness.state == NavState.LEFT_TURN_BEGIN


def test_stop_dwell_from_config() -> None:
    harness = Harness(stop_dwell_s=0.5, stop_speed_threshold=0.1)
    harness.lines()
    harness.step()
    harness.wheels(0.09)
    harness.steps(45, wheel_status=True)
    assert harness.state == NavState.INITIAL
    harness.steps(10, wheel_status=True)
    assert harness.state == NavState.FORWARD


def test_stop_timeout_latches_fault_and_holds_zero() -> None:
    harness = Harness()
    harness.to_forward()
    harness.end_row_forward()
    harness.wheels(0.5)
    harness.steps(195, wheel_status=True)
    assert harness.output.fault == NavigationFault.NONE
    harness.steps(10, wheel_status=True)
    output = harness.output
    assert output.fault == NavigationFault.STOP_TIMEOUT
    harness.settle()
    harness.lines()
    output = harness.step()
    assert (output.left, output.right, output.motion) == (0.0, 0.0, Motion.STOP)
    assert output.fault == NavigationFault.STOP_TIMEOUT
    harness.machine.start(0)
    assert harness.machine.output.fault == NavigationFault.NONE
    assert harness.machine.state == NavState.INITIAL


def test_initial_stop_timeout() -> None:
    harness = Harness()
    harness.wheels(0.3)
    harness.steps(250, wheel_status=True)
    assert harness.output.fault == NavigationFault.STOP_TIMEOUT


# --------------------------------------------------------------------------- turns
@pytest.mark.parametrize(("side", "sign"), [("left", 1), ("right", -1)])
def test_turn_begin_rotates_until_angle(side: str, sign: int) -> None:
    harness = Harness(turn_side=side)
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    output = harness.output
    assert (output.left, output.right) == (-TURN * sign, TURN * sign)
    harness.lines(first_x=-4.0, last_x=-1.0, heading=sign * (BEGIN - 0.01))
    harness.step()
    assert harness.state in (NavState.LEFT_TURN_BEGIN, NavState.RIGHT_TURN_BEGIN)
    harness.lines(first_x=-4.0, last_x=-1.0, heading=-sign * (BEGIN + 0.2))  # wrong way
    harness.step()
    assert harness.output.motion == Motion.ROTATION
    harness.nothing()  # no lines: no heading, no decision
    harness.step()
    assert harness.output.motion == Motion.ROTATION
    harness.lines(first_x=-4.0, last_x=-1.0, heading=sign * (BEGIN + 0.01))
    output = harness.step()
    assert output.state == NavState.ANGULAR_STOP
    assert (output.left, output.right) == (0.0, 0.0)
    harness.settle()
    expected = NavState.LEFT_TURN_MID if side == "left" else NavState.RIGHT_TURN_MID
    assert harness.state == expected
    assert (harness.output.left, harness.output.right) == (TURN, TURN)  # sense +1
    assert harness.output.motion == Motion.LINEAR


@pytest.mark.parametrize(("target", "sense"), [
    (NavState.LEFT_TURN_MID, 1), (NavState.RIGHT_TURN_MID, -1)])
def test_turn_mid_moves_in_sense(target: NavState, sense: int) -> None:
    harness = Harness()
    harness.to_state(target)
    assert (harness.output.left, harness.output.right) == (TURN * sense, TURN * sense)
    assert harness.output.sense == sense


def mid_harness(side: str, backward: bool, pattern: str = "serpentine", **extra: object
                ) -> Harness:
    harness = Harness(turn_side=side, turn_pattern=pattern, end_of_row_cycles=1, **extra)
    if backward:
        harness.to_backward()
        harness.end_row_backward()
    else:
        harness.to_forward()
        harness.end_row_forward()
    harness.settle()
    sign = 1 if harness.state == NavState.LEFT_TURN_BEGIN else -1
    harness.lines(first_x=-4.0, last_x=-1.0, heading=sign * (BEGIN + 0.1), left=2.0,
                  right=-2.0)
    harness.step()
    harness.settle()
    assert harness.state in (NavState.LEFT_TURN_MID, NavState.RIGHT_TURN_MID)
    return harness


# (turn side, backward pass, pattern) -> tracked line: right when moving towards +y.
TRACKED_CASES = [
    ("left", False, "serpentine", "right"),  # left turn going forward: +y
    ("left", True, "serpentine", "right"),  # backward pass → right turn going backward: +y
    ("right", False, "serpentine", "left"),  # right turn going forward: −y
    ("right", True, "serpentine", "left"),  # backward pass → left turn going backward: −y
    ("left", True, "left-only", "left"),  # left turn going backward: −y
]


@pytest.mark.parametrize(("side", "backward", "pattern", "tracked"), TRACKED_CASES)
def test_turn_mid_tracks_the_line_moved_away_from(side: str, backward: bool, pattern: str,
                                                  tracked: str) -> None:
    harness = mid_harness(side, backward, pattern)
    # Stored |b| = 2.0. The untracked line jumping to 0.8 does nothing.
    other = {"left": 0.8, "right": -2.5} if tracked == "right" else {"left": 2.5,
                                                                      "right": -0.8}
    harness.lines(first_x=-4.0, last_x=-1.0, **other)
    harness.step()
    assert harness.output.motion == Motion.LINEAR
    jump = {"left": 2.5, "right": -0.8} if tracked == "right" else {"left": 0.8,
                                                                     "right": -2.5}
    harness.lines(first_x=-4.0, last_x=-1.0, **jump)
    harness.step()
    assert harness.state == NavState.LINEAR_STOP


def feed_tracked(harness: Harness, values: list[float | None]) -> NavState:
    for value in values:
        if value is None:
            harness.lines(first_x=-4.0, last_x=-1.0, left=2.0, right=None)
        else:
            harness.lines(first_x=-4.0, last_x=-1.0, left=2.0, right=-value)
        harness.step()
    return harness.state


def test_intercept_switch_rule() -> None:
    # Stored 2.0: 0.6·2.0 = 1.2; a value of 1.3 neither switches nor stores.
    assert feed_tracked(mid_harness("left", False), [1.3, 1.25]) == NavState.LEFT_TURN_MID
    assert feed_tracked(mid_harness("left", False), [1.2]) == NavState.LINEAR_STOP
    assert feed_tracked(mid_harness("left", False), [0.5]) == NavState.LINEAR_STOP
    # Below the minimum: never a switch (robot still on the row it left).
    assert feed_tracked(mid_harness("left", False), [0.49, 0.2]) == NavState.LEFT_TURN_MID


def test_intercept_lagging_maximum() -> None:
    # 2.1 < 1.1·2.0: not stored, so 1.2 still switches against 2.0.
    assert feed_tracked(mid_harness("left", False), [2.1, 1.2]) == NavState.LINEAR_STOP
    # 2.2 ≥ 1.1·2.0 is stored: then 1.2 no longer switches (1.32 would be needed)...
    assert feed_tracked(mid_harness("left", False), [2.2, 1.4]) == NavState.LEFT_TURN_MID
    assert feed_tracked(mid_harness("left", False), [2.2, 1.3]) == NavState.LINEAR_STOP
    # ... and it keeps following growth: 4.0, then a jump to 2.4 = 0.6·4.0.
    assert feed_tracked(mid_harness("left", False), [3.0, 4.0, 2.4]) == NavState.LINEAR_STOP


def test_intercept_jump_limit_ignores_another_row() -> None:
    # Stored 2.0; the tracked row flickers out for a cycle and a farther row (|b| 7) is the
    # nearest one seen: the document stores it and then "switches" on the tracked row's return.
    assert feed_tracked(mid_harness("left", False), [7.0, 2.1]) == NavState.LINEAR_STOP
    limited = mid_harness("left", False, intercept_update_max_jump=1.0)
    assert feed_tracked(limited, [7.0, 2.1, 2.3, 2.6]) == NavState.LEFT_TURN_MID
    # Growth within the limit is still followed, and the real crossing switches.
    assert feed_tracked(limited, [3.0, 3.8, 2.2]) == NavState.LINEAR_STOP


def test_intercept_jump_limit_replaces_a_flickered_entry_value() -> None:
    # Entry stored 2.0 (mid_harness); a first cycle far off (another row at entry) replaces
    # it instead of switching; after that the rule is the document's.
    limited = mid_harness("left", False, intercept_update_max_jump=1.0)
    assert feed_tracked(limited, [0.6]) == NavState.LEFT_TURN_MID  # 0.6 stored, no switch
    assert feed_tracked(limited, [1.0, 1.5]) == NavState.LEFT_TURN_MID
    document = mid_harness("left", False)
    assert feed_tracked(document, [0.6]) == NavState.LINEAR_STOP


def test_missing_tracked_line_is_never_stored() -> None:
    harness = mid_harness("left", False)
    assert feed_tracked(harness, [None, None, 1.2]) == NavState.LINEAR_STOP


def test_no_valid_line_on_entry_stores_the_first_valid() -> None:
    harness = Harness(end_of_row_cycles=1)
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    harness.lines(first_x=-4.0, last_x=-1.0, heading=BEGIN + 0.1, right=None)
    harness.step()
    harness.settle()
    assert harness.state == NavState.LEFT_TURN_MID
    # First valid tracked value 2.0 is stored (no switch although 0.5 ≤ 2.0 is not ≤ 0).
    assert feed_tracked(harness, [2.0, 1.3]) == NavState.LEFT_TURN_MID
    assert feed_tracked(harness, [1.2]) == NavState.LINEAR_STOP


@pytest.mark.parametrize(("first", "expected_merge", "after", "merge_output"), [
    (NavState.LEFT_TURN_MERGE, NavState.LEFT_TURN_MERGE, NavState.BACKWARD, (TURN, -TURN)),
    (NavState.RIGHT_TURN_MERGE, NavState.RIGHT_TURN_MERGE, NavState.FORWARD, (-TURN, TURN)),
])
def test_turn_merge_and_following_pass(first: NavState, expected_merge: NavState,
                                       after: NavState, merge_output: tuple[float, float]
                                       ) -> None:
    harness = Harness()
    harness.to_state(first)
    assert harness.state == expected_merge
    assert (harness.output.left, harness.output.right) == merge_output
    sign = 1 if first == NavState.LEFT_TURN_MERGE else -1  # left merge ends at θ ≤ −π/6
    harness.lines(first_x=-4.0, last_x=-1.0, heading=-sign * (MERGE - 0.01))
    harness.step()
    assert harness.state == expected_merge
    harness.lines(first_x=-4.0, last_x=-1.0, heading=-sign * (MERGE + 0.01))
    harness.step()
    assert harness.state == NavState.ANGULAR_STOP
    harness.settle()
    assert harness.state == after
    assert harness.output.sense == (1 if after == NavState.FORWARD else -1)


# --------------------------------------------------------------------------- corridors, END
def test_end_after_configured_corridors_and_holds() -> None:
    harness = Harness(corridors=1)
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    assert harness.state == NavState.END
    assert harness.output.row_index == 1
    harness.lines()
    harness.settle(2.0)
    harness.nothing()
    harness.steps(10)
    assert harness.state == NavState.END
    assert (harness.output.left, harness.output.right, harness.output.motion) == (
        0.0, 0.0, Motion.STOP)


def test_start_row_count_overrides_corridors() -> None:
    harness = Harness(corridors=1)
    harness.machine.start(2)
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    assert harness.state == NavState.LEFT_TURN_BEGIN
    harness.machine.start(0)  # 0 = as configured
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    assert harness.state == NavState.END


def test_inputs_row_count_override() -> None:
    harness = Harness(corridors=0)
    harness.inputs.row_count_override = 1
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    assert harness.state == NavState.END


def test_corridors_zero_never_ends() -> None:
    harness = Harness(corridors=0)
    harness.to_forward()
    for _ in range(5):
        harness.end_row_forward()
        harness.settle()
        assert harness.state == NavState.LEFT_TURN_BEGIN
        harness.machine.start(0)
        harness.to_forward()


def test_start_is_fresh() -> None:
    harness = Harness()
    harness.to_state(NavState.LEFT_TURN_MID)
    harness.machine.start(0)
    output = harness.machine.output
    assert (output.state, output.row_index, output.sense, output.transitions) == (
        NavState.INITIAL, 0, 1, 0)
    harness.lines(first_x=-3.0, last_x=-0.5)  # document rule: lines behind → BACKWARD
    harness.step()
    harness.settle()
    assert harness.state == NavState.BACKWARD


def test_transitions_are_counted() -> None:
    harness = Harness()
    harness.to_forward()
    assert harness.output.transitions == 1
    harness.end_row_forward()
    harness.settle()
    assert harness.output.transitions == 3


# --------------------------------------------------------------------------- give-ups
def test_give_up_pass_after_distance() -> None:
    harness = Harness(pass_max_distance=1.0)
    harness.to_forward()
    harness.wheels(1.0)
    harness.steps(95, wheel_status=True)
    assert harness.output.fault == NavigationFault.NONE
    harness.steps(10, wheel_status=True)
    output = harness.output
    assert output.fault == NavigationFault.GIVE_UP_PASS
    assert (output.left, output.right, output.motion) == (0.0, 0.0, Motion.STOP)


def test_give_up_turn_mid_after_distance() -> None:
    harness = Harness(turn_mid_max_distance=0.5)
    harness.to_state(NavState.LEFT_TURN_MID)
    harness.wheels(0.25)
    harness.steps(190, wheel_status=True)
    assert harness.output.fault == NavigationFault.NONE
    harness.steps(20, wheel_status=True)
    assert harness.output.fault == NavigationFault.GIVE_UP_TURN_MID


def test_give_up_rotation_after_angle() -> None:
    harness = Harness(rotation_max_angle=1.0)
    harness.to_state(NavState.LEFT_TURN_BEGIN)
    harness.wheels(-0.3, 0.3)  # 0.5 rad/s with track 1.2 m
    harness.steps(195, wheel_status=True)
    assert harness.output.fault == NavigationFault.NONE
    harness.steps(10, wheel_status=True)
    assert harness.output.fault == NavigationFault.GIVE_UP_ROTATION


def test_give_up_rotation_after_time() -> None:
    harness = Harness(rotation_max_time_s=1.0)
    harness.to_state(NavState.RIGHT_TURN_MERGE)
    harness.wheels(0.0)  # not turning at all (to_state left 0.1 s in the state already)
    harness.steps(85, wheel_status=True)
    assert harness.output.fault == NavigationFault.NONE
    harness.steps(10, wheel_status=True)
    assert harness.output.fault == NavigationFault.GIVE_UP_ROTATION
    assert harness.output.motion == Motion.STOP


# --------------------------------------------------------------------------- end-of-row rule
def test_end_of_row_rule_all_waits_for_every_valid_line() -> None:
    harness = Harness(end_of_row_rule="all", end_of_row_cycles=1)
    harness.to_forward()
    # The left row is cut short (plants missing at its end), the right one goes on.
    set_line(harness.inputs.left, -4.0, -END_LIMIT - 0.5, 1.5)
    set_line(harness.inputs.right, -4.0, 2.0, -1.5)
    harness.inputs.perception_sequence += 1
    harness.step()
    assert harness.state == NavState.FORWARD
    harness.lines(first_x=-4.0, last_x=-END_LIMIT - 0.1)  # both rows ended
    harness.step()
    assert harness.state == NavState.LINEAR_STOP


def test_end_of_row_rule_all_with_one_valid_line() -> None:
    harness = Harness(end_of_row_rule="all", end_of_row_cycles=1)
    harness.to_backward()
    harness.lines(first_x=END_LIMIT + 0.1, last_x=4.0, left=None)
    harness.step()
    assert harness.state == NavState.LINEAR_STOP


def test_end_of_row_rule_any_is_the_document() -> None:
    harness = Harness(end_of_row_cycles=1)
    harness.to_backward()
    set_line(harness.inputs.left, -2.0, 4.0, 1.5)
    set_line(harness.inputs.right, END_LIMIT + 0.1, 4.0, -1.5)
    harness.inputs.perception_sequence += 1
    harness.step()
    assert harness.state == NavState.LINEAR_STOP


# --------------------------------------------------------------------------- lost for good
def _lose_lines(harness: Harness) -> None:
    for _ in range(harness.navigation.nothing_found_cycles):
        harness.nothing()
        harness.step()
    assert harness.state == NavState.INITIAL


def test_lost_in_initial_gives_up_after_the_limit() -> None:
    harness = Harness(lost_max_time_s=1.0)
    harness.to_forward()
    _lose_lines(harness)
    harness.settle(0.9)  # no new perception cycle: still waiting
    assert harness.output.fault == NavigationFault.NONE
    harness.settle(0.2)
    output = harness.output
    assert output.fault == NavigationFault.GIVE_UP_LOST
    assert (output.left, output.right, output.motion) == (0.0, 0.0, Motion.STOP)
    harness.lines()  # a latched fault holds even when lines come back
    harness.settle()
    assert harness.output.fault == NavigationFault.GIVE_UP_LOST
    assert harness.state == NavState.INITIAL


def test_lines_back_in_time_resume_without_fault() -> None:
    harness = Harness(lost_max_time_s=1.0)
    harness.to_forward()
    _lose_lines(harness)
    harness.settle(0.8)
    harness.lines()
    harness.step()
    harness.settle(0.5)
    assert harness.state == NavState.FORWARD
    assert harness.output.fault == NavigationFault.NONE


def test_first_start_and_zero_limit_wait_for_ever() -> None:
    harness = Harness(lost_max_time_s=1.0)
    harness.settle(5.0)  # after START, before any line: the operator is there
    assert harness.state == NavState.INITIAL and harness.output.fault == NavigationFault.NONE
    patient = Harness(lost_max_time_s=0.0)
    patient.to_forward()
    _lose_lines(patient)
    patient.settle(5.0)
    assert patient.state == NavState.INITIAL and patient.output.fault == NavigationFault.NONE


def test_lost_after_resume_counts_too() -> None:
    harness = Harness(lost_max_time_s=1.0)
    harness.to_forward()
    harness.machine.resume()  # PAUSE → RESUME mid-pass
    harness.nothing()
    harness.settle(1.1)
    assert harness.output.fault == NavigationFault.GIVE_UP_LOST
