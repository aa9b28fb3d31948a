"""Signals: `rowpilot run` and the bench's peers as processes on the loopback hub, stopped by
SIGTERM, SIGINT and SIGKILL at seeded moments (tools.reliability.signal_trials).

Judged by what the motor driver sees (every frame on the hub, read by an observer client)
and by the flight recorder: exit 0, the last WHEEL_COMMAND speeds 0 with Enable 0 (or
nothing sent when the signal came before the bus was open). SIGKILL: the emulated driver's
command timeout reports FaultCode 8 and stops the wheels. CI runs 5 trials per signal, one in
the interpreter's own start-up per signal and one SIGKILL (about 25 s); the full set (20 per
signal, 2 mid-turn, 3 in the interpreter's start-up, 3 SIGKILL: about 3 minutes) is
``pytest -m slow tests/test_signals.py``, as ``python -m tools.reliability.signal_trials``.
Every wait is a poll with a generous deadline (a loaded 2-core CI machine).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from itertools import pairwise
from pathlib import Path

import pytest

from tools.bench.hub_peers import HUB_COMMAND_TIMEOUT_S
from tools.reliability.signal_trials import (
    KILL_MARGIN_S,
    STOPPED_MPS,
    KillTrial,
    SignalTrial,
    TrialBench,
    plan,
)

CI_PLAN = plan(trials=5, seed=1, turn_trials=0, interpreter_trials=1)
FULL_PLAN = plan(trials=20, seed=2, turn_trials=2, interpreter_trials=3)
SPEED_NOISE_MPS = 0.05  # the emulated encoders' noise is far below


def trial_id(entry: tuple[signal.Signals, str, float, float]) -> str:
    number, phase, offset, _second = entry
    return f"{number.name}-{phase}-{offset * 1e3:.0f}ms"


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TrialBench]:
    with TrialBench(Path(tmp_path_factory.mktemp("signal-trials"))) as running:
        yield running


def check_signal_trial(trial: SignalTrial) -> None:
    where = f"{trial}"
    assert trial.reached, f"phase {trial.phase} never reached: {where}"
    assert trial.exit_code is not None and trial.signal_to_exit_s is not None, where
    bus, recorder = trial.bus, trial.recorder
    if not trial.caught:
        # Python's own start-up, before rowpilot runs: its defaults apply; nothing opened
        assert trial.phase == "interpreter", where
        assert bus.frames == 0 and recorder.frames == 0, where
        return
    assert trial.exit_code == 0, where
    assert "Traceback" not in trial.output_tail, where
    if trial.phase in ("bus", "ready", "motion", "double", "turn"):
        assert bus.frames > 0, f"the bus was open, yet no WHEEL_COMMAND: {where}"
    if trial.phase in ("motion", "double", "turn"):
        assert bus.enabled_frames > 0, f"never moving: {where}"
    if bus.frames == 0:
        assert recorder.frames == 0, where
        return
    assert bus.rejected == 0 and bus.last_valid, f"a frame the driver refuses: {where}"
    assert bus.last is not None and bus.last.is_stop(), f"last command not a stop: {where}"
    assert recorder.last == bus.last, f"flight recorder and bus disagree: {where}"
    assert trial.holds, where


def check_kill_trial(trial: KillTrial) -> None:
    where = f"{trial}"
    assert trial.speed_at_kill_mps > 0.2, f"not moving at the kill: {where}"
    assert trial.last_command_to_fault_s is not None, f"no FaultCode 8: {where}"
    # the driver's own timeout, not anything sooner, and within it plus its 10 ms check
    # period and the scheduling of a loaded machine
    assert trial.last_command_to_fault_s >= HUB_COMMAND_TIMEOUT_S - 0.05, where
    assert trial.last_command_to_fault_s <= HUB_COMMAND_TIMEOUT_S + KILL_MARGIN_S, where
    assert not trial.fault_enabled, where
    assert trial.kill_to_stopped_s is not None, f"the wheels never stopped: {where}"
    speeds = trial.speeds_after_fault
    assert speeds[-1] < STOPPED_MPS, where
    assert all(later <= earlier + SPEED_NOISE_MPS for earlier, later in pairwise(speeds)), \
        f"speeds not falling after the fault: {where}"
    assert trial.holds, where


@pytest.mark.parametrize("entry", CI_PLAN, ids=trial_id)
def test_stop_signal(bench: TrialBench, entry: tuple[signal.Signals, str, float, float]
                     ) -> None:
    number, phase, offset, second = entry
    check_signal_trial(bench.signal_trial(number, phase, offset, second))


def test_sigkill_in_motion_stopped_by_the_driver_timeout(bench: TrialBench) -> None:
    check_kill_trial(bench.kill_trial(0.5))


@pytest.mark.slow
@pytest.mark.parametrize("entry", FULL_PLAN, ids=trial_id)
def test_stop_signal_full_set(bench: TrialBench, entry: tuple[signal.Signals, str, float, float]
                              ) -> None:
    number, phase, offset, second = entry
    check_signal_trial(bench.signal_trial(number, phase, offset, second))


@pytest.mark.slow
@pytest.mark.parametrize("offset", [0.1, 0.6, 1.2])
def test_sigkill_full_set(bench: TrialBench, offset: float) -> None:
    check_kill_trial(bench.kill_trial(offset))
