"""A dead-reckoned row end for the end-of-row guard (``navigation.end_of_row_max_jump``).

A real row end moves back by the robot's travel: at pass odometry ``d`` it is expected at
``trusted − sense × (d − d_trusted)``. A post hidden beside the body (between the LiDARs'
views) makes the measured end jump metres towards "ended" in one cycle. Such a jump (more
than ``max_jump`` beyond the expected end) is not believed at once: for at most the jump's
length of travel the guard reads the expected end; after that (or when the measurement
agrees again) the measurement is trusted. Pure, preallocated: floats only.
"""

from __future__ import annotations


class RowEndTracker:
    """One row's end coordinate along x: ``last_x`` forward, ``first_x`` backward."""

    __slots__ = ("_has_trusted", "_hold_until", "_holding", "_max_jump", "_trusted",
                 "_trusted_distance")

    def __init__(self, max_jump: float) -> None:
        self._max_jump = max_jump
        self.reset()

    def reset(self) -> None:
        """A new pass: nothing trusted yet."""
        self._has_trusted = False
        self._trusted = 0.0
        self._trusted_distance = 0.0
        self._holding = False
        self._hold_until = 0.0

    @property
    def holding(self) -> bool:
        """The last ``update`` returned the dead-reckoned end, not the measurement."""
        return self._holding

    def update(self, measured: float, distance: float, sense: int) -> float:
        """The row end the guard should use at pass odometry ``distance`` (m).

        ``sense`` is +1 driving forward (the end moves towards −x), −1 backward.
        ``max_jump`` ≤ 0 returns ``measured`` unchanged (off).
        """
        if self._max_jump <= 0.0:
            return measured
        if self._has_trusted:
            expected = self._trusted - sense * (distance - self._trusted_distance)
            jump = sense * (expected - measured)
            if self._holding:
                if distance < self._hold_until and jump > self._max_jump:
                    return expected
            elif jump > self._max_jump:
                # Hold the expected end for at most the jump's length of travel: a real end
                # that jumped would then be behind the body anyway.
                self._holding = True
                self._hold_until = distance + jump
                return expected
        self._holding = False
        self._has_trusted = True
        self._trusted = measured
        self._trusted_distance = distance
        return measured
