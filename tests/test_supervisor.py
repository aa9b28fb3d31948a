"""Every operator command in every supervisor state."""

from __future__ import annotations

import pytest

from firmware.supervisor import CoreAction, OperatorCommand, Supervisor, SupervisorState

S, C, A = SupervisorState, OperatorCommand, CoreAction

EXPECTED: dict[tuple[SupervisorState, OperatorCommand], tuple[SupervisorState, CoreAction]] = {}
for state in S:
    for command in C:
        EXPECTED[(state, command)] = (state, A.NOTHING)
    EXPECTED[(state, C.ESTOP)] = (S.ESTOP, A.NOTHING)
EXPECTED.update({
    (S.DISARMED, C.START): (S.RUNNING, A.START),
    (S.RUNNING, C.PAUSE): (S.PAUSED, A.NOTHING),
    (S.RUNNING, C.STOP): (S.DISARMED, A.NOTHING),
    (S.PAUSED, C.RESUME): (S.RUNNING, A.RESUME),
    (S.PAUSED, C.STOP): (S.DISARMED, A.NOTHING),
    (S.FAULT, C.RESET): (S.DISARMED, A.NOTHING),
    (S.ESTOP, C.RESET): (S.DISARMED, A.NOTHING),
})


@pytest.mark.parametrize(("state", "command"), list(EXPECTED))
def test_every_command_in_every_state(state: SupervisorState, command: OperatorCommand) -> None:
    supervisor = Supervisor(state=state)
    action = supervisor.command(command, row_count=3)
    assert (supervisor.state, action) == EXPECTED[(state, command)]


@pytest.mark.parametrize("state", list(S))
def test_enable_only_when_armed(state: SupervisorState) -> None:
    supervisor = Supervisor(state=state)
    assert supervisor.enable == (state in (S.RUNNING, S.PAUSED))
    assert supervisor.running == (state is S.RUNNING)


def test_estop_is_latched_until_reset_and_a_new_start() -> None:
    supervisor = Supervisor()
    supervisor.command(C.START)
    supervisor.command(C.ESTOP)
    for command in (C.START, C.RESUME, C.STOP, C.PAUSE, C.NONE):
        supervisor.command(command)
        assert supervisor.state is S.ESTOP
    supervisor.command(C.RESET)
    assert supervisor.state is S.DISARMED and not supervisor.enable
    assert supervisor.command(C.START) is A.START


def test_start_records_row_count_and_unknown_commands_are_counted() -> None:
    supervisor = Supervisor()
    supervisor.command(C.START, row_count=5)
    assert supervisor.row_count == 5
    assert supervisor.command(15) is A.NOTHING
    assert supervisor.rejected_commands == 1
    assert supervisor.state is S.RUNNING


@pytest.mark.parametrize("state", list(S))
def test_fault_latches_only_from_motion(state: SupervisorState) -> None:
    supervisor = Supervisor(state=state)
    supervisor.fault()
    expected = S.FAULT if state in (S.RUNNING, S.PAUSED) else state
    assert supervisor.state is expected


def test_keepalive_loss_pauses_running_only() -> None:
    supervisor = Supervisor(state=S.RUNNING)
    supervisor.pause()
    assert supervisor.state is S.PAUSED
    supervisor = Supervisor(state=S.DISARMED)
    supervisor.pause()
    assert supervisor.state is S.DISARMED
