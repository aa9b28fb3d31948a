"""The perception board's line finder: sequential RANSAC on the merged LiDAR points.

All hypotheses are scored in one matrix product (points × hypotheses). Lines are then
taken greedily: the hypothesis with the most inliers among the points not yet used is
refined by total least squares (twice, re-gathering its inliers), its inliers are removed
and the remaining hypotheses' counts drop by the removed points. Total least squares
treats x and y alike, so a row seen at any angle (the robot turning up to ±90°) is fitted
as faithfully as one straight ahead. Each line is reported as the segment its inliers
cover: where the stems end within sensor range, the segment ends (row ends, long gaps).

A row is a dense run of stems. Inliers are split into runs wherever two consecutive ones
(along the line) lie more than ``sensor.line_max_gap`` apart over ground the LiDARs look
at (the stretch beside the body, which neither LiDAR sees, is no evidence of a gap); a run
counts only with at least two neighbouring stems, and the runs kept must still make a row
(length, stems). The first stems of all rows, collinear across the rows one row spacing
apart, are single-stem runs and form no line; a row with gaps keeps one line made of its
runs on both sides. Once the row-like runs make a row, a lone stem beyond a wide gap that
lies on their line (a vine between missing ones, a trellis end post, the last plant whose
neighbour the body hides) belongs to it again: it extends the row to where the stems really
end, so a lone stem never shortens a row into a false end of row.

The random pairs come from a table drawn once from the seeded generator, so the result
is a pure function of the points (a replayed cycle gives the same lines).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from firmware.config_schema import VehicleConfig
from tools.bench.scenario_schema import STREAM_LINE_FINDER, SensorConfig

COORDINATE_LIMIT_LOW = -20.48  # DBC range of FirstX/FirstY/LastX/LastY, m
COORDINATE_LIMIT_HIGH = 20.475
STEM_GAP = 0.06  # inliers closer than this along the line may be one stem's arc, m
LOCAL_WINDOW = 12  # half the hypotheses pair a point with one of its next scan neighbours
GAP_SAMPLES = 24  # points along a wide gap tested for being in a LiDAR's view
RUN_MIN_STEMS = 2  # a run between wide gaps is part of a row from two neighbouring stems on
SAME_LINE_SHARE = 0.8  # a hypothesis with this share of its inliers in a refused line is it

# Verdicts of a refit.
ACCEPTED = 0
REFUSED = 1  # too few inliers: nothing learnt
CLUTTER = 2  # one stem's arc or a short blob: its points are dropped
SPARSE = 3  # no row-like run of stems along the line: refused, its points kept


@dataclass(slots=True, frozen=True)
class LineSegment:
    """A fitted line in the robot frame; first point has the smaller x (SPEC §1)."""

    first_x: float
    first_y: float
    last_x: float
    last_y: float
    slope: float  # a of y = a·x + b, from the two points
    intercept: float  # b
    inliers: int


@dataclass(slots=True, frozen=True)
class LineFinderResult:
    left: LineSegment | None  # nearest line with b > 0
    right: LineSegment | None  # nearest line with b < 0
    line_count: int  # lines found in total
    point_count: int  # points the fit saw
    lines: tuple[LineSegment, ...]  # every line found, in the order found


class LineFinder:
    def __init__(self, sensor: SensorConfig, seed: int,
                 vehicle: VehicleConfig | None = None) -> None:
        """``vehicle`` places the LiDARs (at the body ends, as ``LidarRig`` does)."""
        self.threshold = sensor.line_inlier_threshold
        self.min_inliers = sensor.line_min_inliers
        self.max_lines = sensor.line_max_count
        self.min_length = sensor.line_min_length
        self.min_stems = sensor.line_min_stems
        self.max_gap = sensor.line_max_gap
        self.lone_gap = sensor.line_lone_stem_gap
        mount = 0.5 * (vehicle or VehicleConfig()).body_length + sensor.mount_offset
        # x and facing of the front and rear LiDAR, shaped (sensors, 1, 1) for _seen_gaps.
        self._mount_x = np.array([mount, -mount])[:, None, None]
        self._mount_facing = np.array([0.0, math.pi])[:, None, None]
        self._min_range = sensor.min_range
        self._range = sensor.range
        self._half_fov = 0.5 * sensor.fov
        self._fractions = (np.arange(GAP_SAMPLES) + 0.5) / GAP_SAMPLES
        rng = np.random.default_rng([seed, STREAM_LINE_FINDER])
        self._draws = rng.random((2, sensor.line_hypotheses))
        self._local = np.arange(sensor.line_hypotheses) % 2 == 0
        self._pair_cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._buffer_cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._across = np.zeros(2)  # reused direction buffers of the refit
        self._along = np.zeros(2)

    def find(self, points: np.ndarray) -> LineFinderResult:
        """Lines in ``points`` (robot frame, (N, 2)) and the left/right selection."""
        count = int(points.shape[0])
        if count < max(self.min_inliers, 2):
            return LineFinderResult(None, None, 0, count, ())
        first, second = self._pairs(count)
        start = points[first]
        direction = points[second] - start
        length = np.hypot(direction[:, 0], direction[:, 1])
        degenerate = length <= 1e-6  # two returns at one spot (points are never NaN)
        any_degenerate = bool(degenerate.any())
        if any_degenerate:
            length[degenerate] = np.inf  # a degenerate pair gets a zero normal ...
        # Hypothesis h as (nx, ny, c): point p is an inlier when |n·p − c| < threshold.
        hypotheses = np.empty((3, first.size), dtype=np.float32)
        np.divide(-direction[:, 1], length, out=hypotheses[0], casting="unsafe")
        np.divide(direction[:, 0], length, out=hypotheses[1], casting="unsafe")
        hypotheses[2] = hypotheses[0] * start[:, 0] + hypotheses[1] * start[:, 1]
        if any_degenerate:
            hypotheses[2, degenerate] = np.inf  # ... and an unreachable offset: no inliers
        augmented, moments = self._buffers(count)
        augmented[:, :2] = points
        residual = augmented @ hypotheses  # (N, H), float32 is plenty for a few cm
        np.abs(residual, out=residual)
        votes = np.less(residual, self.threshold, out=residual, casting="unsafe")  # 1 = inlier
        # Per-point moments: one product gives count, sums and second moments of a subset.
        moments[:, 1:3] = points
        np.multiply(points, points, out=moments[:, 3:5])
        np.multiply(points[:, 0], points[:, 1], out=moments[:, 5])
        remaining = np.ones(count, dtype=bool)
        counts = votes.sum(axis=0)
        lines: list[LineSegment] = []
        for _ in range(2 * self.max_lines):  # bounded: refused hypotheses also use a turn
            if len(lines) >= self.max_lines:
                break
            best = int(counts.argmax())
            if counts[best] < self.min_inliers:
                break
            members = (votes[:, best] > 0.0) & remaining
            segment, members, verdict = self._refine(points, moments, members, remaining)
            counts[best] = -1.0
            if verdict == CLUTTER:  # too short for a row (one stem's arc): drop its points
                remaining &= ~members
                counts -= members.astype(np.float32) @ votes
            elif verdict == SPARSE:
                # Stems strung out along a line (the row ends): the points stay for the rows
                # they belong to, but hypotheses that are this same line are spent.
                overlap = members.astype(np.float32) @ votes
                counts[overlap >= SAME_LINE_SHARE * counts] = -1.0
            if segment is None:
                continue
            lines.append(segment)
            remaining &= ~members
            counts -= members.astype(np.float32) @ votes
        left, right = _select(lines)
        return LineFinderResult(left, right, len(lines), count, tuple(lines))

    def _buffers(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-count work arrays with their constant column set: (x, y, −1) and moments."""
        cached = self._buffer_cache.get(count)
        if cached is None:
            augmented = np.empty((count, 3), dtype=np.float32)
            augmented[:, 2] = -1.0
            moments = np.empty((count, 6))
            moments[:, 0] = 1.0
            cached = self._buffer_cache[count] = (augmented, moments)  # bounded as _pairs
        return cached

    def _pairs(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        cached = self._pair_cache.get(count)
        if cached is not None:
            return cached
        first = (self._draws[0] * count).astype(np.intp)
        window = min(LOCAL_WINDOW, count - 1)
        local = (first + 1 + (self._draws[1] * window).astype(np.intp)) % count
        anywhere = (self._draws[1] * count).astype(np.intp)
        anywhere = np.where(anywhere == first, (first + 1) % count, anywhere)
        pairs = first, np.where(self._local, local, anywhere)
        self._pair_cache[count] = pairs  # bounded: count ≤ the LiDARs' beams
        return pairs

    def _refine(self, points: np.ndarray, moments: np.ndarray, members: np.ndarray,
                remaining: np.ndarray) -> tuple[LineSegment | None, np.ndarray, int]:
        """Total-least-squares refit, twice re-gathering inliers among unused points.

        Returns the segment (None when refused), its inliers and the verdict: CLUTTER (too
        short, or too few separate stems, to be a row: the caller drops the points), SPARSE
        (no run of stems long enough between gaps wider than ``line_max_gap``), REFUSED.
        """
        fit = self._fit(points, moments, members, remaining, gather=2)
        if fit is None:
            return None, members, REFUSED
        members, centre_x, centre_y, along_x, along_y = fit
        inliers = int(np.count_nonzero(members))
        if inliers < self.min_inliers:
            return None, members, REFUSED
        shift = centre_x * along_x + centre_y * along_y
        position = points[members] @ self._along - shift
        order = np.argsort(position, kind="stable")
        # A row has a few dozen inliers: plain floats beat numpy calls on lists this short.
        ordered = position[order].tolist()
        low, high = ordered[0], ordered[-1]
        if high - low < self.min_length:
            return None, members, CLUTTER
        steps = [after - before for before, after in itertools.pairwise(ordered)]
        # One near stem returns dozens of points; a row needs several separate stems.
        stem_gap = STEM_GAP
        if 1 + sum(step > stem_gap for step in steps) < self.min_stems:
            return None, members, CLUTTER
        max_gap = self.max_gap
        breaks = [index for index, step in enumerate(steps) if step > max_gap]
        if breaks:
            breaks = self._seen_gaps(ordered, breaks, shift, centre_x, centre_y,
                                     along_x, along_y)
        if breaks:
            kept = self._row_runs(ordered, steps, breaks)
            if not kept:
                return None, members, SPARSE
            if len(kept) <= len(breaks):  # some runs dropped (there are breaks + 1)
                members_before = members
                kept_order = order[kept[0][0]:kept[0][1]] if len(kept) == 1 else \
                    np.concatenate([order[run_start:run_stop] for run_start, run_stop in kept])
                indices = np.flatnonzero(members)[kept_order]
                members = np.zeros_like(members)
                members[indices] = True
                if indices.size < self.min_inliers:
                    return None, members, SPARSE
                # Refit on the row-like runs only (no re-gathering: that could bring
                # stems of other rows in).
                fit = self._fit(points, moments, members, remaining, gather=0)
                if fit is None:
                    return None, members, SPARSE
                members, centre_x, centre_y, along_x, along_y = fit
                # A lone stem between wide gaps (a vine between missing ones, an end post,
                # the last plant before the body hides its neighbour) is still part of the
                # row when it lies on the row's line: it extends the row, never makes one.
                lone = np.flatnonzero(members_before & ~members)
                if lone.size:
                    offset = centre_y * along_x - centre_x * along_y
                    distance = points[lone] @ self._across - offset
                    admitted = lone[np.abs(distance) < self.threshold]
                    if admitted.size:
                        members[admitted] = True
                        fit = self._fit(points, moments, members, remaining, gather=0)
                        if fit is None:
                            return None, members, SPARSE
                        members, centre_x, centre_y, along_x, along_y = fit
                inliers = int(np.count_nonzero(members))
                shift = centre_x * along_x + centre_y * along_y
                position = points[members] @ self._along - shift
                low, high = float(position.min()), float(position.max())
        ends = [(centre_x + along_x * low, centre_y + along_y * low),
                (centre_x + along_x * high, centre_y + along_y * high)]
        ends.sort()
        return _segment(ends[0], ends[1], inliers), members, ACCEPTED

    def _fit(self, points: np.ndarray, moments: np.ndarray, members: np.ndarray,
             remaining: np.ndarray, gather: int
             ) -> tuple[np.ndarray, float, float, float, float] | None:
        """Principal axis of ``members``, re-gathering inliers ``gather`` times.

        Returns (members, centre x, centre y, direction x, direction y), None when too few
        inliers remain. The direction is also left in ``self._along``.
        """
        along, across = self._along, self._across
        for _ in range(max(gather, 1)):
            total, sum_x, sum_y, sum_xx, sum_yy, sum_xy = (members @ moments).tolist()
            if total < self.min_inliers:
                return None
            centre_x, centre_y = sum_x / total, sum_y / total
            sxx = sum_xx - sum_x * centre_x
            syy = sum_yy - sum_y * centre_y
            sxy = sum_xy - sum_x * centre_y
            angle = 0.5 * math.atan2(2.0 * sxy, sxx - syy)  # principal axis of the inliers
            along_x, along_y = math.cos(angle), math.sin(angle)
            along[0], along[1] = along_x, along_y
            across[0], across[1] = -along_y, along_x
            if gather > 0:
                distance = points @ across
                distance -= centre_y * along_x - centre_x * along_y
                np.abs(distance, out=distance)
                members = (distance < self.threshold) & remaining
        return members, centre_x, centre_y, along_x, along_y

    def _seen_gaps(self, ordered: list[float], breaks: list[int], shift: float,
                   centre_x: float, centre_y: float, along_x: float, along_y: float
                   ) -> list[int]:
        """The wide gaps whose stretch in view of a LiDAR is still wider than the limit."""
        starts = np.array([ordered[index] + shift for index in breaks])
        widths = np.array([ordered[index + 1] + shift for index in breaks]) - starts
        # Sample points inside each gap, (gaps, samples), on the line in the robot frame.
        offsets = starts[:, None] + widths[:, None] * self._fractions[None, :]
        sample_x = offsets * along_x + (centre_x - shift * along_x)
        sample_y = offsets * along_y + (centre_y - shift * along_y)
        # Both LiDARs at once, (sensors, gaps, samples); elementwise the same operations.
        dx = sample_x[None, :, :] - self._mount_x
        distance = np.hypot(dx, sample_y[None, :, :])
        bearing = np.arctan2(sample_y[None, :, :], dx) - self._mount_facing
        bearing = np.abs(np.remainder(bearing + math.pi, math.tau) - math.pi)
        seen = ((distance >= self._min_range) & (distance <= self._range)
                & (bearing <= self._half_fov))
        # The share of samples seen by either (a count over GAP_SAMPLES, as a mean).
        visible = widths * (np.logical_or(seen[0], seen[1]).sum(axis=1) / GAP_SAMPLES)
        return [index for index, wide in zip(breaks, (visible > self.max_gap).tolist(),
                                             strict=True) if wide]

    def _row_runs(self, ordered: list[float], steps: list[float], breaks: list[int]
                  ) -> list[tuple[int, int]]:
        """The runs (start, stop) over ``ordered``, split at ``breaks``, that are row-like."""
        starts = [0] + [index + 1 for index in breaks]
        stops = [index + 1 for index in breaks] + [len(ordered)]
        stem_gap = STEM_GAP
        run_stems = [1 + sum(step > stem_gap for step in steps[start:stop - 1])
                     for start, stop in zip(starts, stops, strict=True)]
        row_like = [count >= RUN_MIN_STEMS for count in run_stems]
        if self.lone_gap > 0.0 and any(row_like):
            # Lone stems chained to a row-like run by gaps of at most lone_gap, both ways.
            for runs in (range(1, len(starts)), range(len(starts) - 2, -1, -1)):
                for run in runs:
                    neighbour = run - 1 if runs.step > 0 else run + 1
                    if row_like[run] or not row_like[neighbour]:
                        continue
                    near, far = (stops[neighbour] - 1, starts[run]) if runs.step > 0 \
                        else (starts[neighbour], stops[run] - 1)
                    row_like[run] = abs(ordered[near] - ordered[far]) <= self.lone_gap
        stems = 0
        low, high = math.inf, -math.inf
        kept = []
        for start, stop, count, keep in zip(starts, stops, run_stems, row_like, strict=True):
            if keep:
                kept.append((start, stop))
                stems += count
                low, high = min(low, ordered[start]), max(high, ordered[stop - 1])
        # The runs together must still make a row.
        if stems < self.min_stems or high - low < self.min_length:
            return []
        return kept


def _clip(value: float) -> float:
    return min(max(value, COORDINATE_LIMIT_LOW), COORDINATE_LIMIT_HIGH)


def _segment(first: tuple[float, float], last: tuple[float, float],
             inliers: int) -> LineSegment:
    first_x, first_y = _clip(first[0]), _clip(first[1])
    last_x, last_y = _clip(last[0]), _clip(last[1])
    run = last_x - first_x
    # A line exactly along y has no finite slope; a tiny run keeps sign and magnitude sane.
    slope = (last_y - first_y) / (run if run > 1e-12 else 1e-12)
    intercept = first_y - slope * first_x
    return LineSegment(first_x, first_y, last_x, last_y, slope, intercept, inliers)


def _select(lines: list[LineSegment]) -> tuple[LineSegment | None, LineSegment | None]:
    left: LineSegment | None = None
    right: LineSegment | None = None
    for line in lines:
        if line.intercept > 0.0:
            if left is None or line.intercept < left.intercept:
                left = line
        elif line.intercept < 0.0 and (right is None or line.intercept > right.intercept):
            right = line
    return left, right
