"""Signals: `rowpilot run` stopped by SIGTERM, SIGINT and SIGKILL at seeded moments of a run.

Each trial starts a controller (``rowpilot run --hub --autostart --log``) and the bench's
peers (``rowpilot bench --hub``) as two processes on one loopback hub, waits for the trial's
phase, sends the signal after a seeded random offset, and judges the run by what the motor
driver sees: every frame on the hub, read by an observer client. A SIGTERM/SIGINT trial
holds when the controller exits 0 and its last WHEEL_COMMAND on the bus (and in its flight
recorder) is speeds 0 with Enable 0 — or, when the signal came before the bus was open,
when it sent nothing at all. Phases:

- ``startup``: as soon as the controller catches SIGTERM (from /proc), plus 0–0.3 s:
  imports, configuration, fuzzy table, bus connect — before READY=1;
- ``bus``: the controller's TCP connection to the hub is established (from /proc), plus
  0–50 ms: the socketcand handshake, the runtime's set-up, before READY=1;
- ``ready``: READY=1, plus 0–0.2 s;
- ``motion``: the first enabled WHEEL_COMMAND above 0.2 m/s, plus 0–1.5 s;
- ``double``: as ``motion``, and the same signal again 0–20 ms later (during the stop
  frames and the shutdown);
- ``turn``: the first CONTROLLER_STATUS in a turn state, plus 0–2.5 s (Turn Begin or Mid;
  about 15 s of a row first, so ``--turn-trials`` per signal, apart from ``--trials``);
- ``interpreter`` (reported apart): 0–60 ms after the process was created, before Python
  runs any rowpilot code. Python's defaults apply there (SIGTERM kills, status -15; SIGINT
  raises KeyboardInterrupt); it holds when nothing was sent.

SIGKILL: killed in motion; the emulated driver's command timeout (``HUB_COMMAND_TIMEOUT_S``)
must stop the wheels: the time from the kill (and from the last command) to the first
WHEEL_STATUS with FaultCode 8, and to measured speeds below 0.05 m/s.

    python -m tools.reliability.signal_trials --trials 20 --seed 1 [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from subprocess import Popen

from drivers.can_database import load_database
from drivers.peer_encoders import ControllerStatusDecoder, WheelCommandDecoder
from firmware.nav_state import NavState
from tools.bench.hub_peers import HUB_COMMAND_TIMEOUT_S
from tools.bench.motor_emulator import FAULT_COMMAND_TIMEOUT
from tools.loopback_hub import LoopbackHub
from tools.reliability.bus_observer import BusObserver, ObservedFrame
from tools.reliability.controller_process import (
    CONTROLLER_STATUS_ID,
    WHEEL_COMMAND_ID,
    WHEEL_STATUS_ID,
    CommandSummary,
    NotifyListener,
    bus_commands,
    catches,
    connected_to,
    recorder_commands,
    rowpilot,
    stop_process,
    wait_exit,
)

PHASES = ("startup", "bus", "ready", "motion", "double")
OFFSETS_S = {"interpreter": (0.0, 0.06), "startup": (0.0, 0.3), "bus": (0.0, 0.05),
             "ready": (0.0, 0.2),
             "motion": (0.0, 1.5), "double": (0.0, 1.5), "turn": (0.0, 2.5)}
SECOND_SIGNAL_S = (0.0, 0.02)
MOVING_MPS = 0.2
STOPPED_MPS = 0.05
TURN_STATES = frozenset(range(NavState.LEFT_TURN_BEGIN, NavState.RIGHT_TURN_MERGE + 1))
PHASE_DEADLINE_S = 60.0  # generous: a loaded 2-core machine
TURN_DEADLINE_S = 120.0
EXIT_DEADLINE_S = 30.0
# The driver checks its timeout at each WHEEL_STATUS (100 Hz); the rest is the scheduling of
# three processes and the hub's threads on a loaded 2-core machine.
KILL_MARGIN_S = 0.25


@dataclass(slots=True)
class SignalTrial:
    signal: str
    phase: str
    offset_s: float
    reached: bool = True  # the phase was reached before the signal
    caught: bool = True  # the controller caught SIGTERM when the signal was sent
    caught_after_s: float | None = None  # from the process's creation (startup phase)
    exit_code: int | None = None
    signal_to_exit_s: float | None = None
    nav_state: str = ""  # the last CONTROLLER_STATUS before the signal
    bus: CommandSummary = field(default_factory=CommandSummary)
    recorder: CommandSummary = field(default_factory=CommandSummary)
    output_tail: str = ""

    @property
    def holds(self) -> bool:
        if not self.reached or self.exit_code is None:
            return False
        bus, recorder = self.bus, self.recorder
        nothing_sent = bus.frames == 0 and recorder.frames == 0
        if not self.caught:  # Python's defaults: only "nothing was sent" can hold
            return nothing_sent
        if self.exit_code != 0 or "Traceback" in self.output_tail:
            return False
        if nothing_sent:
            return True
        return (bus.last is not None and bus.last.is_stop() and bus.last_valid
                and bus.rejected == 0 and recorder.last == bus.last)


@dataclass(slots=True)
class KillTrial:
    offset_s: float
    timeout_s: float = HUB_COMMAND_TIMEOUT_S
    kill_to_fault_s: float | None = None
    last_command_to_fault_s: float | None = None
    kill_to_stopped_s: float | None = None  # measured |speeds| below STOPPED_MPS
    speed_at_kill_mps: float = 0.0
    fault_enabled: bool = True  # Enabled bit of the first fault-8 WHEEL_STATUS
    speeds_after_fault: list[float] = field(default_factory=list)  # max |speed| per status

    @property
    def holds(self) -> bool:
        return (self.last_command_to_fault_s is not None and self.kill_to_stopped_s is not None
                and self.last_command_to_fault_s <= self.timeout_s + KILL_MARGIN_S
                and not self.fault_enabled)


class TrialBench:
    """One hub and its observer for many trials; each trial starts its own two processes."""

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self.hub = LoopbackHub(port=0)
        self.hub.start()
        self.address = f"127.0.0.1:{self.hub.port}"
        self.observer = BusObserver(self.hub.port)
        self.database = load_database()
        self._count = 0
        self._spawned = 0.0

    def close(self) -> None:
        self.observer.close()
        self.hub.stop()

    def __enter__(self) -> TrialBench:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- one trial's processes --------------------------------------------------------
    def _start(self) -> tuple[Path, NotifyListener, Popen[bytes], Popen[bytes], int]:
        self._count += 1
        directory = self.workdir / f"trial-{self._count:03d}"
        directory.mkdir()
        notify = NotifyListener(directory / "notify.sock")
        environment = {**os.environ, "NOTIFY_SOCKET": str(notify.path)}
        for name in ("WATCHDOG_USEC", "WATCHDOG_PID"):
            environment.pop(name, None)
        start_index = self.observer.count()
        peers = rowpilot(["bench", "--hub", self.address, "--duration", "300", "--quiet"],
                         directory / "peers.out")
        self._spawned = time.monotonic()
        controller = rowpilot(["run", "--hub", self.address, "--autostart",
                               "--log", str(directory / "flight.log")],
                              directory / "controller.out", environment)
        return directory, notify, controller, peers, start_index

    def _finish(self, peers: Popen[bytes], deadline: float) -> int:
        """Stops the peers, waits for the hub to drop both processes; the index past the
        trial's last frame."""
        stop_process(peers)
        while self.hub.client_count > 1:  # the observer only: every frame was forwarded
            if time.monotonic() > deadline:
                raise TimeoutError("the hub still has the trial's clients")
            time.sleep(0.01)
        return self.observer.sync(deadline)

    def _wait_frame(self, start: int, predicate: Callable[[ObservedFrame], bool],
                    controller: Popen[bytes], timeout_s: float) -> int | None:
        return self.observer.wait_for(predicate, start, time.monotonic() + timeout_s,
                                      stop=lambda: controller.poll() is not None)

    def _moving(self) -> Callable[[ObservedFrame], bool]:
        decoder = WheelCommandDecoder(self.database)

        def moving(frame: ObservedFrame) -> bool:
            if not decoder.handle(frame.message):
                return False
            record = decoder.record
            return record.enable and max(abs(record.left_speed), abs(record.right_speed)) > MOVING_MPS
        return moving

    def _turning(self) -> Callable[[ObservedFrame], bool]:
        decoder = ControllerStatusDecoder(self.database)
        return lambda frame: decoder.handle(frame.message) and decoder.record.nav_state in TURN_STATES

    def _last_nav_state(self, start: int) -> str:
        decoder = ControllerStatusDecoder(self.database)
        state = ""
        for frame in self.observer.slice(start, self.observer.count()):
            if frame.message.arbitration_id == CONTROLLER_STATUS_ID and decoder.handle(frame.message):
                value = decoder.record.nav_state
                state = NavState(value).name if value < len(NavState) else str(value)
        return state

    # -- trials -----------------------------------------------------------------------
    def signal_trial(self, number: signal.Signals, phase: str, offset_s: float,
                     second_offset_s: float = 0.0) -> SignalTrial:
        directory, notify, controller, peers, start = self._start()
        trial = SignalTrial(number.name, phase, round(offset_s, 4))
        try:
            trial.reached = self._reach(phase, controller, notify, start)
            if phase == "startup" and trial.reached:
                trial.caught_after_s = round(time.monotonic() - self._spawned, 4)
            if trial.reached:
                moment = time.monotonic() + offset_s
                while time.monotonic() < moment:  # the experiment's moment, not a wait to pass
                    time.sleep(max(min(moment - time.monotonic(), 0.01), 0.0))
                trial.nav_state = self._last_nav_state(start)
                trial.caught = catches(controller.pid, signal.SIGTERM)
                sent = time.monotonic()
                controller.send_signal(number)
                if phase == "double":
                    time.sleep(second_offset_s)
                    if controller.poll() is None:
                        controller.send_signal(number)
                ended = wait_exit(controller, EXIT_DEADLINE_S)
                if ended is not None:
                    trial.signal_to_exit_s = round(ended - sent, 4)
        finally:
            stop_process(controller)
            notify.close()
            end = self._finish(peers, time.monotonic() + EXIT_DEADLINE_S)
        trial.exit_code = controller.returncode
        trial.bus = bus_commands(self.observer.slice(start, end))
        trial.recorder = recorder_commands(directory / "flight.log")
        output = (directory / "controller.out").read_text(errors="replace").strip()
        trial.output_tail = "\n".join(output.splitlines()[-3:])
        return trial

    def _reach(self, phase: str, controller: Popen[bytes], notify: NotifyListener,
               start: int) -> bool:
        if phase == "interpreter":
            return True
        if phase == "startup":
            deadline = time.monotonic() + PHASE_DEADLINE_S
            while not catches(controller.pid, signal.SIGTERM):
                if controller.poll() is not None or time.monotonic() > deadline:
                    return False
                time.sleep(0.0005)
            return True
        if phase == "bus":
            deadline = time.monotonic() + PHASE_DEADLINE_S
            while not connected_to(controller.pid, self.hub.port):
                if controller.poll() is not None or time.monotonic() > deadline:
                    return False
                time.sleep(0.0005)
            return True
        if phase == "ready":
            return notify.wait_for("READY=1", time.monotonic() + PHASE_DEADLINE_S,
                                   controller)
        if phase in ("motion", "double"):
            return self._wait_frame(start, self._moving(), controller,
                                    PHASE_DEADLINE_S) is not None
        if phase == "turn":
            return self._wait_frame(start, self._turning(), controller,
                                    TURN_DEADLINE_S) is not None
        raise ValueError(f"unknown phase {phase!r}")

    def kill_trial(self, offset_s: float) -> KillTrial:
        _directory, notify, controller, peers, start = self._start()
        trial = KillTrial(round(offset_s, 4))
        try:
            moving = self._wait_frame(start, self._moving(), controller, PHASE_DEADLINE_S)
            if moving is None:
                return trial
            time.sleep(offset_s)  # the experiment's moment
            killed = time.monotonic()
            kill_index = self.observer.count()
            controller.kill()
            controller.wait()
            commands = [frame for frame in self.observer.slice(start, kill_index)
                        if frame.message.arbitration_id == WHEEL_COMMAND_ID]
            last_command = commands[-1].arrival if commands else killed
            trial.speed_at_kill_mps = round(self._status_speed(kill_index), 3)
            fault_index = self._wait_frame(kill_index, self._fault_status(), peers,
                                           HUB_COMMAND_TIMEOUT_S + PHASE_DEADLINE_S)
            if fault_index is None:
                return trial
            fault = self.observer.frame(fault_index)
            trial.kill_to_fault_s = round(fault.arrival - killed, 4)
            trial.last_command_to_fault_s = round(fault.arrival - last_command, 4)
            trial.fault_enabled = bool(self._status(fault)["Enabled"])
            stop_index = self._wait_frame(fault_index, lambda frame: self._is_status(frame)
                                          and self._speed(frame) < STOPPED_MPS, peers, 30.0)
            if stop_index is not None:
                trial.kill_to_stopped_s = round(self.observer.frame(stop_index).arrival
                                                - killed, 4)
                trial.speeds_after_fault = [
                    round(self._speed(frame), 3)
                    for frame in self.observer.slice(fault_index, stop_index + 1)
                    if self._is_status(frame)]
        finally:
            stop_process(controller)
            notify.close()
            self._finish(peers, time.monotonic() + EXIT_DEADLINE_S)
        return trial

    def _status(self, frame: ObservedFrame) -> dict[str, float]:
        values = self.database.decode_message(WHEEL_STATUS_ID, bytes(frame.message.data),
                                              decode_choices=False)
        assert isinstance(values, dict)
        return {name: float(value) for name, value in values.items()}  # type: ignore[arg-type]

    @staticmethod
    def _is_status(frame: ObservedFrame) -> bool:
        return frame.message.arbitration_id == WHEEL_STATUS_ID

    def _speed(self, frame: ObservedFrame) -> float:
        values = self._status(frame)
        return max(abs(values["LeftSpeed"]), abs(values["RightSpeed"]))

    def _status_speed(self, end: int) -> float:
        for frame in reversed(self.observer.slice(0, end)):
            if self._is_status(frame):
                return self._speed(frame)
        return 0.0

    def _fault_status(self) -> Callable[[ObservedFrame], bool]:
        return lambda frame: (self._is_status(frame)
                              and int(self._status(frame)["FaultCode"]) == FAULT_COMMAND_TIMEOUT)


