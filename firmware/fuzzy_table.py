"""The compiled fuzzy controller: wheel outputs sampled on a regular grid of both inputs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Bump when the table layout or the way it is computed changes: old cache files then miss.
TABLE_FORMAT_VERSION = 2


@dataclass(slots=True, frozen=True)
class FuzzyTable:
    """Outputs ``left[i, j]``, ``right[i, j]`` at orientation ``i`` and position ``j``.

    Both axes are uniform (``linspace``) from the first to the last peak of their terms.
    Each cell is interpolated on two triangles; ``main_diagonal[i, j]`` is True when cell
    (i, j) is split along its corners (i, j)-(i+1, j+1), False for (i, j+1)-(i+1, j).
    """

    position_axis: np.ndarray
    orientation_axis: np.ndarray
    left: np.ndarray
    right: np.ndarray
    main_diagonal: np.ndarray
    design_key: str

    def check(self) -> None:
        """Raise ValueError unless the arrays form a usable table (used on cache reads)."""
        for name in ("position_axis", "orientation_axis"):
            axis = getattr(self, name)
            if axis.ndim != 1 or axis.size < 2 or not np.all(np.isfinite(axis)):
                raise ValueError(f"{name}: expected a finite axis of at least two points")
            steps = np.diff(axis)
            if not np.all(steps > 0) or not np.allclose(steps, steps[0], rtol=1e-9, atol=0.0):
                raise ValueError(f"{name}: the axis is not uniform and increasing")
        shape = (self.orientation_axis.size, self.position_axis.size)
        for name in ("left", "right"):
            values = getattr(self, name)
            if values.shape != shape:
                raise ValueError(f"{name}: shape {values.shape}, expected {shape}")
            if not np.all(np.isfinite(values)) or np.any(np.abs(values) > 1.0 + 1e-9):
                raise ValueError(f"{name}: values must be finite and within [-1, 1]")
        cells = (shape[0] - 1, shape[1] - 1)
        if self.main_diagonal.shape != cells or self.main_diagonal.dtype != np.bool_:
            raise ValueError(f"main_diagonal: expected booleans of shape {cells}")
