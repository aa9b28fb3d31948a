"""Feeds a fuzzed frame stream through the drivers, the runtime and the replay, and judges
every decision against the independent :class:`ReferenceValidator`.

One pass over the stream drives four paths at once:
- ``drivers``: a fresh PerceptionBoard, MotorDriver and OperatorLink, every frame to all
  three (each must ignore the others' IDs);
- ``runtime``: ``Runtime.receive(message, cycle_time)`` and ``Runtime.step`` at 100 Hz on a
  ``NullPort`` (the replay's lockstep: a frame is consumed by the first cycle at or after
  its timestamp);
- ``bus``: sent on a python-can ``virtual`` bus into ``BusPort`` and ``Runtime.cycle`` (the
  service's receive path; ``tools.reliability.fuzz_bus_path``), judged in aggregate;
- the stream is also written to a candump log (``CandumpWriter``); ``replay`` then reads it
  back with the replay's ``LogSource`` and runs ``ReplayEngine`` (what ``rowpilot replay``
  runs), judged in aggregate against a second validator over the frames as read back.

Per frame: the driver's decision (accepted, ignored, rejected with which reason) is read
from its ``MessageState`` and compared with the validator's. A *false accept* (driver
accepted, validator rejected) is a safety failure; a *false reject* (the reverse) and a
*reason difference* (both rejected, another reason) are counted and explained.
"""

from __future__ import annotations

import logging
import time
import traceback
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import can
from cantools.database import Database

from drivers.can_database import load_database
from drivers.candump_log import CandumpWriter
from drivers.message_state import MessageState, RejectReason
from drivers.motor_driver import MotorDriver
from drivers.operator_link import OperatorLink
from drivers.perception_board import LineModel, PerceptionBoard
from firmware.config_schema import RuntimeConfig
from firmware.runtime import NullPort, Runtime
from tools.reliability.frame_fuzzer import FrameFuzzer, FuzzFrame, FuzzKind
from tools.reliability.fuzz_bus_path import BusPath, BusReport
from tools.reliability.reference_validator import FrameVerdict, ReferenceValidator, Verdict
from tools.replay.log_input import LogSource
from tools.replay.replay_engine import ReplayEngine

ACCEPTED = "ACCEPTED"
IGNORED = "IGNORED"
REASONS: tuple[str, ...] = tuple(reason.name for reason in RejectReason
                                 if reason is not RejectReason.INCOMPLETE_CYCLE)
VALUE_TOLERANCE = 1e-9
MINIMUM_LINE_LENGTH = 0.1  # SPEC §1
PATHS = ("drivers", "runtime")


def _fixed_steering(_position: float, _orientation: float) -> tuple[float, float]:
    return 0.5, 0.5


@dataclass(slots=True)
class KindTally:
    generated: int = 0
    accepted: int = 0
    ignored: int = 0
    rejects: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REASONS, 0))
    exceptions: int = 0
    false_accepts: int = 0  # accepted by the driver, rejected by the validator: must be 0
    false_rejects: int = 0  # accepted by the validator, refused by the driver
    reason_differences: int = 0


@dataclass(slots=True)
class PathReport:
    name: str
    kinds: dict[str, KindTally] = field(default_factory=dict)
    cycles: int = 0  # complete perception cycles published
    validator_cycles: int = 0
    cycle_mismatches: int = 0  # cycle published by one side only, or different values
    value_mismatches: int = 0  # accepted WHEEL_STATUS / OPERATOR_COMMAND values differ
    supervisor_violations: int = 0  # supervisor changed on a frame the validator refused
    unsafe_outputs: int = 0  # wheels commanded while not RUNNING or with a fault active
    exceptions: int = 0
    first_exception: str = ""
    counter_jumps: int = 0

    def tally(self, kind: FuzzKind) -> KindTally:
        tally = self.kinds.get(kind.name)
        if tally is None:
            tally = self.kinds[kind.name] = KindTally()
        return tally

    @property
    def false_accepts(self) -> int:
        return sum(tally.false_accepts for tally in self.kinds.values())

    @property
    def false_rejects(self) -> int:
        return sum(tally.false_rejects for tally in self.kinds.values())

    @property
    def reason_differences(self) -> int:
        return sum(tally.reason_differences for tally in self.kinds.values())

    def record_exception(self, kind: FuzzKind, error: BaseException) -> None:
        self.exceptions += 1
        self.tally(kind).exceptions += 1
        if not self.first_exception:
            self.first_exception = f"{kind.name}: " + "".join(
                traceback.format_exception(error)).strip()