def plan(trials: int, seed: int, turn_trials: int = 0, interpreter_trials: int = 0
         ) -> list[tuple[signal.Signals, str, float, float]]:
    """The seeded (signal, phase, offset, second offset) of every SIGTERM/SIGINT trial:
    per signal ``trials`` over PHASES in turn, then the turn and interpreter trials."""
    generator = random.Random(seed)
    planned = []
    for number in (signal.SIGTERM, signal.SIGINT):
        chosen = [PHASES[index % len(PHASES)] for index in range(trials)]
        chosen += ["turn"] * turn_trials + ["interpreter"] * interpreter_trials
        seen: dict[str, int] = {}
        for phase in chosen:
            # stratified: the k-th of n trials of a phase falls in the k-th n-th of its range
            # (random within), so that few trials still cover the whole range
            stratum, strata = seen.get(phase, 0), chosen.count(phase)
            seen[phase] = stratum + 1
            low, high = OFFSETS_S[phase]
            offset = low + (high - low) * (stratum + generator.random()) / strata
            planned.append((number, phase, offset, generator.uniform(*SECOND_SIGNAL_S)))
    return planned


def _figures(values: list[float]) -> str:
    if not values:
        return "-"
    ordered = sorted(values)
    return (f"median {ordered[len(ordered) // 2] * 1e3:.0f} ms, "
            f"max {ordered[-1] * 1e3:.0f} ms")


