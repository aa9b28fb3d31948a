"""The runtime fuzzy steering controller: bilinear interpolation in the compiled table.

Pure Python on precomputed lists and floats: no numpy call and no scikit-fuzzy per
evaluation, nothing kept between calls. Inputs are clamped to the table (the outer terms are
shoulders, so the design itself saturates there); NaN gives (0.0, 0.0), a stop.
"""

from __future__ import annotations

import logging

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_table import FuzzyTable

LOGGER = logging.getLogger(__name__)


class FuzzyController:
    """``controller(position, orientation) -> (left, right)`` wheel fractions in [-1, 1]."""

    __slots__ = ("_left", "_orientation_high", "_orientation_low", "_orientation_scale",
                 "_orientation_top", "_position_high", "_position_low", "_position_scale",
                 "_position_top", "_right", "_row", "design_key")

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
        self._left: list[float] = [float(value) for value in table.left.reshape(-1)]
        self._right: list[float] = [float(value) for value in table.right.reshape(-1)]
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
        values = self._left
        bottom = values[corner] + (values[corner + 1] - values[corner]) * across
        top = values[above] + (values[above + 1] - values[above]) * across
        left = bottom + (top - bottom) * up
        values = self._right
        bottom = values[corner] + (values[corner + 1] - values[corner]) * across
        top = values[above] + (values[above + 1] - values[above]) * across
        return left, bottom + (top - bottom) * up


def load_fuzzy_controller(config: FuzzyConfig) -> FuzzyController:
    """The controller for ``config`` from the cache, or compiled (and cached) when new."""
    from firmware.fuzzy_compiler import load_or_compile_table

    table, source = load_or_compile_table(config)
    LOGGER.info("fuzzy table %s (%s, %d x %d, implication %s)", table.design_key[:12], source,
                table.orientation_axis.size, table.position_axis.size, config.implication)
    return FuzzyController(table)
