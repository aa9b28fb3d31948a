"""nothing_found from every state and the re-entry behaviour (``navigation.reentry``)."""

from __future__ import annotations

import pytest
from navigation_test_support import Harness

from firmware.nav_state import Motion, NavState

REACHABLE = [state for state in NavState if state not in (NavState.INITIAL, NavState.END)]


@pytest.mark.parametrize("state", REACHABLE)
@pytest.mark.parametrize("cycles", [1, 3])
def test_nothing_found_from_every_state(state: NavState, cycles: int) -> None:
    harness = Harness(nothing_found_cycles=cycles)
    harness.to_state(state)
    assert harness.state == state
    for _ in range(cycles - 1):
        harness.nothing()
        harness.step()
        harness.steps(5)  # steps without a new perception cycle do not count
        assert harness.state == state
    harness.nothing()
    output = harness.step()
    assert output.state == NavState.INITIAL
    assert (output.left, output.right, output.motion) == (0.0, 0.0, Motion.STOP)


def test_nothing_found_count_resets_on_a_valid_cycle() -> None:
    harness = Harness(nothing_found_cycles=3)
    harness.to_forward()
    for _ in range(4):
        harness.nothing()
        harness.step()
        harness.nothing()
        harness.step()
        harness.lines(right=None)
        harness.step()
    assert harness.state == NavState.FORWARD


def test_end_is_not_left_by_nothing_found() -> None:
    harness = Harness(corridors=1)
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    assert harness.state == NavState.END
    for _ in range(10):
        harness.nothing()
        harness.step()
    assert harness.state == NavState.END


def lose_and_recover(harness: Harness, first_x: float, last_x: float, **lines: float) -> None:
    for _ in range(harness.navigation.nothing_found_cycles):
        harness.nothing()
        harness.step()
    assert harness.state == NavState.INITIAL
    harness.lines(first_x=first_x, last_x=last_x, **lines)
    harness.step()
    harness.settle()


# Near the end of a forward pass the lines end behind the body centre but not yet beyond the
# end-of-row limit: the document's start rule would reverse the robot here.
def test_resume_mid_forward_pass_never_reverses() -> None:
    harness = Harness(reentry="resume", nothing_found_cycles=1)
    harness.to_forward()
    lose_and_recover(harness, first_x=-4.0, last_x=-0.5)
    assert harness.state == NavState.FORWARD
    assert harness.output.sense == 1
    assert harness.output.row_index == 0


def test_resume_mid_backward_pass_never_reverses() -> None:
    harness = Harness(reentry="resume", nothing_found_cycles=1)
    harness.to_backward()
    lose_and_recover(harness, first_x=0.5, last_x=4.0)  # lines ahead
    assert harness.state == NavState.BACKWARD
    assert harness.output.sense == -1


def test_document_reentry_reverses_mid_row() -> None:
    """The defect the document's rule has (kept as an option, shown here)."""
    harness = Harness(reentry="document", nothing_found_cycles=1)
    harness.to_forward()
    lose_and_recover(harness, first_x=-4.0, last_x=-0.5)
    assert harness.state == NavState.BACKWARD


def test_resume_mid_turn_continues_turn_mid_with_stored_intercept() -> None:
    harness = Harness(reentry="resume")
    harness.to_state(NavState.LEFT_TURN_MID)
    harness.lines(first_x=-4.0, last_x=-1.0, left=1.0, right=-3.0)  # stored := 3.0
    harness.step()
    # Lines lost while crossing; when they return the tracked right line is the next row.
    lose_and_recover(harness, first_x=-4.0, last_x=-1.0, left=2.0, right=-3.1)
    assert harness.state == NavState.LEFT_TURN_MID
    assert harness.output.sense == 1
    harness.lines(first_x=-4.0, last_x=-1.0, left=2.0, right=-0.8)
    harness.step()
    assert harness.state == NavState.LINEAR_STOP  # the stored 3.0 survived the re-entry
    harness.settle()
    assert harness.state == NavState.LEFT_TURN_MERGE


def test_document_reentry_mid_turn_goes_back_into_the_corridor() -> None:
    harness = Harness(reentry="document")
    harness.to_state(NavState.LEFT_TURN_MID)
    lose_and_recover(harness, first_x=-4.0, last_x=-1.0)
    assert harness.state == NavState.BACKWARD  # back into the corridor it came from