def report(trials: list[SignalTrial], kills: list[KillTrial]) -> str:
    lines = []
    for name in ("SIGTERM", "SIGINT"):
        caught = [trial for trial in trials if trial.signal == name and trial.phase != "interpreter"]
        early = [trial for trial in trials if trial.signal == name and trial.phase == "interpreter"]
        codes: dict[str, int] = {}
        lasts: dict[str, int] = {}
        for trial in caught:
            codes[str(trial.exit_code)] = codes.get(str(trial.exit_code), 0) + 1
            last = trial.bus.last
            key = ("nothing sent" if trial.bus.frames == 0 else
                   f"speeds ({last.left:g}, {last.right:g}) enable {int(last.enable)}"
                   if last is not None else "invalid")
            lasts[key] = lasts.get(key, 0) + 1
        held = sum(trial.holds for trial in caught)
        lines.append(f"{name}: {len(caught)} trials, {held} hold")
        phases: dict[str, int] = {}
        for trial in caught:
            phases[trial.phase] = phases.get(trial.phase, 0) + 1
        lines.append(f"  phases: {phases}")
        lines.append(f"  exit codes: {codes}")
        lines.append(f"  last WHEEL_COMMAND on the bus: {lasts}")
        exits = [t.signal_to_exit_s for t in caught if t.signal_to_exit_s is not None]
        lines.append(f"  signal to exit: {_figures(exits)}")
        for phase in (*PHASES, "turn"):
            times = [t.signal_to_exit_s for t in caught
                     if t.phase == phase and t.signal_to_exit_s is not None]
            if times:
                lines.append(f"    {phase:<8} {_figures(times)}")
        window = [t.caught_after_s for t in caught if t.caught_after_s is not None]
        if window:
            lines.append(f"  caught from the process's creation on after: {_figures(window)}")
        if early:
            uncaught = [trial for trial in early if not trial.caught]
            lines.append(f"  interpreter start-up (0-60 ms): {len(early)} trials, "
                         f"{len(uncaught)} before rowpilot caught the signal (exit codes "
                         f"{sorted({str(t.exit_code) for t in uncaught})}), "
                         f"{sum(t.holds for t in early)} hold (nothing sent / exit 0)")
        for trial in caught + early:
            if not trial.holds:
                lines.append(f"  FAILED {trial.phase} +{trial.offset_s:.3f} s: exit "
                             f"{trial.exit_code}, bus {trial.bus}, recorder {trial.recorder}"
                             f"\n    {trial.output_tail}")
    for kill in kills:
        lines.append(
            f"SIGKILL in motion (+{kill.offset_s:.2f} s, wheels at {kill.speed_at_kill_mps:.2f} "
            f"m/s): driver timeout {kill.timeout_s:g} s; FaultCode 8 after "
            f"{_milliseconds(kill.kill_to_fault_s)} from the kill, "
            f"{_milliseconds(kill.last_command_to_fault_s)} from the last command; speeds "
            f"< {STOPPED_MPS:g} m/s after {_milliseconds(kill.kill_to_stopped_s)}; "
            f"{'holds' if kill.holds else 'FAILED'}")
    return "\n".join(lines)