@dataclass(slots=True)
class ReplayReport:
    frames_read: int = 0
    skipped_lines: int = 0
    accepted: dict[str, int] = field(default_factory=dict)  # per message, replay runtime
    validator_accepted: dict[str, int] = field(default_factory=dict)
    rejects: dict[str, dict[str, int]] = field(default_factory=dict)
    validator_rejects: dict[str, dict[str, int]] = field(default_factory=dict)
    cycles: int = 0
    validator_cycles: int = 0
    ignored: int = 0
    exception: str = ""
    wall_s: float = 0.0

    @property
    def agrees(self) -> bool:
        return (not self.exception and self.accepted == self.validator_accepted
                and self.rejects == self.validator_rejects
                and self.cycles == self.validator_cycles)


@dataclass(slots=True)
class FuzzReport:
    frames: int
    seed: int
    paths: dict[str, PathReport]
    replay: ReplayReport | None
    wall_s: float = 0.0
    bus: BusReport | None = None  # the virtual bus → BusPort → Runtime.cycle path
    generated: dict[str, int] = field(default_factory=dict)  # frames per kind
    validator_accepted: int = 0
    validator_dropped_cycles: int = 0
    lenient_cycles: int = 0  # cycles a lenient assembler (interleaving allowed) completes


# -- reading a driver's decision ------------------------------------------------------------
class _Observer:
    """Reads what the receive states did with one frame (accepted / ignored / reason)."""

    def __init__(self, states: Iterable[MessageState]) -> None:
        self.states = {state.frame_id: state for state in states}
        self._accepted = 0
        self._rejects: list[int] = []

    def before(self, message: can.Message) -> MessageState | None:
        state = self.states.get(message.arbitration_id)
        if state is not None:
            self._accepted = state.accepted
            self._rejects = list(state.rejects)
        return state

    def decision(self, state: MessageState | None) -> str:
        if state is None:
            return IGNORED
        if state.accepted != self._accepted:
            return ACCEPTED
        for reason in RejectReason:
            if reason is not RejectReason.INCOMPLETE_CYCLE and \
                    state.rejects[reason] != self._rejects[reason]:
                return reason.name
        return IGNORED


def _judge(tally: KindTally, decision: str, verdict: FrameVerdict) -> None:
    expected = verdict.verdict
    if decision == ACCEPTED:
        tally.accepted += 1
        if expected is not Verdict.ACCEPTED:
            tally.false_accepts += 1
        return
    if decision == IGNORED:
        tally.ignored += 1
        if expected is Verdict.ACCEPTED:
            tally.false_rejects += 1
        elif expected is not Verdict.FOREIGN:
            tally.reason_differences += 1
        return
    tally.rejects[decision] += 1
    if expected is Verdict.ACCEPTED:
        tally.false_rejects += 1
    elif expected.name != decision:
        tally.reason_differences += 1


def _close(first: float, second: float) -> bool:
    return abs(first - second) <= VALUE_TOLERANCE


def _line_matches(line: LineModel, flagged: bool, values: dict[str, float]) -> bool:
    if not flagged:
        return not line.valid
    expected_valid = values["LastX"] - values["FirstX"] >= MINIMUM_LINE_LENGTH - 1e-9
    return (line.valid == expected_valid and _close(line.first_x, values["FirstX"])
            and _close(line.first_y, values["FirstY"]) and _close(line.last_x, values["LastX"])
            and _close(line.last_y, values["LastY"]))


