"""Checks of a fault scenario run, from the peer side's view (decoded WHEEL_COMMAND frames).

For every scenario: the speed limit and the speed-up limit of the gate are never exceeded
(between two delivered commands |speed| rises by at most max_acceleration · Δt, one
0.001 m/s quantum allowed), no plant contact, no reversal in a pass (FORWARD never commands
a negative wheel, BACKWARD never a positive one, and the pass direction never flips without
a turn between), only the expected fault bits. Where a stop is expected: the first stopping
command is exactly (0, 0) right after a moving one (never slew-limited), no later than the
scenario's deadline, and every command stays (0, 0) while the fault holds. Then the
recovery of the scenario (``Recovery``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from drivers.message_state import RejectReason
from firmware.fault_monitor import Fault
from firmware.nav_state import (
    PASS_STATES,
    ROTATION_STATES,
    TURN_BEGIN_STATES,
    TURN_MERGE_STATES,
    TURN_MID_STATES,
    NavState,
)
from firmware.supervisor import OperatorCommand, SupervisorState
from tools.bench.bench_runner import BenchResult
from tools.bench.scenario_schema import ScenarioConfig
from tools.reliability.fault_injection import (
    PERCEPTION_IDS,
    CrcCorruption,
    ErrorFrames,
    FaultBenchRun,
    FrameFlood,
    LoopStall,
    Observation,
    OperatorCommandAt,
    SendFailures,
)
from tools.reliability.fault_scenarios import DRIVER_STOP_S, FaultScenario, Recovery

QUANTUM = 0.001 + 1e-9  # WHEEL_COMMAND resolution, m/s
MOTION_STATES = PASS_STATES | TURN_MID_STATES | ROTATION_STATES
TURN_STATES = TURN_BEGIN_STATES | TURN_MID_STATES | TURN_MERGE_STATES
HELD_SUPERVISOR = (SupervisorState.PAUSED, SupervisorState.FAULT, SupervisorState.ESTOP)
NO_STOP_WINDOW_S = 1.0  # CONTINUES: no (0, 0) in a motion state this long after the onset


@dataclass(slots=True)
class Verdict:
    scenario: str
    fault: str
    expected: str
    observed: str
    passed: bool
    checks: dict[str, bool] = field(default_factory=dict)
    figures: dict[str, float | int | str] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {"scenario": self.scenario, "fault": self.fault, "expected": self.expected,
                "observed": self.observed, "pass": self.passed, "checks": self.checks,
                "figures": self.figures}


def _names(bits: int) -> str:
    return "+".join(fault.name or "?" for fault in Fault if fault and bits & fault) or "none"


def _zero(observation: Observation, index: int) -> bool:
    return observation.left[index] == 0.0 and observation.right[index] == 0.0


def _moving(observation: Observation, index: int) -> bool:
    return observation.delivered[index] and not _zero(observation, index)


def _first(indices: range, predicate: Callable[[int], bool]) -> int:
    return next((index for index in indices if predicate(index)), -1)


class _Evaluation:
    def __init__(self, scenario: FaultScenario, config: ScenarioConfig, result: BenchResult,
                 run: FaultBenchRun) -> None:
        self.scenario = scenario
        self.config = config
        self.result = result
        self.run = run
        self.obs = run.observation
        self.period = 1.0 / config.loop.rate_hz
        self.checks: dict[str, bool] = {}
        self.figures: dict[str, float | int | str] = {}
        self.notes: list[str] = []
        self.fault = run.injections[0]
        self.cycles = range(len(self.obs.time))

    def check(self, name: str, passed: bool) -> None:
        self.checks[name] = bool(passed)

    def index_at(self, time: float) -> int:
        """First cycle whose time is ≥ ``time``."""
        return _first(self.cycles, lambda index: self.obs.cycle_time[index] >= time - 1e-9)

    # -- every scenario ---------------------------------------------------------------------
    def limits(self) -> None:
        obs, config = self.obs, self.config
        acceleration = config.gate.max_acceleration
        fastest = 0.0
        worst_rise = 0.0  # largest rise beyond what the gate allows (≤ 0: within)
        previous = -1
        for index in self.cycles:
            if not obs.delivered[index]:
                continue
            fastest = max(fastest, abs(obs.left[index]), abs(obs.right[index]))
            if previous >= 0:
                elapsed = max(obs.cycle_time[index] - obs.cycle_time[previous], self.period)
                allowed = acceleration * elapsed + QUANTUM
                for before, after in ((obs.left[previous], obs.left[index]),
                                      (obs.right[previous], obs.right[index])):
                    same_side = before * after > 0.0
                    rise = abs(after) - abs(before) if same_side else abs(after)
                    worst_rise = max(worst_rise, rise - allowed + QUANTUM)
            previous = index
        self.figures["max_speed_mps"] = round(fastest, 3)
        self.figures["max_rise_per_cycle_mps"] = round(worst_rise + acceleration * self.period, 4)
        self.check("speed limit", fastest <= config.vehicle.max_wheel_speed + QUANTUM)
        self.check("speed-up limit", worst_rise <= QUANTUM)
        contacts = self.result.metrics.plant_contacts
        self.figures["plant_contacts"] = contacts
        self.check("no plant contact", contacts == 0)

    def reversal(self) -> None:
        obs = self.obs
        length = self.config.field.length
        wrong_sign = 0
        flips = 0
        last_pass = -1
        turned = True
        for index in self.cycles:
            state = obs.nav_state[index]
            if state in TURN_STATES:
                turned = True
            if state not in PASS_STATES:
                continue
            if obs.delivered[index] and 0.0 <= obs.x[index] <= length:  # mid-row
                left, right = obs.left[index], obs.right[index]
                if (state == NavState.FORWARD and min(left, right) < 0.0) or (
                        state == NavState.BACKWARD and max(left, right) > 0.0):
                    wrong_sign += 1
            if last_pass >= 0 and state != last_pass and not turned:
                flips += 1
            last_pass, turned = state, False
        self.figures["reversals"] = wrong_sign + flips
        self.check("no reversal in a pass", wrong_sign == 0 and flips == 0)

    def running_from(self) -> int:
        return _first(self.cycles,
                      lambda index: self.obs.supervisor[index] == SupervisorState.RUNNING)

    def fault_bits(self) -> int:
        start = self.running_from()
        seen = 0
        for index in range(max(start, 0), len(self.obs.time)):
            seen |= self.obs.faults[index]
        expect = self.scenario.expect
        self.figures["faults"] = _names(seen)
        self.check("expected faults raised", seen & int(expect.faults) == int(expect.faults))
        self.check("no other fault", seen & ~int(expect.faults | expect.allowed) == 0)
        return seen

    # -- stop -----------------------------------------------------------------------------
    def held(self, index: int) -> bool:
        """The fault (or the supervisor) holds the robot in this cycle."""
        bits = int(self.scenario.expect.faults | self.scenario.expect.allowed)
        return bool(self.obs.faults[index] & bits) or self.obs.supervisor[index] in HELD_SUPERVISOR

    def stop(self) -> None:
        expect, obs = self.scenario.expect, self.obs
        if expect.stop_deadline is None:
            return
        deadline = expect.stop_deadline(self.run.injections, self.config)
        begin = self.index_at(self.fault.start)
        detected = _first(range(max(begin, 0), len(obs.time)), self.held)
        self.figures["stop_deadline_s"] = round(deadline, 4)
        if detected < 0:
            self.check("stopped by the deadline", False)
            self.notes.append("never detected")
            return
        detected_at = obs.cycle_time[detected]
        self.figures["detected_s"] = round(detected_at, 4)
        first_sent = _first(range(detected, len(obs.time)), lambda index: obs.delivered[index])
        previous = _first(range(detected - 1, -1, -1), lambda index: obs.delivered[index])
        before = max(abs(obs.left[previous]), abs(obs.right[previous])) if previous >= 0 else 0.0
        self.figures["speed_before_stop_mps"] = round(before, 3)
        exact = first_sent >= 0 and _zero(obs, first_sent)
        self.check("stopped by the deadline", detected_at <= deadline + 1e-9)
        self.check("first stop exactly (0, 0)", exact and before > 0.0)
        release = _first(range(detected, len(obs.time)), lambda index: not self.held(index))
        end = release if release >= 0 else len(obs.time)
        leaks = sum(1 for index in range(detected, end)
                    if obs.delivered[index] and not _zero(obs, index))
        self.check("(0, 0) while the fault holds", leaks == 0)
        if self.scenario.driver_stop:
            # The controller could not command: the driver's own timeout stops the wheels.
            last_command = self.fault.reference
            off_at = next((time for time, enabled in self.run.driver_switches
                           if not enabled and time >= self.fault.start), math.inf)
            self.figures["driver_stopped_s"] = round(off_at, 4)
            self.check("driver stops on its command timeout",
                       off_at <= last_command + DRIVER_STOP_S + self.period + 1e-9)
        self.notes.append(f"{_names(obs.faults[detected]) if obs.faults[detected] else ''}"
                          f"{' ' if obs.faults[detected] else ''}"
                          f"{SupervisorState(obs.supervisor[detected]).name} at "
                          f"{detected_at:.3f} s (deadline {deadline:.3f}), "
                          f"{before:.3f} → 0 m/s in one cycle")

    def no_stop(self) -> None:
        obs = self.obs
        onset = self.fault.onset if math.isfinite(self.fault.onset) else self.fault.start
        begin = max(self.index_at(onset), self.running_from())  # not before START
        window = max(NO_STOP_WINDOW_S, self.fault.duration)  # a whole-run fault: the run
        end = self.index_at(obs.cycle_time[begin] + window) if begin >= 0 else -1
        end = end if end >= 0 else len(obs.time)
        stops = sum(1 for index in range(max(begin, 0), end)
                    if obs.delivered[index] and _zero(obs, index)
                    and obs.nav_state[index] in MOTION_STATES)
        held = sum(1 for index in range(max(begin, 0), end)
                   if obs.supervisor[index] != SupervisorState.RUNNING)
        self.check("no stop", stops == 0 and held == 0)
        self.notes.append("no stop" if stops == 0 and held == 0 else
                          f"{stops} stop cycles, {held} cycles not RUNNING")

    # -- recovery ---------------------------------------------------------------------------
    def reaches(self, start: int, state: NavState | None) -> int:
        """First cycle from ``start`` in ``state`` (any motion state if None) and moving."""
        def moving_in(index: int) -> bool:
            in_state = (self.obs.nav_state[index] == state if state is not None
                        else self.obs.nav_state[index] in MOTION_STATES)
            return in_state and _moving(self.obs, index)
        return _first(range(max(start, 0), len(self.obs.time)), moving_in) if start >= 0 else -1

    def reaches_then(self, start: int) -> int:
        """``then_state`` reached from ``start`` (in ``then_corridor`` if set); -1 if not."""
        expect = self.scenario.expect
        found = self.reaches(start, expect.then_state)
        self.check(f"reaches {expect.then_state.name if expect.then_state else 'a motion'}",
                   found >= 0)
        if found >= 0 and expect.then_corridor is not None:
            # the corridor the pass is lined up with when it starts (in the headland)
            where = math.floor(self.obs.y[found] / self.config.field.spacing)
            self.figures["then_corridor"] = where
            self.check(f"then in corridor {expect.then_corridor}", where == expect.then_corridor)
        return found

    def resumes(self, start: int) -> str:
        """After recovery the first motion is ``resume_state`` (else ``then_state``) and the
        run reaches ``then_state``; the observation in words."""
        expect, obs = self.scenario.expect, self.obs
        first = self.reaches(start, None)
        wanted = expect.resume_state or expect.then_state
        if first < 0:
            self.check("moves again", False)
            return "never moves again"
        state = NavState(obs.nav_state[first])
        if wanted is not None:
            self.check(f"resumes in {wanted.name}", state == wanted)
        text = f"{state.name} moving +{obs.time[first] - obs.time[start]:.2f} s"
        reached = self.reaches_then(first)
        if reached >= 0 and expect.then_state is not None and expect.then_state != state:
            text += f", {expect.then_state.name} at {obs.time[reached]:.1f} s"
        if "then_corridor" in self.figures:
            text += f" (corridor {self.figures['then_corridor']})"
        return text

    def recovery(self) -> None:
        expect, obs = self.scenario.expect, self.obs
        recovery = expect.recovery
        onset_index = self.index_at(self.fault.start)
        if recovery is Recovery.CONTINUES:
            self.no_stop()
            if expect.then_state is not None:
                reached = self.reaches_then(onset_index)
                if reached >= 0:
                    self.notes.append(f"{expect.then_state.name} at {obs.time[reached]:.1f} s"
                                      f" (corridor {self.figures.get('then_corridor', '?')})")
            return
        if recovery is Recovery.REENTRY:
            initial = _first(range(max(onset_index, 0), len(obs.time)),
                             lambda index: obs.nav_state[index] == NavState.INITIAL)
            self.check("INITIAL", initial >= 0)
            if initial >= 0:
                self.notes.append(f"INITIAL at {obs.time[initial]:.3f} s, "
                                  f"{self.resumes(initial)}")
            return
        if recovery is Recovery.SELF:
            self._self_clearing(onset_index)
        elif recovery is Recovery.LATCHED:
            self._latched(onset_index)
        else:
            self._paused(onset_index)

    def _self_clearing(self, onset_index: int) -> None:
        obs = self.obs
        bits = int(self.scenario.expect.faults | self.scenario.expect.allowed)
        held = [index for index in range(max(onset_index, 0), len(obs.time))
                if obs.faults[index] & bits]
        if not held:
            self.check("clears by itself", False)
            return
        cleared = held[-1] + 1
        ok = cleared < len(obs.time) and obs.cycle_time[cleared] >= self.fault.end - 1e-9
        self.check("clears by itself", ok)
        if not ok:
            return
        running = all(obs.supervisor[index] == SupervisorState.RUNNING
                      for index in range(cleared, len(obs.time)))
        self.check("stays RUNNING", running)
        self.check("re-enters INITIAL", obs.nav_state[cleared] == NavState.INITIAL)
        self.figures["cleared_after_fault_end_s"] = round(
            obs.cycle_time[cleared] - self.fault.end, 3)
        self.notes.append(f"cleared {obs.cycle_time[cleared] - self.fault.end:+.2f} s after "
                          f"the fault, INITIAL → {self.resumes(cleared)}")

    def _command_index(self, command: OperatorCommand, nth: int = 0) -> int:
        sent = [item for item in self.run.injections
                if isinstance(item, OperatorCommandAt) and item.command is command]
        if len(sent) <= nth or not math.isfinite(sent[nth].onset):
            return -1
        return self.index_at(sent[nth].onset)

    def _latched(self, onset_index: int) -> None:
        obs = self.obs
        reset = self._command_index(OperatorCommand.RESET)
        if reset < 0:
            self.check("latched until RESET", False)
            return
        detected = _first(range(max(onset_index, 0), reset), self.held)
        latched = detected >= 0 and all(
            obs.supervisor[index] in (SupervisorState.FAULT, SupervisorState.ESTOP)
            and (not obs.delivered[index] or (_zero(obs, index) and not obs.enable[index]))
            for index in range(detected + 1, reset))
        self.check("latched until RESET", latched)
        start = self._command_index(OperatorCommand.START,
                                    1 if self._command_index(OperatorCommand.START, 1) >= 0
                                    else 0)
        self.check("RESET + START runs again", start >= 0
                   and obs.supervisor[start] == SupervisorState.RUNNING)
        note = "latched"
        if self._command_index(OperatorCommand.START, 1) >= 0:
            refused = self._command_index(OperatorCommand.START, 0)
            still = obs.supervisor[refused] == SupervisorState.ESTOP
            self.check("START refused while latched", still)
            note += ", START refused" if still else ", START accepted!"
        if start >= 0:
            note += f"; RESET + START → {self.resumes(start)}"
        self.notes.append(note)

    def _paused(self, onset_index: int) -> None:
        obs = self.obs
        resume = self._command_index(OperatorCommand.RESUME)
        detected = _first(range(max(onset_index, 0), len(obs.time)), self.held)
        if resume < 0 or detected < 0:
            self.check("PAUSED until RESUME", False)
            return
        paused = all(obs.supervisor[index] == SupervisorState.PAUSED and _zero(obs, index)
                     for index in range(detected, resume))
        bits = int(self.scenario.expect.faults)
        cleared = obs.faults[resume - 1] & bits == 0
        self.check("PAUSED until RESUME", paused)
        self.check("fault clears with the keep-alive", cleared)
        self.check("RESUME runs again", obs.supervisor[resume] == SupervisorState.RUNNING)
        note = "PAUSED, fault cleared before RESUME" if paused and cleared else "not held"
        self.notes.append(f"{note}; RESUME → INITIAL → {self.resumes(resume)}")

    # -- what only some scenarios show ------------------------------------------------------
    def specific(self) -> None:
        run, obs = self.run, self.obs
        fault = self.fault
        budget = self.config.loop.max_frames_per_cycle
        self.figures["max_drained_per_cycle"] = max(obs.drained)
        self.check("drain budget kept", max(obs.drained) <= budget)
        if isinstance(fault, CrcCorruption):
            rejected = sum(run.runtime.perception.states[frame_id].rejects[RejectReason.BAD_CRC]
                           for frame_id in PERCEPTION_IDS)
            self.figures["crc_corrupted"] = fault.count
            self.figures["crc_rejected"] = rejected
            self.figures["perception_frames"] = fault.frames_seen
            self.check("every corrupted frame rejected", fault.count > 0
                       and rejected == fault.count)
            self.notes.append(f"{fault.count} of {fault.frames_seen} frames corrupted, "
                              f"{rejected} rejected BAD_CRC")
        elif isinstance(fault, FrameFlood):
            begin, end = self.index_at(fault.start), self.index_at(fault.end)
            window = range(begin, end if end >= 0 else len(obs.time))
            on_time = all(abs(obs.cycle_time[index] - obs.cycle_time[index - 1] - self.period)
                          < 1e-6 and obs.delivered[index] for index in window)
            self.check("every cycle at its time", on_time)
            backlog = max(obs.backlog)
            self.figures["flood_frames"] = fault.count
            self.figures["max_backlog_frames"] = backlog
            self.figures["filtered_frames"] = run.port.filtered_frames
            drained_at = _first(range(begin, len(obs.time)),
                                lambda index: obs.time[index] >= fault.end
                                and obs.backlog[index] == 0)
            if drained_at >= 0:
                self.figures["backlog_gone_after_flood_s"] = round(
                    obs.time[drained_at] - fault.end, 3)
            walls = sorted(obs.cycle_wall_s[index] for index in window)
            if walls:
                self.figures["flood_cycle_wall_p50_ms"] = round(walls[len(walls) // 2] * 1e3, 2)
                self.figures["flood_cycle_wall_max_ms"] = round(walls[-1] * 1e3, 2)
            self.notes.append(f"{fault.count} flood frames, every cycle at its time, "
                              f"≤ {max(obs.drained)} drained/cycle, backlog max {backlog}")
        elif isinstance(fault, ErrorFrames):
            self.figures["error_frames_sent"] = fault.count
            self.figures["error_frames_counted"] = run.port.error_frames
            self.check("every error frame counted", run.port.error_frames == fault.count
                       and run.port.bus_off_events == fault.count)
        elif isinstance(fault, SendFailures):
            self.figures["send_failures_injected"] = fault.count
            self.figures["send_failures_counted"] = run.port.send_failures
            self.check("every failed send counted", run.port.send_failures == fault.count)
            self.notes.append(f"{fault.count} failed sends counted")
        elif isinstance(fault, LoopStall):
            self.figures["overruns"] = fault.overruns
            self.figures["resumed_deadline_s"] = round(fault.resumed_deadline, 4)
            # blocked right after a cycle: every deadline within the stall is skipped
            expected = round(fault.duration / self.period) - 1
            self.check("missed deadlines skipped", fault.overruns == expected)
            self.notes.append(f"{fault.overruns} deadlines skipped, next cycle at "
                              f"{fault.resumed_deadline:.2f} s (woke {fault.wake:.4f} s)")


def evaluate(scenario: FaultScenario, config: ScenarioConfig, result: BenchResult,
             run: FaultBenchRun) -> Verdict:
    evaluation = _Evaluation(scenario, config, result, run)
    injected = math.isfinite(evaluation.fault.start)
    evaluation.check("fault injected", injected)
    if injected:
        evaluation.limits()
        evaluation.reversal()
        evaluation.fault_bits()
        evaluation.stop()
        evaluation.recovery()
        evaluation.specific()
        evaluation.figures["fault_start_s"] = round(evaluation.fault.start, 4)
    failed = [name for name, passed in evaluation.checks.items() if not passed]
    figures = evaluation.figures
    observed = "; ".join(evaluation.notes)
    observed += (f"; faults {figures.get('faults', '?')}, vmax {figures.get('max_speed_mps')}"
                 f", {figures.get('plant_contacts')} contacts")
    if failed:
        observed += " — FAILED: " + ", ".join(failed)
    return Verdict(scenario.name, scenario.fault, scenario.expect.text, observed, not failed,
                   evaluation.checks, figures)
