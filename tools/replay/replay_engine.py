"""Replay recorded inputs through the real runtime in lockstep, in simulated time.

t0 is the timestamp of the first input frame (any ID we consume). Cycle k runs at
t0 + k·period, first handing the runtime every input frame stamped at or before that
time, then stepping it; the frames it sends carry that time (SPEC §2a). Frames on IDs
the controller does not consume are ignored (counted); recorded controller frames
(WHEEL_COMMAND, CONTROLLER_STATUS) are kept apart as the recording's outputs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import NamedTuple

import can

from firmware.config_schema import RuntimeConfig
from firmware.fault_monitor import Fault
from firmware.nav_state import NavState
from firmware.runtime import NullPort, Runtime
from firmware.supervisor import SupervisorState
from firmware.time_base import MICROSECONDS, cycle_time_us, to_microseconds
from tools.replay.collector_pause import collector_paused

WHEEL_COMMAND_ID = 0x200
CONTROLLER_STATUS_ID = 0x300
OUTPUT_IDS = (WHEEL_COMMAND_ID, CONTROLLER_STATUS_ID)
OUTPUT_ID_SET = frozenset(OUTPUT_IDS)


class OutputFrame(NamedTuple):
    """One controller frame (sent by the replay or recorded). A named tuple, not a frozen
    dataclass: a replay of a million-frame recording makes about as many, and a frozen
    dataclass's ``__init__`` (``object.__setattr__`` per field) costs 0.6 µs against 0.3 µs."""

    time_us: int
    frame_id: int
    data: bytes


@dataclass(slots=True)
class ReplayResult:
    outputs: list[OutputFrame] = field(default_factory=list)
    recorded_outputs: list[OutputFrame] = field(default_factory=list)
    transitions: list[tuple[float, str, str]] = field(default_factory=list)  # (t, from, to)
    supervisor_changes: list[tuple[float, str, str]] = field(default_factory=list)
    faults_raised: list[tuple[float, str]] = field(default_factory=list)
    rejects: dict[str, dict[str, int]] = field(default_factory=dict)
    dropped_cycles: int = 0
    input_frames: int = 0
    ignored_frames: int = 0
    cycles: int = 0
    start_time: float = 0.0
    end_time: float = 0.0


class ReplayEngine:
    def __init__(self, config: RuntimeConfig, autostart: bool = False,
                 progress: Callable[[float, int], None] | None = None) -> None:
        if autostart and not config.supervisor.autostart:
            import dataclasses

            config = dataclasses.replace(
                config, supervisor=dataclasses.replace(config.supervisor, autostart=True))
        self.config = config
        self.result = ReplayResult()
        self._pending: list[can.Message] = []
        self._sent: list[can.Message] = []
        self.runtime = Runtime(config, NullPort(self._sent.append))
        self._input_ids = frozenset(Runtime.receive_ids())
        # Made once by the runtime and never replaced; _cycle reads their state each cycle.
        self._navigation = self.runtime.navigation
        self._supervisor = self.runtime.supervisor
        self._faults = self.runtime.faults
        self._progress = progress

    def run(self, frames: Iterable[can.Message]) -> ReplayResult:
        with collector_paused():
            return self._run(frames)

    def _run(self, frames: Iterable[can.Message]) -> ReplayResult:
        # Runs once per frame (a million in a long recording): what the loop reads is bound
        # to locals, and the per-cycle work is in _cycle.
        result = self.result
        rate = self.config.loop.rate_hz
        input_ids = self._input_ids
        record_output = result.recorded_outputs.append
        hold = self._pending.append
        progress = self._progress
        start_us: int | None = None
        index = 0
        cycle_us = 0
        next_progress = 0
        for message in frames:
            frame_id = message.arbitration_id
            if message.is_error_frame:
                continue
            if frame_id in OUTPUT_ID_SET and not message.is_extended_id:
                record_output(OutputFrame(to_microseconds(message.timestamp), frame_id,
                                          bytes(message.data)))
                continue
            if frame_id not in input_ids:
                result.ignored_frames += 1
                continue
            stamp_us = to_microseconds(message.timestamp)
            if start_us is None:
                start_us = cycle_us = stamp_us
                result.start_time = stamp_us / MICROSECONDS
            # Run every cycle that lies before this frame: they cannot consume it.
            while cycle_us < stamp_us:
                self._cycle(cycle_us)
                index += 1
                cycle_us = cycle_time_us(start_us, index, rate)
            hold(message)
            result.input_frames += 1
            if progress is not None and result.input_frames >= next_progress:
                progress(cycle_us / MICROSECONDS, result.input_frames)
                next_progress += 100_000
        if start_us is not None:
            self._cycle(cycle_us)  # the cycle that consumes the last frames
        result.end_time = cycle_us / MICROSECONDS
        self._collect_rejects()
        return result

    def _cycle(self, time_us: int) -> None:
        now = time_us / MICROSECONDS
        runtime = self.runtime
        navigation = self._navigation
        supervisor = self._supervisor
        state_before = navigation.output.state
        supervisor_before = supervisor.state  # operator frames apply on receive
        pending = self._pending
        if pending:
            receive = runtime.receive
            for message in pending:
                receive(message, now)
            pending.clear()
        runtime.step(now)
        result = self.result
        result.cycles += 1
        sent = self._sent
        if sent:
            record_output = result.outputs.append
            for message in sent:
                record_output(OutputFrame(time_us, message.arbitration_id, bytes(message.data)))
            sent.clear()
        state = navigation.output.state
        if state is not state_before:
            result.transitions.append((now, NavState(state_before).name, NavState(state).name))
        if supervisor.state is not supervisor_before:
            result.supervisor_changes.append(
                (now, SupervisorState(supervisor_before).name,
                 SupervisorState(supervisor.state).name))
        raised = self._faults.raised
        if raised:
            for fault in Fault:
                if fault and fault in raised:
                    result.faults_raised.append((now, fault.name or "?"))

    def _collect_rejects(self) -> None:
        runtime = self.runtime
        rejects: dict[str, dict[str, int]] = {}
        for owner in (runtime.perception, runtime.motor, runtime.operator):
            for state in owner.states.values():
                counts = {name: count for name, count in state.rejects_by_name().items() if count}
                if counts:
                    rejects[state.name] = counts
        self.result.rejects = rejects
        self.result.dropped_cycles = runtime.perception.dropped_cycles