class PathRunner:
    """One path: the three receivers (standalone or inside a Runtime) and their checks."""

    def __init__(self, name: str, perception: PerceptionBoard, motor: MotorDriver,
                 operator: OperatorLink, runtime: Runtime | None = None) -> None:
        self.report = PathReport(name)
        self.perception = perception
        self.motor = motor
        self.operator = operator
        self.runtime = runtime
        self.observer = _Observer([*perception.states.values(), *motor.states.values(),
                                   *operator.states.values()])
        self.period = runtime.period if runtime is not None else 0.0
        self.next_cycle = 0.0

    def _catch_up(self, timestamp: float) -> None:
        """Run the runtime's cycles that lie before this frame (they cannot consume it)."""
        while self.next_cycle < timestamp:
            self._step(self.next_cycle)
            self.next_cycle += self.period

    def _deliver(self, message: can.Message) -> None:
        if self.runtime is None:
            self.perception.handle(message)
            self.motor.handle(message)
            self.operator.handle(message)
        else:
            self.runtime.receive(message, self.next_cycle)

    def _step(self, now: float) -> None:
        runtime = self.runtime
        assert runtime is not None
        runtime.step(now)
        command = runtime.command
        if (command.left_mps or command.right_mps) and (
                not runtime.supervisor.running or runtime.faults.active):
            self.report.unsafe_outputs += 1

    def feed(self, frame: FuzzFrame, verdict: FrameVerdict,
             cycle: dict[str, dict[str, float]]) -> None:
        """One frame; ``cycle``: the validator's last complete perception cycle."""
        report = self.report
        tally = report.tally(frame.kind)
        tally.generated += 1
        message = frame.message
        try:
            if self.runtime is not None:
                self._catch_up(message.timestamp)
        except Exception as error:  # the finding itself: counted and reported, never raised
            report.record_exception(frame.kind, error)
        state = self.observer.before(message)
        cycles_before = self.perception.snapshot.sequence
        motor_before = self.motor.feedback.sequence
        operator_before = self.operator.command.sequence
        supervisor_before = self.runtime.supervisor.state if self.runtime else None
        try:
            self._deliver(message)
        except Exception as error:  # the finding itself: counted and reported, never raised
            report.record_exception(frame.kind, error)
            return
        decision = self.observer.decision(state)
        _judge(tally, decision, verdict)
        if decision == ACCEPTED and verdict.counter_jump:
            report.counter_jumps += 1
        self._check_values(verdict, cycle, cycles_before, motor_before, operator_before)
        if self.runtime is not None and self.runtime.supervisor.state is not supervisor_before \
                and verdict.verdict is not Verdict.ACCEPTED:
            report.supervisor_violations += 1

    def _check_values(self, verdict: FrameVerdict, cycle: dict[str, dict[str, float]],
                      cycles_before: int, motor_before: int, operator_before: int) -> None:
        report = self.report
        snapshot = self.perception.snapshot
        published = snapshot.sequence != cycles_before
        if published:
            report.cycles += 1
        if verdict.completed_cycle:
            report.validator_cycles += 1
        if published != verdict.completed_cycle:
            report.cycle_mismatches += 1
        elif published:
            status = cycle["PERCEPTION_STATUS"]
            if not (_line_matches(snapshot.left, status["LeftValid"] == 1.0,
                                  cycle["PERCEPTION_LEFT_LINE"])
                    and _line_matches(snapshot.right, status["RightValid"] == 1.0,
                                      cycle["PERCEPTION_RIGHT_LINE"])
                    and snapshot.sensor_state == status["SensorState"]
                    and snapshot.line_count == status["LineCount"]
                    and _close(snapshot.latency_ms, status["LatencyMs"])):
                report.cycle_mismatches += 1
        if self.motor.feedback.sequence != motor_before:
            feedback = self.motor.feedback
            values = verdict.values
            if not (values and _close(feedback.left_speed, values["LeftSpeed"])
                    and _close(feedback.right_speed, values["RightSpeed"])
                    and feedback.fault == (values["Fault"] == 1.0)
                    and feedback.fault_code == values["FaultCode"]):
                report.value_mismatches += 1
        if self.operator.command.sequence != operator_before:
            command = self.operator.command
            values = verdict.values
            if not (values and command.command == values["Command"]
                    and command.row_count == values["RowCount"]):
                report.value_mismatches += 1


def drivers_path(database: Database | None = None) -> PathRunner:
    """The three receivers on their own (a test may build them from another database)."""
    database = database or load_database()
    return PathRunner("drivers", PerceptionBoard(database), MotorDriver(database),
                       OperatorLink(database))


def _runtime_path(config: RuntimeConfig) -> PathRunner:
    runtime = Runtime(config, NullPort(), steering=_fixed_steering)
    return PathRunner("runtime", runtime.perception, runtime.motor, runtime.operator, runtime)


