"""Runtime controller: interpolation on the split cells, clamping, NaN, no retained allocations."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from fuzzy_test_support import SMALL

from firmware.fuzzy_compiler import compile_table
from firmware.fuzzy_controller import FuzzyController
from firmware.fuzzy_table import FuzzyTable


@pytest.fixture(scope="module")
def controller() -> FuzzyController:
    return FuzzyController(compile_table(SMALL))


def test_grid_nodes_are_reproduced_exactly() -> None:
    table = compile_table(SMALL)
    controller = FuzzyController(table)
    for row, column in [(0, 0), (3, 17), (40, 40), (20, 20), (40, 0), (0, 40)]:
        left, right = controller(float(table.position_axis[column]),
                                 float(table.orientation_axis[row]))
        assert left == pytest.approx(table.left[row, column], abs=1e-12)
        assert right == pytest.approx(table.right[row, column], abs=1e-12)


def test_linear_between_nodes() -> None:
    # Rows are orientation, columns position: value = (10 * row + column) / 100.
    axis = np.linspace(0.0, 1.0, 3)
    left = np.array([[0.0, 0.01, 0.02], [0.10, 0.11, 0.12], [0.20, 0.21, 0.22]])
    diagonals = np.array([[True, False], [False, True]])
    controller = FuzzyController(FuzzyTable(axis, axis, left, -left, diagonals, "test"))
    assert controller(0.1, 0.4)[0] == pytest.approx(0.082)
    assert controller(0.1, 0.4)[1] == pytest.approx(-0.082)
    assert controller(0.75, 0.25)[0] == pytest.approx(0.065)
    assert controller(1.0, 1.0)[0] == pytest.approx(0.22)


@pytest.mark.parametrize("main", [True, False])
def test_cells_split_along_the_chosen_diagonal(main: bool) -> None:
    # A ridge |u - v| (main) or |u + v - 1| (anti) is reproduced exactly by the matching split.
    axis = np.array([0.0, 1.0])
    values = np.array([[0.0, 1.0], [1.0, 0.0]]) if main else np.array([[1.0, 0.0], [0.0, 1.0]])
    controller = FuzzyController(FuzzyTable(axis, axis, values, values,
                                            np.array([[main]]), "test"))
    for across, up in [(0.2, 0.7), (0.6, 0.1), (0.5, 0.5), (0.9, 0.95)]:
        expected = abs(across - up) if main else abs(across + up - 1.0)
        assert controller(across, up)[0] == pytest.approx(expected)


def test_inputs_are_clamped_to_the_table(controller: FuzzyController) -> None:
    edge = math.pi / 6
    assert controller(-5.0, -1.0) == controller(-1.0, -edge)
    assert controller(7.0, 0.0) == controller(1.0, 0.0)
    assert controller(0.2, 3.0) == controller(0.2, edge)
    assert controller(math.inf, -math.inf) == controller(1.0, -edge)


def test_nan_input_stops(controller: FuzzyController) -> None:
    assert controller(math.nan, 0.0) == (0.0, 0.0)
    assert controller(0.0, math.nan) == (0.0, 0.0)
    out = [0.5, 0.5]
    controller.evaluate_into(math.nan, math.nan, out)
    assert out == [0.0, 0.0]


def test_evaluate_into_matches_call(controller: FuzzyController) -> None:
    out = [0.0, 0.0]
    controller.evaluate_into(0.31, -0.12, out)
    assert tuple(out) == controller(0.31, -0.12)
    assert all(type(value) is float for value in out)


def test_no_retained_allocations(controller: FuzzyController) -> None:
    out = [0.0, 0.0]
    inputs = [(math.sin(index) * 1.2, math.cos(index) * 0.6) for index in range(1000)]
    for position, orientation in inputs:  # warm-up
        controller.evaluate_into(position, orientation, out)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        for _ in range(10):
            for position, orientation in inputs:
                controller.evaluate_into(position, orientation, out)
                controller(position, orientation)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    grown = [stat for stat in after.compare_to(before, "filename")
             if "fuzzy_controller" in str(stat.traceback) and stat.count_diff > 0]
    assert grown == []


def test_table_is_checked() -> None:
    axis = np.linspace(0.0, 1.0, 3)
    cells = np.ones((2, 2), dtype=bool)
    with pytest.raises(ValueError, match="shape"):
        FuzzyController(FuzzyTable(axis, axis, np.zeros((2, 3)), np.zeros((3, 3)), cells, "x"))
    with pytest.raises(ValueError, match="within"):
        FuzzyController(FuzzyTable(axis, axis, np.full((3, 3), np.nan), np.zeros((3, 3)), cells,
                                   "x"))
    with pytest.raises(ValueError, match="main_diagonal"):
        FuzzyController(FuzzyTable(axis, axis, np.zeros((3, 3)), np.zeros((3, 3)),
                                   np.zeros((3, 3), dtype=bool), "x"))