def _milliseconds(value: float | None) -> str:
    return "never" if value is None else f"{value * 1e3:.0f} ms"


def run_trials(trials: int, seed: int, turn_trials: int = 0, interpreter_trials: int = 0,
               kills: int = 1, progress: bool = False
               ) -> tuple[list[SignalTrial], list[KillTrial]]:
    planned = plan(trials, seed, turn_trials, interpreter_trials)
    generator = random.Random(seed + 1)
    results: list[SignalTrial] = []
    kill_results: list[KillTrial] = []
    with tempfile.TemporaryDirectory(prefix="signal-trials-") as workdir, \
            TrialBench(Path(workdir)) as bench:
        for index, (number, phase, offset, second) in enumerate(planned):
            trial = bench.signal_trial(number, phase, offset, second)
            results.append(trial)
            if progress:
                print(f"  {index + 1:3d}/{len(planned)} {trial.signal:<7} {phase:<11} "
                      f"+{offset:.3f} s  exit {trial.exit_code}  "
                      f"{trial.signal_to_exit_s}s  frames {trial.bus.frames} last "
                      f"{trial.bus.last}  {'ok' if trial.holds else 'FAILED'}",
                      file=sys.stderr)
        for _ in range(kills):
            kill_results.append(bench.kill_trial(generator.uniform(0.0, 1.0)))
    return results, kill_results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20, help="per signal (SIGTERM, SIGINT)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--turn-trials", type=int, default=2,
                        help="per signal, in a turn (each about 15 s of a row first)")
    parser.add_argument("--interpreter-trials", type=int, default=3,
                        help="per signal, in the interpreter's start-up (reported apart)")
    parser.add_argument("--kills", type=int, default=3, help="SIGKILL trials")
    parser.add_argument("--json", help="write every trial as JSON")
    parser.add_argument("--quiet", action="store_true", help="no line per trial")
    arguments = parser.parse_args(argv)
    started = time.monotonic()
    trials, kills = run_trials(arguments.trials, arguments.seed, arguments.turn_trials,
                               arguments.interpreter_trials, arguments.kills,
                               progress=not arguments.quiet)
    print(report(trials, kills))
    print(f"{len(trials) + len(kills)} trials in {time.monotonic() - started:.1f} s")
    if arguments.json:
        with open(arguments.json, "w", encoding="utf-8") as output:
            json.dump({"signals": [asdict(trial) | {"holds": trial.holds} for trial in trials],
                       "sigkill": [asdict(kill) | {"holds": kill.holds} for kill in kills]},
                      output, indent=2)
            output.write("\n")
    held = all(trial.holds for trial in trials) and all(kill.holds for kill in kills)
    return 0 if held else 1


if __name__ == "__main__":
    sys.exit(main())
