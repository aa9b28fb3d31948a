"""The compiled table equals scikit-fuzzy's ControlSystemSimulation; product vs min design."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fuzzy_test_support import REFERENCE_POINTS, SMALL, default_table

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_compiler import compile_table
from firmware.fuzzy_controller import FuzzyController
from firmware.fuzzy_design import simulate_points

# scikit-fuzzy 0.5 calls np.maximum with a positional out argument.
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

# Largest min-vs-product difference over the shipped 201 x 201 grid, as documented in
# docs/perf/fuzzy.md (0.112); SPEC §4 / issue 3 expect "about 0.05-0.1 at worst".
DOCUMENTED_GRID_DIFFERENCE = 0.112


def test_table_nodes_equal_scikit_fuzzy_compute() -> None:
    table = compile_table(SMALL)
    generator = np.random.default_rng(7)
    rows = generator.integers(0, table.orientation_axis.size, 40)
    columns = generator.integers(0, table.position_axis.size, 40)
    points = np.column_stack([table.position_axis[columns], table.orientation_axis[rows]])
    expected = simulate_points(SMALL, points)
    np.testing.assert_allclose(table.left[rows, columns], expected[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(table.right[rows, columns], expected[:, 1], rtol=0, atol=1e-9)


def test_interpolated_controller_within_0_01_of_scikit_fuzzy() -> None:
    controller = FuzzyController(default_table("min"))
    generator = np.random.default_rng(11)
    points = np.column_stack([generator.uniform(-1.0, 1.0, 150),
                              generator.uniform(-math.pi / 6, math.pi / 6, 150)])
    expected = simulate_points(FuzzyConfig(), points)
    actual = np.array([controller(float(p), float(o)) for p, o in points])
    assert np.max(np.abs(actual - expected)) <= 0.01


@pytest.mark.parametrize("implication", ["product", "min"])
@pytest.mark.parametrize(("position", "orientation", "left", "right"), REFERENCE_POINTS)
def test_reference_points(implication: str, position: float, orientation: float,
                          left: float, right: float) -> None:
    # At every reference point a single rule fires fully, so clip and scale agree there.
    controller = FuzzyController(default_table(implication))
    actual_left, actual_right = controller(position, orientation)
    assert actual_left == pytest.approx(left, abs=0.01)
    assert actual_right == pytest.approx(right, abs=0.01)


def test_min_and_product_differ_by_the_documented_amount() -> None:
    clipped, scaled = default_table("min"), default_table("product")
    difference = max(float(np.max(np.abs(clipped.left - scaled.left))),
                     float(np.max(np.abs(clipped.right - scaled.right))))
    at_references = max(
        abs(a - b)
        for position, orientation, _, _ in REFERENCE_POINTS
        for a, b in zip(FuzzyController(clipped)(position, orientation),
                        FuzzyController(scaled)(position, orientation), strict=True))
    print(f"min vs product: {at_references:.2e} at the reference points, "
          f"{difference:.4f} at worst over the grid")
    assert at_references < 1e-9
    assert difference == pytest.approx(DOCUMENTED_GRID_DIFFERENCE, abs=0.002)
    assert 0.05 <= difference <= 0.12


def test_outputs_stay_within_the_wheel_range() -> None:
    for implication in ("min", "product"):
        table = default_table(implication)
        assert np.all(np.abs(table.left) <= 1.0) and np.all(np.abs(table.right) <= 1.0)


def test_other_term_counts_compile() -> None:
    config = FuzzyConfig(position_terms=["l", "c", "r"], position_peaks=[-1.0, 0.0, 1.0],
                         orientation_terms=["l", "r"], orientation_peaks=[-0.4, 0.4],
                         rules=[[["sf", "mf"], ["nf", "nf"], ["mf", "sf"]],
                                [["sb", "sf"], ["st", "st"], ["sf", "sb"]]],
                         grid_points=21, universe_points=101)
    table = compile_table(config)
    assert table.left.shape == (21, 21)
    points = np.array([[0.3, 0.1], [-0.7, -0.4]])
    expected = simulate_points(config, points)
    controller = FuzzyController(table)
    actual = np.array([controller(*point) for point in points])
    assert np.max(np.abs(actual - expected)) < 0.03
