"""Fault detection and recovery: which inputs can be trusted this cycle.

Pure logic fed once per control cycle with ages, flags and counters from the drivers. Every
active fault commands (0, 0) in the cycle it is detected (the runtime checks ``active``).

Recovery, as documented in the README:
- perception timeout / perception fault (SensorState FAULT or a stale cycle): clear after
  ``recovery_cycles`` healthy complete cycles in a row; the navigation core then re-enters
  INITIAL (re-entry rule) — signalled by ``restart_core``.
- motor timeout: clears when WHEEL_STATUS is fresh again; the core re-enters INITIAL.
- bus errors, bad frames: clear after a whole window under the limit; the core re-enters.
- operator timeout: the supervisor pauses; clears with the next OPERATOR_COMMAND.
- motor fault, stop timeout, navigation give-up, loop overrun: latched until RESET.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntFlag

from firmware.config_schema import LoopConfig, TimeoutsConfig


class Fault(IntFlag):
    """CONTROLLER_STATUS `Faults` bits (512 is rowpilot's extension of the spare bits)."""

    NONE = 0
    PERCEPTION_TIMEOUT = 1
    PERCEPTION_FAULT = 2
    MOTOR_TIMEOUT = 4
    MOTOR_FAULT = 8
    STOP_TIMEOUT = 16
    LOOP_OVERRUN = 32
    BUS_ERROR = 64
    BAD_FRAMES = 128
    OPERATOR_TIMEOUT = 256
    NAVIGATION_GIVE_UP = 512


LATCHED_FAULTS = Fault.MOTOR_FAULT | Fault.STOP_TIMEOUT | Fault.LOOP_OVERRUN | Fault.NAVIGATION_GIVE_UP
# Faults after which the navigation core restarts from INITIAL once they clear.
RESTARTING_FAULTS = (Fault.PERCEPTION_TIMEOUT | Fault.PERCEPTION_FAULT | Fault.MOTOR_TIMEOUT
                     | Fault.BUS_ERROR | Fault.BAD_FRAMES)

SENSOR_STATE_DEGRADED = 1
SENSOR_STATE_FAULT = 2


class _FaultValues(dict[int, Fault]):
    """Plain int -> Fault, each combination made once, the first time it occurs.

    Plain ints on the hot path: IntFlag arithmetic costs a Python call per operator, and so
    does Fault(value); publishing a value is one dict lookup. Made on demand: all 1,024
    combinations up front took ~10-20 ms of `rowpilot run`'s start-up.
    """

    def __missing__(self, value: int) -> Fault:
        fault = self[value] = Fault(value)
        return fault


_FAULT_VALUES = _FaultValues({int(fault): fault for fault in (Fault.NONE, *Fault)})
_PERCEPTION_TIMEOUT = int(Fault.PERCEPTION_TIMEOUT)
_PERCEPTION_FAULT = int(Fault.PERCEPTION_FAULT)
_PERCEPTION_BITS = _PERCEPTION_TIMEOUT | _PERCEPTION_FAULT
_MOTOR_TIMEOUT = int(Fault.MOTOR_TIMEOUT)
_MOTOR_FAULT = int(Fault.MOTOR_FAULT)
_LOOP_OVERRUN = int(Fault.LOOP_OVERRUN)
_BUS_ERROR = int(Fault.BUS_ERROR)
_BAD_FRAMES = int(Fault.BAD_FRAMES)
_OPERATOR_TIMEOUT = int(Fault.OPERATOR_TIMEOUT)
_LATCHED = int(LATCHED_FAULTS)
_RESTARTING = int(RESTARTING_FAULTS)


@dataclass(slots=True)
class FaultInputs:
    """Filled by the runtime each cycle (preallocated, mutated in place)."""

    perception_age: float = float("inf")
    new_perception_cycle: bool = False
    sensor_state: int = 3
    latency_ms: float = 0.0
    motor_status_age: float = float("inf")
    motor_fault: bool = False
    operator_age: float = float("inf")
    loop_lagging: bool = False
    rejected_frames_total: int = 0
    bus_errors_total: int = 0


class _WindowCounter:
    """Counts increments of a running total over tumbling windows of fixed length."""

    __slots__ = ("_base", "_limit", "_start", "_window", "over")

    def __init__(self, window_s: float, limit: int) -> None:
        self._window = window_s
        self._limit = limit
        self._start = float("-inf")
        self._base = 0
        self.over = False

    def update(self, total: int, now: float) -> bool:
        if now - self._start >= self._window:
            # A whole window under the limit clears the condition.
            if total - self._base <= self._limit:
                self.over = False
            self._start = now
            self._base = total
        if total - self._base > self._limit:
            self.over = True
        return self.over


class FaultMonitor:
    def __init__(self, timeouts: TimeoutsConfig, loop: LoopConfig) -> None:
        self._timeouts = timeouts
        self._lag_fault_cycles = loop.lag_fault_cycles
        self._bad_frames = _WindowCounter(timeouts.bad_frame_window_s, timeouts.bad_frame_limit)
        self._bus_errors = _WindowCounter(timeouts.bad_frame_window_s, timeouts.bus_error_limit)
        self._healthy_cycles = 0
        self._lag_cycles = 0
        self.active = Fault.NONE
        self.raised = Fault.NONE  # bits that became active in the last update (log once)
        self.cleared = Fault.NONE  # bits that cleared in the last update
        self.restart_core = False  # a restarting fault cleared and nothing else is active
        self.speed_scale_degraded = False

    def update(self, inputs: FaultInputs, now: float) -> Fault:
        timeouts = self._timeouts
        previous = int(self.active)
        faults = previous & _LATCHED

        # Perception: a timeout, or a stale or faulty cycle, holds until N healthy cycles.
        perception_bad = 0
        if inputs.perception_age > timeouts.perception_s:
            perception_bad |= _PERCEPTION_TIMEOUT
        if inputs.new_perception_cycle:
            if (inputs.sensor_state == SENSOR_STATE_FAULT
                    or inputs.latency_ms > timeouts.perception_latency_max_ms):
                perception_bad |= _PERCEPTION_FAULT
                self._healthy_cycles = 0
            elif not perception_bad:
                self._healthy_cycles += 1
        if perception_bad & _PERCEPTION_TIMEOUT:
            self._healthy_cycles = 0
        held = previous & _PERCEPTION_BITS
        if held and self._healthy_cycles < timeouts.recovery_cycles:
            perception_bad |= held
        faults |= perception_bad
        self.speed_scale_degraded = inputs.sensor_state == SENSOR_STATE_DEGRADED

        if inputs.motor_status_age > timeouts.motor_status_s:
            faults |= _MOTOR_TIMEOUT
        if inputs.motor_fault:
            faults |= _MOTOR_FAULT
        self._lag_cycles = self._lag_cycles + 1 if inputs.loop_lagging else 0
        if self._lag_cycles >= self._lag_fault_cycles:
            faults |= _LOOP_OVERRUN
        if self._bad_frames.update(inputs.rejected_frames_total, now):
            faults |= _BAD_FRAMES
        if self._bus_errors.update(inputs.bus_errors_total, now):
            faults |= _BUS_ERROR
        if timeouts.operator_keepalive_s > 0.0 and inputs.operator_age > timeouts.operator_keepalive_s:
            faults |= _OPERATOR_TIMEOUT

        values = _FAULT_VALUES
        cleared = previous & ~faults
        self.active = values[faults]
        self.raised = values[faults & ~previous]
        self.cleared = values[cleared]
        self.restart_core = bool(cleared & _RESTARTING) and not (faults & _RESTARTING)
        return self.active

    def latch(self, fault: Fault) -> None:
        """A latched fault found after ``update`` in the same cycle (the state machine's)."""
        self.raised |= fault & ~self.active
        self.active |= fault

    def reset(self) -> None:
        """Operator RESET: clear latched faults (live conditions come back next update)."""
        self.active &= ~LATCHED_FAULTS
        self._lag_cycles = 0
