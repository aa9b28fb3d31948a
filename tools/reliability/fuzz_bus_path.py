"""The fuzzed stream over a real python-can ``virtual`` bus into ``BusPort`` and
``Runtime.cycle`` — the service's own receive path (software ID filter, error frames
counted by the port, the drain limit), judged in aggregate against the validator.

Frames are sent on a second bus of the channel; the runtime runs a cycle at every 10 ms
boundary of the stream's timestamps, so about 20 frames wait per cycle (under the 64 of
``loop.max_frames_per_cycle``). Error frames never reach a driver (the port counts them),
so the validator's verdicts on them are left out of the expected counts.
"""

from __future__ import annotations

import itertools
import traceback
from dataclasses import dataclass, field

import can

from drivers.can_bus import BusPort
from firmware.config_schema import BusConfig, RuntimeConfig
from firmware.runtime import Runtime
from tools.reliability.reference_validator import FrameVerdict, Verdict

_channels = itertools.count()
REJECT_NAMES = ("WRONG_FRAME_TYPE", "BAD_DLC", "BAD_CRC", "REPEATED_COUNTER", "OUT_OF_RANGE")


def _fixed_steering(_position: float, _orientation: float) -> tuple[float, float]:
    return 0.5, 0.5


@dataclass(slots=True)
class BusReport:
    frames_sent: int = 0
    accepted: dict[str, int] = field(default_factory=dict)
    validator_accepted: dict[str, int] = field(default_factory=dict)
    rejects: dict[str, dict[str, int]] = field(default_factory=dict)
    validator_rejects: dict[str, dict[str, int]] = field(default_factory=dict)
    cycles: int = 0
    validator_cycles: int = 0
    error_frames: int = 0  # counted by the port
    error_frames_sent: int = 0
    filtered_frames: int = 0  # foreign IDs dropped by the port's software filter
    runtime_cycles: int = 0
    max_frames_per_cycle: int = 0
    exceptions: int = 0
    first_exception: str = ""

    @property
    def agrees(self) -> bool:
        return (not self.exceptions and self.accepted == self.validator_accepted
                and self.rejects == self.validator_rejects
                and self.cycles == self.validator_cycles
                and self.error_frames == self.error_frames_sent)


class BusPath:
    def __init__(self, config: RuntimeConfig) -> None:
        channel = f"rowpilot-fuzz-bus-{next(_channels)}"
        bus_config = BusConfig(interface="virtual", channel=channel)
        self.port = BusPort.from_config(bus_config, Runtime.receive_ids())
        self.runtime = Runtime(config, self.port, steering=_fixed_steering)
        self.sender = can.Bus(interface="virtual", channel=channel, ignore_config=True)
        self.report = BusReport()
        self.period = self.runtime.period
        self.next_cycle = 0.0
        self._received = 0
        for owner in (self.runtime.perception, self.runtime.motor, self.runtime.operator):
            for state in owner.states.values():
                self.report.validator_accepted[state.name] = 0
                self.report.validator_rejects[state.name] = {}

    def _cycle(self, now: float) -> None:
        try:
            self.runtime.cycle(now)
        except Exception as error:  # a finding: counted and reported, never raised
            self._record(error)
        handled = self.runtime.frames_received - self._received
        self._received = self.runtime.frames_received
        self.report.max_frames_per_cycle = max(self.report.max_frames_per_cycle, handled)
        self.report.runtime_cycles += 1

    def _record(self, error: BaseException) -> None:
        self.report.exceptions += 1
        if not self.report.first_exception:
            self.report.first_exception = "".join(traceback.format_exception(error)).strip()

    def feed(self, message: can.Message, verdict: FrameVerdict) -> None:
        """Send one frame (before the runtime path restamps it); cycles as time passes."""
        while self.next_cycle < message.timestamp:
            self._cycle(self.next_cycle)
            self.next_cycle += self.period
        report = self.report
        try:
            self.sender.send(message)
        except Exception as error:  # a finding: counted and reported, never raised
            self._record(error)
            return
        report.frames_sent += 1
        if message.is_error_frame:
            report.error_frames_sent += 1
            return
        if verdict.verdict is Verdict.ACCEPTED:
            report.validator_accepted[verdict.name] += 1
        elif verdict.verdict is not Verdict.FOREIGN:
            counts = report.validator_rejects[verdict.name]
            counts[verdict.verdict.name] = counts.get(verdict.verdict.name, 0) + 1
        if verdict.completed_cycle:
            report.validator_cycles += 1

    def finish(self) -> BusReport:
        """Drain what is still queued, read the counters and close the buses."""
        pending = getattr(self.port.bus, "queue", None)  # the virtual bus's receive queue
        for _ in range(1_000):
            if pending is None or not pending.qsize():
                break
            self._cycle(self.next_cycle)
            self.next_cycle += self.period
        report = self.report
        runtime = self.runtime
        report.cycles = runtime.perception.snapshot.sequence
        report.error_frames = self.port.error_frames
        report.filtered_frames = self.port.filtered_frames
        for owner in (runtime.perception, runtime.motor, runtime.operator):
            for state in owner.states.values():
                report.accepted[state.name] = state.accepted
                report.rejects[state.name] = {reason: state.rejects_by_name()[reason]
                                              for reason in REJECT_NAMES
                                              if state.rejects_by_name()[reason]}
        report.validator_rejects = {
            name: {reason: counts[reason] for reason in REJECT_NAMES if reason in counts}
            for name, counts in report.validator_rejects.items()}
        self.sender.shutdown()
        self.port.close()
        return report