@pytest.mark.parametrize("state", [
    NavState.LEFT_TURN_BEGIN, NavState.LEFT_TURN_MERGE, NavState.RIGHT_TURN_BEGIN,
    NavState.RIGHT_TURN_MID, NavState.RIGHT_TURN_MERGE])
def test_resume_turn_phases(state: NavState) -> None:
    harness = Harness(reentry="resume")
    harness.to_state(state)
    sense = harness.output.sense
    lose_and_recover(harness, first_x=-4.0, last_x=-1.0, left=3.0, right=-3.0)
    assert harness.state == state
    assert harness.output.sense == sense


@pytest.mark.parametrize(("stop_state_after", "pending"), [
    (NavState.FORWARD, NavState.LEFT_TURN_BEGIN),  # LINEAR_STOP after the pass
    (NavState.LEFT_TURN_BEGIN, NavState.LEFT_TURN_MID),  # ANGULAR_STOP
    (NavState.LEFT_TURN_MID, NavState.LEFT_TURN_MERGE),  # LINEAR_STOP
])
def test_resume_from_a_stop_state_begins_the_pending_phase(stop_state_after: NavState,
                                                           pending: NavState) -> None:
    harness = Harness(reentry="resume")
    harness.to_state(stop_state_after)
    if stop_state_after == NavState.FORWARD:
        harness.end_row_forward()
    elif stop_state_after == NavState.LEFT_TURN_BEGIN:
        harness.lines(first_x=-4.0, last_x=-1.0, heading=1.0)
        harness.step()
    else:
        harness.lines(first_x=-4.0, last_x=-1.0, left=0.8, right=-0.8)
        harness.step()
    assert harness.state in (NavState.LINEAR_STOP, NavState.ANGULAR_STOP)
    lose_and_recover(harness, first_x=-4.0, last_x=-1.0, left=3.0, right=-3.0)
    assert harness.state == pending


def test_resume_after_last_corridor_goes_to_end() -> None:
    harness = Harness(reentry="document", corridors=1)
    harness.to_forward()
    harness.end_row_forward()
    lose_and_recover(harness, first_x=-3.0, last_x=3.0)
    assert harness.state == NavState.END


def test_fresh_start_after_reentry_uses_document_rule() -> None:
    harness = Harness(reentry="resume", nothing_found_cycles=1)
    harness.to_forward()
    harness.nothing()
    harness.step()
    harness.machine.start(0)
    harness.lines(first_x=-3.0, last_x=-0.5)
    harness.step()
    harness.settle()
    assert harness.state == NavState.BACKWARD


def test_runtime_resume_after_a_pause_continues_the_pass() -> None:
    harness = Harness(pass_max_distance=5.0, nothing_found_cycles=1)
    harness.to_forward()
    harness.wheels(0.8)
    harness.steps(100, wheel_status=True)  # 0.8 m driven
    harness.machine.resume()  # the runtime did not step for a while (paused)
    assert harness.machine.state == NavState.INITIAL
    harness.lines(first_x=-4.0, last_x=-0.5)  # lines ending behind: must not reverse
    harness.step(600.0)  # ten minutes later: no odometry jump, no stop timeout
    assert harness.output.fault == 0
    assert harness.state == NavState.INITIAL  # the wheels are not measured stopped yet
    harness.settle()
    assert harness.state == NavState.FORWARD
    assert harness.output.fault == 0


def test_runtime_resume_in_a_stop_state_does_not_time_out() -> None:
    harness = Harness()
    harness.to_forward()
    harness.end_row_forward()
    harness.machine.resume()
    harness.step(30.0)
    assert harness.output.fault == 0
    harness.settle()
    assert harness.state == NavState.LEFT_TURN_BEGIN


def test_runtime_resume_keeps_end_and_faults() -> None:
    harness = Harness(corridors=1)
    harness.to_forward()
    harness.end_row_forward()
    harness.settle()
    harness.machine.resume()
    assert harness.machine.state == NavState.END
    harness = Harness()
    harness.wheels(0.5)
    harness.steps(250, wheel_status=True)
    assert harness.output.fault
    harness.machine.resume()
    assert harness.machine.output.fault
