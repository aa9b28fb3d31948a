"""The runtime fuzzy steering controller: piecewise-linear interpolation in the table.

Each cell is split into two triangles along the diagonal the compiler chose (the one the
design's surface bends along), and the output is linear on each triangle: continuous,
exact at the nodes, and it follows the bends of min(mu_orientation, mu_position).

Pure Python on precomputed lists and floats: no numpy call and no scikit-fuzzy per
evaluation, nothing kept between calls. Inputs are clamped to the table (the outer terms are
shoulders, so the design itself saturates there); NaN gives (0.0, 0.0), a stop.
"""

from __future__ import annotations

import logging

import numpy as np

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_table import FuzzyTable

LOGGER = logging.getLogger(__name__)


class FuzzyController:
    """``controller(position, orientation) -> (left, right)`` wheel fractions in [-1, 1]."""

    __slots__ = ("_cells", "_left", "_main_diagonal", "_orientation_high", "_orientation_low",
                 "_orientation_scale", "_orientation_top", "_position_high", "_position_low",
                 "_position_scale", "_position_top", "_right", "_row", "design_key")

    def __init__(self, table: FuzzyTable) -> None:
        table.check()
        positions, orientations = table.position_axis, table.orientation_axis
        self._position_low = float(positions[0])
        self._position_high = float(positions[-1])
        self._orientation_low = float(orientations[0])
        self._orientation_high = float(orientations[-1])
        self._position_scale = (positions.size - 1) / (self._position_high - self._position_low)
        self._orientation_scale = ((orientations.size - 1)
                                   / (self._orientation_high - self._orientation_low))
        # Index of the last cell's lower corner: the top edge interpolates inside that cell.
        self._position_top = positions.size - 2
        self._orientation_top = orientations.size - 2
        self._row = positions.size
        # tolist(): the same Python floats and bools as float()/bool() per element, made in
        # C (a Python loop over 40,401 nodes took ~20 ms of `rowpilot run`'s start-up)
        self._left: list[float] = table.left.reshape(-1).astype(np.float64).tolist()
        self._right: list[float] = table.right.reshape(-1).astype(np.float64).tolist()
        self._cells = positions.size - 1
        self._main_diagonal: list[bool] = table.main_diagonal.reshape(-1).astype(bool).tolist()
        self.design_key = table.design_key

    def evaluate_into(self, position: float, orientation: float, out: list[float]) -> None:
        """Write (left, right) into ``out[0]``, ``out[1]`` (for a preallocated record)."""
        out[0], out[1] = self(position, orientation)

    def __call__(self, position: float, orientation: float) -> tuple[float, float]:
        if position != position or orientation != orientation:  # NaN: stop
            return 0.0, 0.0
        if position < self._position_low:
            position = self._position_low
        elif position > self._position_high:
            position = self._position_high
        if orientation < self._orientation_low:
            orientation = self._orientation_low
        elif orientation > self._orientation_high:
            orientation = self._orientation_high
        column_float = (position - self._position_low) * self._position_scale
        row_float = (orientation - self._orientation_low) * self._orientation_scale
        column = int(column_float)
        row = int(row_float)
        if column > self._position_top:
            column = self._position_top
        if row > self._orientation_top:
            row = self._orientation_top
        across = column_float - column
        up = row_float - row
        corner = row * self._row + column
        above = corner + self._row
        # Barycentric weights of the triangle (across, up) falls into, as corner offsets.
        if self._main_diagonal[row * self._cells + column]:
            if across >= up:  # below the diagonal: corner, corner + 1, above + 1
                first, second, third = corner, corner + 1, above + 1
                weight_second, weight_third = across - up, up
            else:  # corner, above, above + 1
                first, second, third = corner, above, above + 1
                weight_second, weight_third = up - across, across
        elif across + up <= 1.0:  # corner, corner + 1, above
            first, second, third = corner, corner + 1, above
            weight_second, weight_third = across, up
        else:  # above + 1, above, corner + 1
            first, second, third = above + 1, above, corner + 1
            weight_second, weight_third = 1.0 - across, 1.0 - up
        values = self._left
        base = values[first]
        left = (base + (values[second] - base) * weight_second
                + (values[third] - base) * weight_third)
        values = self._right
        base = values[first]
        return left, (base + (values[second] - base) * weight_second
                      + (values[third] - base) * weight_third)


def load_fuzzy_controller(config: FuzzyConfig) -> FuzzyController:
    """The controller for ``config`` from the cache, or compiled (and cached) when new."""
    from firmware.fuzzy_compiler import load_or_compile_table

    table, source = load_or_compile_table(config)
    LOGGER.info("fuzzy table %s (%s, %d x %d, implication %s)", table.design_key[:12], source,
                table.orientation_axis.size, table.position_axis.size, config.implication)
    return FuzzyController(table)
