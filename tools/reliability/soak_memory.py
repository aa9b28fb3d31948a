"""Memory figures of a soak: resident set size per simulated minute, tracemalloc windows.

Resident memory is ``VmRSS`` of ``/proc/self/status``: the whole process, so the real
runtime and its drivers, python-can's buses and the simulated world (field, robot, peers)
all count; the soak keeps no per-cycle record of its own (``tools.reliability.soak_run``).
The samples go into arrays allocated before the run, so the measurement does not grow.

tracemalloc (optional: it slows the traced part of the run about fivefold) covers the
last two windows of the run: it starts two window lengths before the end (not before the
warm-up's end) and is read one window before the end and at the end. Blocks first
allocated in the first window and still alive are one-time allocations (a buffer that
reached its final size, a record replaced in place); what the second window adds on top is
growth. Only the traces of the checked areas are kept from a snapshot, so the tables held
while the run goes on stay small (they are process memory too, and counted in VmRSS).
CPython's float free list makes a few blocks move between lines (a reused float keeps the
trace of the line that first allocated it), so small counts are noise; a leak of a few
bytes per control cycle is thousands of blocks or kilobytes per window.
"""

from __future__ import annotations

import gc
import tracemalloc
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
# Areas traced, by the file that allocated a block (innermost frame).
TRACED_AREAS: dict[str, tuple[Path, ...]] = {
    "firmware+drivers": (ROOT / "firmware", ROOT / "drivers"),
    "tools/bench": (ROOT / "tools" / "bench",),
}
KIB = 1024


def resident_kib() -> tuple[int, int]:
    """(VmRSS, RssAnon) of this process in KiB, from /proc/self/status."""
    rss = anonymous = 0
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])
            elif line.startswith("RssAnon:"):
                anonymous = int(line.split()[1])
    return rss, anonymous


@dataclass(slots=True)
class AreaGrowth:
    """Blocks and bytes retained in one area: from window 1 and added in window 2."""

    area: str
    first_blocks: int = 0
    first_bytes: int = 0
    second_blocks: int = 0
    second_bytes: int = 0
    top: list[str] = field(default_factory=list)  # largest growths of window 2, by line


def _area_filters(area: str) -> list[tracemalloc.Filter]:
    return [tracemalloc.Filter(True, str(folder / "*")) for folder in TRACED_AREAS[area]]


class MemoryTrack:
    """RSS every sample point, and the tracemalloc windows when ``trace`` is on."""

    def __init__(self, sample_count: int, trace: bool) -> None:
        self.sample_time = np.full(sample_count, np.nan)
        self.rss_kib = np.zeros(sample_count, dtype=np.int64)
        self.anonymous_kib = np.zeros(sample_count, dtype=np.int64)
        self.gc_objects = np.zeros(sample_count, dtype=np.int64)
        self.count = 0
        self.trace = trace
        self._snapshots: list[tracemalloc.Snapshot] = []
        self._started_tracing = False

    def sample(self, now: float) -> None:
        """One RSS sample at simulated time ``now`` (after a full collection, so that
        garbage waiting for the collector is not counted as held)."""
        if self.count >= self.sample_time.size:
            return
        gc.collect()
        index = self.count
        self.sample_time[index] = now
        self.rss_kib[index], self.anonymous_kib[index] = resident_kib()
        self.gc_objects[index] = len(gc.get_objects())
        self.count = index + 1

    def start_tracing(self) -> None:
        if self.trace and not tracemalloc.is_tracing():
            gc.collect()
            tracemalloc.start(1)
            self._started_tracing = True

    def snapshot(self) -> None:
        if self._started_tracing and tracemalloc.is_tracing():
            gc.collect()
            filters = [item for area in TRACED_AREAS for item in _area_filters(area)]
            self._snapshots.append(tracemalloc.take_snapshot().filter_traces(filters))

    def stop_tracing(self) -> None:
        if self._started_tracing and tracemalloc.is_tracing():
            tracemalloc.stop()

    def growth(self) -> list[AreaGrowth]:
        """Per area: retained after window 1, added by window 2 (empty without tracing)."""
        if len(self._snapshots) < 2:
            return []
        first, second = self._snapshots[0], self._snapshots[-1]
        result = []
        for area in TRACED_AREAS:
            filters = _area_filters(area)
            before = first.filter_traces(filters)
            after = second.filter_traces(filters)
            retained = before.statistics("filename")
            differences = after.compare_to(before, "lineno")
            growth = AreaGrowth(
                area,
                first_blocks=sum(stat.count for stat in retained),
                first_bytes=sum(stat.size for stat in retained),
                second_blocks=sum(difference.count_diff for difference in differences),
                second_bytes=sum(difference.size_diff for difference in differences))
            ranked = sorted(differences, key=lambda difference: -abs(difference.size_diff))
            growth.top = [_relative(str(difference)) for difference in ranked
                          if difference.count_diff or difference.size_diff][:5]
            result.append(growth)
        return result

    # -- figures ------------------------------------------------------------------------
    def series(self) -> list[tuple[float, int, int, int]]:
        """(simulated s, VmRSS KiB, RssAnon KiB, gc objects) of every sample taken."""
        return [(float(self.sample_time[index]), int(self.rss_kib[index]),
                 int(self.anonymous_kib[index]), int(self.gc_objects[index]))
                for index in range(self.count)]

    def index_at(self, time_s: float) -> int:
        """The first sample taken at or after ``time_s`` (the last one if none)."""
        taken = self.sample_time[:self.count]
        later = np.flatnonzero(taken >= time_s - 1e-9)
        return int(later[0]) if later.size else self.count - 1


def _relative(text: str) -> str:
    return text.replace(f"{ROOT}/", "")
