"""The safety gate: the only way from a navigation decision to a WHEEL_COMMAND.

Every cycle the runtime passes the state machine's fractions through ``SafetyGate.apply``
and sends only the returned ``GateOutput``. The gate, in this order: rejects non-finite
values, forces (0, 0) unless the supervisor is running and in stop states, scales by the
maximum wheel speed and the speed scale, clamps, forces pure rotation (L = −R) in rotation
states and limits how fast a wheel speeds up or changes direction. A step towards zero
passes at once: a stop is never delayed (the motor driver ramps down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntFlag

from firmware.config_schema import GateConfig, VehicleConfig
from firmware.errors import ConfigError
from firmware.nav_state import Motion


class Intervention(IntFlag):
    NONE = 0
    CLAMPED = 1  # a fraction outside [−1, 1] or a speed scale outside [0, 1]
    SLEW_LIMITED = 2  # speed-up or direction change limited to max_acceleration·period
    NOT_RUNNING = 4  # supervisor not running: (0, 0), drive disabled
    FORCED_ROTATION = 8  # rotation state with L ≠ −R
    FORCED_STOP = 16  # stop state with a non-zero request
    NON_FINITE = 32  # NaN or inf in the request: (0, 0)


@dataclass(slots=True)
class GateOutput:
    left_mps: float = 0.0
    right_mps: float = 0.0
    enable: bool = False
    interventions: int = 0  # Intervention bits of this cycle


# Plain ints on the hot path: IntFlag arithmetic would create objects per cycle.
_CLAMPED = int(Intervention.CLAMPED)
_SLEW_LIMITED = int(Intervention.SLEW_LIMITED)
_NOT_RUNNING = int(Intervention.NOT_RUNNING)
_FORCED_ROTATION = int(Intervention.FORCED_ROTATION)
_FORCED_STOP = int(Intervention.FORCED_STOP)
_NON_FINITE = int(Intervention.NON_FINITE)
# Module globals: an enum member read from its class costs ~85 ns in Python 3.11.
_STOP = Motion.STOP
_ROTATION = Motion.ROTATION


class SafetyGate:
    __slots__ = ("_max_speed", "_output", "_previous_left", "_previous_right", "_step")

    def __init__(self, vehicle: VehicleConfig, gate: GateConfig, period_s: float) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ConfigError(f"safety gate: period must be a positive number of seconds, "
                              f"got {period_s!r}")
        self._max_speed = vehicle.max_wheel_speed
        self._step = gate.max_acceleration * period_s  # largest speed-up per cycle, m/s
        self._output = GateOutput()
        self._previous_left = 0.0
        self._previous_right = 0.0

    def reset(self) -> None:
        """Forget the last command (the wheels are known to be at rest)."""
        self._previous_left = 0.0
        self._previous_right = 0.0
        output = self._output
        output.left_mps = output.right_mps = 0.0
        output.enable = False
        output.interventions = 0

    def apply(self, left_fraction: float, right_fraction: float, motion: Motion,
              running: bool, speed_scale: float) -> GateOutput:
        flags = 0
        if not (math.isfinite(left_fraction) and math.isfinite(right_fraction)
                and math.isfinite(speed_scale)):
            flags |= _NON_FINITE
            left_fraction = right_fraction = 0.0
            speed_scale = 0.0
        if not running:
            if left_fraction != 0.0 or right_fraction != 0.0:
                flags |= _NOT_RUNNING
            left_fraction = right_fraction = 0.0
        elif motion == _STOP and (left_fraction != 0.0 or right_fraction != 0.0):
            flags |= _FORCED_STOP
            left_fraction = right_fraction = 0.0
        if speed_scale < 0.0 or speed_scale > 1.0:
            flags |= _CLAMPED
            speed_scale = 0.0 if speed_scale < 0.0 else 1.0
        if left_fraction > 1.0 or left_fraction < -1.0:
            flags |= _CLAMPED
            left_fraction = 1.0 if left_fraction > 0.0 else -1.0
        if right_fraction > 1.0 or right_fraction < -1.0:
            flags |= _CLAMPED
            right_fraction = 1.0 if right_fraction > 0.0 else -1.0
        scale = self._max_speed * speed_scale
        left = left_fraction * scale
        right = right_fraction * scale
        if motion == _ROTATION and left != -right:
            flags |= _FORCED_ROTATION
            magnitude = 0.5 * (abs(left) + abs(right))
            difference = right - left  # > 0: anticlockwise
            if difference > 0.0:
                left, right = -magnitude, magnitude
            elif difference < 0.0:
                left, right = magnitude, -magnitude
            else:
                left = right = 0.0
        limited_left = self._limit(left, self._previous_left)
        limited_right = self._limit(right, self._previous_right)
        if limited_left != left or limited_right != right:
            flags |= _SLEW_LIMITED
        if motion == _ROTATION:
            # The two wheels may have been limited differently: keep the smaller magnitude
            # (a reduction towards zero is always allowed) so that L = −R holds exactly.
            magnitude = min(abs(limited_left), abs(limited_right))
            if limited_left > 0.0 > limited_right:
                limited_left, limited_right = magnitude, -magnitude
            elif limited_left < 0.0 < limited_right:
                limited_left, limited_right = -magnitude, magnitude
            else:
                limited_left = limited_right = 0.0
        self._previous_left = limited_left
        self._previous_right = limited_right
        output = self._output
        output.left_mps = limited_left
        output.right_mps = limited_right
        output.enable = running
        output.interventions = flags
        return output

    def _limit(self, target: float, previous: float) -> float:
        """Slew limit away from zero; any step towards zero (or to zero) passes at once."""
        if target == 0.0:
            return 0.0
        if (target > 0.0) != (previous > 0.0) or previous == 0.0:
            # Direction change or start from rest: the way down to zero is free, the rise on
            # the new side is limited.
            step = self._step
            if target > step:
                return step
            if target < -step:
                return -step
            return target
        if abs(target) <= abs(previous):
            return target
        ceiling = abs(previous) + self._step
        if abs(target) <= ceiling:
            return target
        return ceiling if target > 0.0 else -ceiling
