"""Shared compiled tables for the fuzzy tests (compiled once per test run, never cached on disk)."""

from __future__ import annotations

import functools
import math

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_compiler import compile_table
from firmware.fuzzy_table import FuzzyTable

# SPEC §4 reference points of the original (product implication): (position, orientation)
# -> (left, right). Position −1 is on the left line, orientation in rad.
REFERENCE_POINTS: list[tuple[float, float, float, float]] = [
    (0.0, 0.0, 0.889, 0.889),
    (-0.5, 0.0, 0.889, 0.666),
    (0.0, math.pi / 12, 0.333, 0.666),
    (0.0, math.pi / 6, -0.333, 0.333),
]

# Small design for tests where accuracy is not the point: (41 - 1) / 4 keeps peaks on nodes.
SMALL = FuzzyConfig(grid_points=41, universe_points=101)


@functools.cache
def default_table(implication: str = "min") -> FuzzyTable:
    """The shipped grid (the accuracy the benchmark reports), compiled in memory."""
    return compile_table(FuzzyConfig(implication=implication))
