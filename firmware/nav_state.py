"""Navigation enumerations shared by the state machine, the safety gate and the runtime.

The ``NavState`` numbers are the CONTROLLER_STATUS ``NavState`` values of SPEC §2.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag


class NavState(IntEnum):
    INITIAL = 0
    FORWARD = 1
    BACKWARD = 2
    LINEAR_STOP = 3
    ANGULAR_STOP = 4
    LEFT_TURN_BEGIN = 5
    LEFT_TURN_MID = 6
    LEFT_TURN_MERGE = 7
    RIGHT_TURN_BEGIN = 8
    RIGHT_TURN_MID = 9
    RIGHT_TURN_MERGE = 10
    END = 11


class Motion(IntEnum):
    """Kind of motion a state commands; the safety gate enforces it."""

    STOP = 0
    LINEAR = 1
    ROTATION = 2


class NavigationFault(IntFlag):
    """Faults the state machine latches; it then holds (0, 0) until the next start."""

    NONE = 0
    STOP_TIMEOUT = 1
    GIVE_UP_PASS = 2
    GIVE_UP_TURN_MID = 4
    GIVE_UP_ROTATION = 8
    GIVE_UP_LOST = 16  # no line for navigation.lost_max_time_s after the lines were lost


# Frozensets: the state machine asks ``state in …`` a dozen times a step, and a frozenset
# answers with one hash where a tuple compares member by member.
TURN_BEGIN_STATES = frozenset((NavState.LEFT_TURN_BEGIN, NavState.RIGHT_TURN_BEGIN))
TURN_MID_STATES = frozenset((NavState.LEFT_TURN_MID, NavState.RIGHT_TURN_MID))
TURN_MERGE_STATES = frozenset((NavState.LEFT_TURN_MERGE, NavState.RIGHT_TURN_MERGE))
PASS_STATES = frozenset((NavState.FORWARD, NavState.BACKWARD))
ROTATION_STATES = TURN_BEGIN_STATES | TURN_MERGE_STATES
LINEAR_STATES = PASS_STATES | TURN_MID_STATES
# States that command (0, 0) and wait for the wheels to be measured stopped.
WAITING_STATES = frozenset((NavState.INITIAL, NavState.LINEAR_STOP, NavState.ANGULAR_STOP))


def motion_of(state: NavState) -> Motion:
    if state in LINEAR_STATES:
        return Motion.LINEAR
    if state in ROTATION_STATES:
        return Motion.ROTATION
    return Motion.STOP