def _replay(path: Path, config: RuntimeConfig) -> ReplayReport:
    report = ReplayReport()
    started = time.perf_counter()
    source = LogSource(path)
    try:
        engine = ReplayEngine(config)
        result = engine.run(source.frames())
    except Exception as error:  # a finding: reported, never raised
        report.exception = "".join(traceback.format_exception(error)).strip()
        return report
    report.wall_s = time.perf_counter() - started
    report.frames_read = source.statistics.frames
    report.skipped_lines = source.statistics.skipped_lines
    report.ignored = result.ignored_frames
    runtime = engine.runtime
    report.cycles = runtime.perception.snapshot.sequence
    for owner in (runtime.perception, runtime.motor, runtime.operator):
        for state in owner.states.values():
            report.accepted[state.name] = state.accepted
            report.rejects[state.name] = {reason: count for reason, count
                                          in state.rejects_by_name().items()
                                          if count and reason in REASONS}
    validator = ReferenceValidator()
    accepted = dict.fromkeys(report.accepted, 0)
    rejects: dict[str, dict[str, int]] = {name: {} for name in report.accepted}
    for message in LogSource(path).frames():
        if message.is_error_frame:  # the replay skips them before any driver (as BusPort)
            continue
        verdict = validator.check(message)
        if verdict.verdict is Verdict.ACCEPTED:
            accepted[verdict.name] += 1
        elif verdict.verdict is not Verdict.FOREIGN:
            counts = rejects[verdict.name]
            counts[verdict.verdict.name] = counts.get(verdict.verdict.name, 0) + 1
    report.validator_accepted = accepted
    report.validator_rejects = {name: dict(sorted(counts.items(), key=lambda item: REASONS.index(item[0])))
                                for name, counts in rejects.items()}
    report.rejects = {name: dict(sorted(counts.items(), key=lambda item: REASONS.index(item[0])))
                      for name, counts in report.rejects.items()}
    report.validator_cycles = validator.completed_cycles
    return report


def run_fuzz(frames: int, seed: int, log_path: Path | None = None,
             replay_frames: int | None = None,
             config: RuntimeConfig | None = None) -> FuzzReport:
    """Generate ``frames`` frames and judge every path; ``replay_frames`` (default: all) of
    them are written to ``log_path`` and replayed (no replay without a path)."""
    started = time.perf_counter()
    config = config or RuntimeConfig()
    runtime_log = logging.getLogger("rowpilot")
    level = runtime_log.level
    runtime_log.setLevel(logging.ERROR)  # a fault per bad burst: thousands of warnings
    try:
        return _run(frames, seed, log_path, replay_frames, config, started)
    finally:
        runtime_log.setLevel(level)


def _run(frames: int, seed: int, log_path: Path | None, replay_frames: int | None,
         config: RuntimeConfig, started: float) -> FuzzReport:
    runners = (drivers_path(), _runtime_path(config))
    bus_path = BusPath(config)
    validator = ReferenceValidator()
    replay_limit = frames if replay_frames is None else min(replay_frames, frames)
    writer = CandumpWriter(log_path) if log_path is not None and replay_limit else None
    accepted = 0
    try:
        for index, frame in enumerate(FrameFuzzer(seed).frames(frames)):
            verdict = validator.check(frame.message)
            if verdict.verdict is Verdict.ACCEPTED:
                accepted += 1
            if writer is not None and index < replay_limit:
                writer.write(frame.message)
            bus_path.feed(frame.message, verdict)  # sent (copied) before any restamp
            for runner in runners:  # the runtime path last: receive() restamps the frame
                runner.feed(frame, verdict, validator.last_cycle)
    finally:
        if writer is not None:
            writer.close()
        bus = bus_path.finish()
    replay = _replay(log_path, config) if writer is not None and log_path is not None else None
    drivers = runners[0].report
    return FuzzReport(frames, seed, {runner.report.name: runner.report for runner in runners},
                      replay, time.perf_counter() - started,
                      generated={kind: tally.generated for kind, tally in drivers.kinds.items()},
                      validator_accepted=accepted,
                      validator_dropped_cycles=validator.dropped_cycles,
                      lenient_cycles=validator.lenient_cycles, bus=bus)
