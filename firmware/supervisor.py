"""The operator supervisor: arming, start, pause, stop, emergency stop and fault latching.

Pure logic: commands come in as numbers of the OPERATOR_COMMAND `Command` signal and the
supervisor answers with its state and what the navigation core must do. The rules are a
table so that every command in every state is visible (and tested) at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class SupervisorState(IntEnum):
    """CONTROLLER_STATUS `Supervisor` values."""

    DISARMED = 0
    RUNNING = 1
    PAUSED = 2
    FAULT = 3
    ESTOP = 4


class OperatorCommand(IntEnum):
    """OPERATOR_COMMAND `Command` values."""

    NONE = 0
    START = 1
    PAUSE = 2
    RESUME = 3
    STOP = 4
    ESTOP = 5
    RESET = 6


class CoreAction(IntEnum):
    """What the runtime does to the navigation core after a supervisor transition."""

    NOTHING = 0
    START = 1  # fresh start from INITIAL with the document's rule, RowCount applied
    RESUME = 2  # continue after a pause: re-entry rule, waits for the wheels to stop


S = SupervisorState
C = OperatorCommand
A = CoreAction

# Read every cycle: module globals (an enum member read from its class costs ~85 ns).
_RUNNING = SupervisorState.RUNNING
_ENABLED_STATES = frozenset((SupervisorState.RUNNING, SupervisorState.PAUSED))

# (state, command) -> (next state, core action). Missing pairs leave the state unchanged.
# ESTOP wins everywhere and is latched until RESET; a fault is latched until RESET too.
TRANSITIONS: dict[tuple[SupervisorState, OperatorCommand], tuple[SupervisorState, CoreAction]] = {
    **{(state, C.ESTOP): (S.ESTOP, A.NOTHING) for state in S},
    (S.DISARMED, C.START): (S.RUNNING, A.START),
    (S.RUNNING, C.PAUSE): (S.PAUSED, A.NOTHING),
    (S.RUNNING, C.STOP): (S.DISARMED, A.NOTHING),
    (S.PAUSED, C.RESUME): (S.RUNNING, A.RESUME),
    (S.PAUSED, C.STOP): (S.DISARMED, A.NOTHING),
    (S.FAULT, C.STOP): (S.FAULT, A.NOTHING),
    (S.FAULT, C.RESET): (S.DISARMED, A.NOTHING),
    (S.ESTOP, C.RESET): (S.DISARMED, A.NOTHING),
}


@dataclass(slots=True)
class Supervisor:
    state: SupervisorState = SupervisorState.DISARMED
    row_count: int = 0
    rejected_commands: int = 0

    def command(self, command: int, row_count: int = 0) -> CoreAction:
        """Apply one operator command; unknown or inapplicable commands change nothing."""
        try:
            operator_command = OperatorCommand(command)
        except ValueError:
            self.rejected_commands += 1
            return CoreAction.NOTHING
        if operator_command is OperatorCommand.NONE:  # keep-alive only
            return CoreAction.NOTHING
        next_state, action = TRANSITIONS.get(
            (self.state, operator_command), (self.state, CoreAction.NOTHING))
        if next_state is self.state and action is CoreAction.NOTHING:
            if operator_command is not OperatorCommand.ESTOP:
                self.rejected_commands += 1
            return CoreAction.NOTHING
        if action is CoreAction.START:
            self.row_count = row_count
        self.state = next_state
        return action

    def fault(self) -> None:
        """A latched fault: motion ends until RESET (an emergency stop stays an ESTOP)."""
        if self.state in (SupervisorState.RUNNING, SupervisorState.PAUSED):
            self.state = SupervisorState.FAULT

    def pause(self) -> None:
        """Operator keep-alive lost: hold until RESUME."""
        if self.state is SupervisorState.RUNNING:
            self.state = SupervisorState.PAUSED

    @property
    def running(self) -> bool:
        return self.state is _RUNNING

    @property
    def enable(self) -> bool:
        """Motor driver Enable: off when disarmed, faulted or emergency-stopped."""
        return self.state in _ENABLED_STATES
