"""RowEndTracker: a row end that jumps towards "ended" is dead-reckoned for a while."""

from __future__ import annotations

import pytest

from firmware.row_end_tracker import RowEndTracker


def test_off_returns_the_measurement() -> None:
    tracker = RowEndTracker(0.0)
    assert tracker.update(3.0, 0.0, 1) == 3.0
    assert tracker.update(-5.0, 0.1, 1) == -5.0
    assert not tracker.holding


@pytest.mark.parametrize("sense", [1, -1])
def test_an_end_moving_back_with_the_travel_is_trusted(sense: int) -> None:
    tracker = RowEndTracker(1.0)
    for step in range(20):
        distance = 0.1 * step
        measured = sense * (2.0 - distance)
        assert tracker.update(measured, distance, sense) == measured
        assert not tracker.holding


@pytest.mark.parametrize("sense", [1, -1])
def test_a_jump_towards_ended_is_dead_reckoned_for_its_length(sense: int) -> None:
    tracker = RowEndTracker(1.0)
    tracker.update(sense * 1.0, 0.0, sense)
    # A post hidden beside the body: the end jumps 2.3 m towards "ended".
    jumped = sense * (1.0 - 0.1 - 2.3)
    assert tracker.update(jumped, 0.1, sense) == pytest.approx(sense * 0.9)
    assert tracker.holding
    # The measurement keeps moving back with the travel: the expected end is used ...
    assert tracker.update(jumped - sense * 1.0, 1.1, sense) == pytest.approx(sense * -0.1)
    assert tracker.holding
    # ... until the jump's length of travel is done: then the measurement is trusted.
    late = jumped - sense * 2.4
    assert tracker.update(late, 2.5, sense) == late
    assert not tracker.holding


@pytest.mark.parametrize("sense", [1, -1])
def test_a_jump_back_to_the_expected_end_is_trusted(sense: int) -> None:
    tracker = RowEndTracker(1.0)
    tracker.update(sense * 1.0, 0.0, sense)
    tracker.update(sense * -1.5, 0.1, sense)
    assert tracker.holding
    assert tracker.update(sense * 0.8, 0.2, sense) == sense * 0.8  # the post is seen again
    assert not tracker.holding


@pytest.mark.parametrize("sense", [1, -1])
def test_small_jumps_and_jumps_away_from_ended_are_trusted(sense: int) -> None:
    tracker = RowEndTracker(1.0)
    tracker.update(sense * 1.0, 0.0, sense)
    assert tracker.update(sense * 0.1, 0.0, sense) == sense * 0.1  # 0.9 m: within the bound
    assert tracker.update(sense * 4.0, 0.0, sense) == sense * 4.0  # a new plant farther on
    assert not tracker.holding


def test_reset_forgets_the_trusted_end() -> None:
    tracker = RowEndTracker(1.0)
    tracker.update(3.0, 0.0, 1)
    tracker.reset()
    assert tracker.update(-2.0, 0.0, 1) == -2.0
    assert not tracker.holding
