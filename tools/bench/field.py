"""The simulated field: plant stems in rows, with jitter and gaps, indexed for range queries.

Row i is the line y = i·spacing for x in [0, length]. Stems are stored sorted by x so that
every spatial query (LiDAR, body contacts) is a ``searchsorted`` window on x followed by
a vectorised filter; a stem's index is its position in that order and never changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tools.bench.scenario_schema import FieldConfig


@dataclass(slots=True, frozen=True)
class Field:
    config: FieldConfig
    stem_x: np.ndarray  # (N,) float64, sorted ascending
    stem_y: np.ndarray  # (N,) float64
    row_index: np.ndarray  # (N,) int32, the row each stem belongs to
    stem_radius: float
    planted_per_row: int  # plant positions per row before gaps
    missing: int  # plants removed by gaps

    @classmethod
    def generate(cls, config: FieldConfig) -> Field:
        """The field of ``config``, a pure function of it (seeded by ``config.seed``)."""
        rng = np.random.default_rng(config.seed)
        per_row = int(np.floor(config.length / config.plant_spacing + 1e-9)) + 1
        nominal_x = np.arange(per_row, dtype=np.float64) * config.plant_spacing
        xs: list[np.ndarray] = []
        ys: list[np.ndarray] = []
        rows: list[np.ndarray] = []
        missing = 0
        # Jitter is clipped so that neighbouring stems never overlap or swap order.
        jitter_limit = max(0.0, 0.5 * config.plant_spacing - config.stem_radius)
        for row in range(config.rows):
            jitter = rng.standard_normal((2, per_row)) * config.plant_jitter
            np.clip(jitter, -jitter_limit, jitter_limit, out=jitter)
            keep = _gap_mask(rng, per_row, config.gap_probability, config.max_gap_plants)
            if config.end_posts:
                keep[0] = keep[-1] = True
            missing += per_row - int(keep.sum())
            xs.append((nominal_x + jitter[0])[keep])
            ys.append((row * config.spacing + jitter[1])[keep])
            rows.append(np.full(int(keep.sum()), row, dtype=np.int32))
        all_x = np.concatenate(xs) if xs else np.empty(0)
        all_y = np.concatenate(ys) if ys else np.empty(0)
        all_rows = np.concatenate(rows) if rows else np.empty(0, dtype=np.int32)
        order = np.argsort(all_x, kind="stable")
        return cls(
            config=config,
            stem_x=np.ascontiguousarray(all_x[order]),
            stem_y=np.ascontiguousarray(all_y[order]),
            row_index=np.ascontiguousarray(all_rows[order]),
            stem_radius=config.stem_radius,
            planted_per_row=per_row,
            missing=missing,
        )

    @classmethod
    def from_stems(cls, x: np.ndarray, y: np.ndarray, stem_radius: float,
                   rows: np.ndarray | None = None) -> Field:
        """A hand-made field (tests, imported maps); stems are re-sorted by x."""
        stem_x = np.asarray(x, dtype=np.float64)
        stem_y = np.asarray(y, dtype=np.float64)
        if stem_x.shape != stem_y.shape or stem_x.ndim != 1:
            raise ValueError("stem x and y must be 1-D arrays of the same length")
        row_index = (np.zeros(stem_x.size, dtype=np.int32) if rows is None
                     else np.asarray(rows, dtype=np.int32))
        order = np.argsort(stem_x, kind="stable")
        config = FieldConfig(stem_radius=stem_radius)
        return cls(config, np.ascontiguousarray(stem_x[order]),
                   np.ascontiguousarray(stem_y[order]), np.ascontiguousarray(row_index[order]),
                   stem_radius, 0, 0)

    @property
    def count(self) -> int:
        return int(self.stem_x.shape[0])

    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the rows plus the headland."""
        margin = self.config.headland
        y_max = (self.config.rows - 1) * self.config.spacing
        return (-margin, self.config.length + margin, -margin, y_max + margin)

    def window(self, x_low: float, x_high: float) -> slice:
        """The stems with x_low ≤ x ≤ x_high, as a slice of the sorted arrays."""
        start = int(np.searchsorted(self.stem_x, x_low, side="left"))
        stop = int(np.searchsorted(self.stem_x, x_high, side="right"))
        return slice(start, stop)

    def near(self, x: float, y: float, radius: float) -> np.ndarray:
        """Indices of the stems whose centre lies within ``radius`` of (x, y)."""
        part = self.window(x - radius, x + radius)
        dx = self.stem_x[part] - x
        dy = self.stem_y[part] - y
        inside = np.flatnonzero(dx * dx + dy * dy <= radius * radius)
        return inside + part.start

    def row_stems(self, row: int) -> np.ndarray:
        """Indices of the stems of one row, in increasing x."""
        return np.flatnonzero(self.row_index == row)


def _gap_mask(rng: np.random.Generator, count: int, probability: float,
              max_gap: int) -> np.ndarray:
    """True for plants that stand; each plant may start a run of 1..max_gap missing ones."""
    starts = rng.random(count)
    lengths = rng.integers(1, max_gap + 1, size=count)
    keep = np.ones(count, dtype=bool)
    if probability <= 0.0:
        return keep
    index = 0
    while index < count:
        if starts[index] < probability:
            keep[index:index + int(lengths[index])] = False
            # The plant after a gap stands, so no missing run is longer than max_gap.
            index += int(lengths[index]) + 1
        else:
            index += 1
    return keep
