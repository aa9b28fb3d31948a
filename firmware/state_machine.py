"""The navigation state machine of the source document (SPEC §3), pure and preallocated.

``step(inputs, now)`` runs once per control cycle (100 Hz). Line guards run only on a new
complete perception cycle (``inputs.perception_sequence`` changed); wheel-speed guards (stop
detection, give-up odometry) run every step on the latest WHEEL_STATUS. The machine has no
clock of its own: ``now`` is the injected time in seconds.

Rules checked first, in every state: a latched fault holds (0, 0); stop timeout; give-up
limits; nothing_found → INITIAL. Then the state's own guard (``_advance``).

Re-entry (``navigation.reentry``): the first start after ``start()`` follows the document
(lines behind → BACKWARD, else FORWARD). With ``resume`` (default) a later INITIAL, entered
through nothing_found, remembers the phase it interrupted and continues it when lines
return: a pass resumes in ``sense`` (never reversed mid-row), a turn resumes the turn phase
it was in (Begin, Mid with its stored intercept and distance, Merge), so the robot never
re-enters the corridor it came from. With ``document`` the start rule applies again.
``resume()`` (the runtime's PAUSE → RESUME, or inputs healthy again after a fault) re-enters
INITIAL the same way.

Lost for good: INITIAL entered through nothing_found or ``resume()`` waits for lines at most
``navigation.lost_max_time_s`` (0 = for ever); then it latches GIVE_UP_LOST, so that the
operator sees a fault instead of a robot standing still in RUNNING. The first start after
START waits without limit (the operator is there). End of row
(``navigation.end_of_row_rule``): ``any`` valid line ending fires the guard (the document),
``all`` only every valid line ending.

Optional guards beyond the document (0 = off, the document's behaviour): a pass ignores a
line farther than ``navigation.pass_line_max_distance`` (the next row out, seen through a gap
in the near one), and Turn Mid does not store such a line on entry; Turn Mid's intercept
switch counts only after ``turn_mid_min_offset`` of odometry across the rows and fires at the
latest after ``turn_mid_max_offset``. A pass dead-reckons a row end that jumps more than
``end_of_row_max_jump`` towards "ended" (``RowEndTracker``: a post hidden beside the body), and
Turn Begin trusts θ only after ``turn_begin_min_rotation`` × the angle of wheel odometry.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from firmware import line_geometry as geometry
from firmware.config_schema import NavigationConfig, VehicleConfig
from firmware.nav_state import (
    PASS_STATES,
    ROTATION_STATES,
    TURN_BEGIN_STATES,
    TURN_MERGE_STATES,
    TURN_MID_STATES,
    WAITING_STATES,
    Motion,
    NavigationFault,
    NavState,
    motion_of,
)
from firmware.navigation_inputs import LineObservation, NavigationInputs, NavigationOutput
from firmware.row_end_tracker import RowEndTracker

Steering = Callable[[float, float], tuple[float, float]]

_BEGIN = {True: NavState.LEFT_TURN_BEGIN, False: NavState.RIGHT_TURN_BEGIN}
_MID = {True: NavState.LEFT_TURN_MID, False: NavState.RIGHT_TURN_MID}
_MERGE = {True: NavState.LEFT_TURN_MERGE, False: NavState.RIGHT_TURN_MERGE}
_MOTION = {state: motion_of(state) for state in NavState}
# Hot-path constants. An enum member read from its class (``NavState.FORWARD``) costs about
# 85 ns in Python 3.11 (the EnumType lookup), a module global about 10 ns. A step reads a
# dozen. (The state groups of nav_state are frozensets already.)
_INITIAL = NavState.INITIAL
_FORWARD = NavState.FORWARD
_BACKWARD = NavState.BACKWARD
_LINEAR_STOP = NavState.LINEAR_STOP
_ANGULAR_STOP = NavState.ANGULAR_STOP
_END = NavState.END
_NO_FAULT = NavigationFault.NONE
_STOP = Motion.STOP
_ROTATION = Motion.ROTATION
_STOP_STATES = frozenset((_LINEAR_STOP, _ANGULAR_STOP))
# Entering these starts no phase: the give-up odometry keeps counting the interrupted one.
_NO_PHASE_STATES = frozenset((_LINEAR_STOP, _ANGULAR_STOP, _INITIAL, _END))


def _finite_fraction(value: float) -> float:
    if not math.isfinite(value):
        return 0.0
    return -1.0 if value < -1.0 else (1.0 if value > 1.0 else value)


class NavigationStateMachine:
    __slots__ = (
        "_begin_angle", "_below_since", "_corridor_limit", "_end_left", "_end_of_row_count",
        "_end_of_row_every", "_end_of_row_limit", "_end_right",
        "_end_scratch_left", "_end_scratch_right", "_entry_pending", "_entry_time",
        "_entry_wheel_sequence", "_fault", "_has_perception", "_initial_target",
        "_last_now", "_lost", "_mid_confirmed", "_mid_lateral_share", "_navigation",
        "_no_line",
        "_nothing_found_count", "_output", "_pass_left", "_pass_right", "_pending",
        "_perception_sequence", "_phase_angle", "_phase_distance", "_phase_time",
        "_resume_continues", "_resume_state", "_row_index", "_sense", "_state",
        "_steering", "_stopped", "_stopped_once", "_stored_intercept", "_track_width",
        "_transitions", "_turn_left", "_wheels_below",
    )

    def __init__(self, navigation: NavigationConfig, vehicle: VehicleConfig,
                 steering: Steering) -> None:
        self._navigation = navigation
        self._steering = steering
        self._track_width = vehicle.track_width
        self._end_of_row_limit = 0.5 * vehicle.body_length + navigation.end_of_row_margin
        self._end_of_row_every = navigation.end_of_row_rule == "all"
        self._begin_angle = navigation.turn_begin_angle
        self._output = NavigationOutput()
        self._no_line = LineObservation()  # stands in for a line a pass does not believe
        # Dead-reckoned row ends (end_of_row_max_jump) and the lines the guard reads them in.
        self._end_left = RowEndTracker(navigation.end_of_row_max_jump)
        self._end_right = RowEndTracker(navigation.end_of_row_max_jump)
        self._end_scratch_left = LineObservation()
        self._end_scratch_right = LineObservation()
        self.start(0)

    # ----------------------------------------------------------------- public interface
    @property
    def state(self) -> NavState:
        return self._state

    @property
    def output(self) -> NavigationOutput:
        return self._output

    def start(self, row_count: int = 0) -> None:
        """Fresh start after an operator START: the document's start rule applies.

        ``row_count`` > 0 overrides ``navigation.corridors`` (RowCount of START).
        """
        self._state = _INITIAL
        self._pending = _INITIAL
        self._sense = 1
        self._turn_left = self._navigation.turn_side == "left"
        self._row_index = 0
        self._corridor_limit = row_count if row_count > 0 else self._navigation.corridors
        self._fault = _NO_FAULT
        self._transitions = 0
        # INITIAL means "no phase to resume": the document's start rule applies.
        self._resume_state = _INITIAL
        self._resume_continues = False
        self._initial_target = _INITIAL
        self._nothing_found_count = 0
        self._end_of_row_count = 0
        self._lost = False  # INITIAL after START waits for lines without a time limit
        self._has_perception = False
        self._perception_sequence = 0
        self._entry_pending = True  # entry time and wheel sequence taken at the next step
        self._entry_time = 0.0
        self._entry_wheel_sequence = 0
        self._wheels_below = False
        self._below_since = 0.0
        self._stopped = False
        self._stopped_once = False
        self._last_now = math.nan
        self._phase_distance = 0.0
        self._phase_angle = 0.0
        self._phase_time = 0.0
        self._stored_intercept = 0.0
        self._mid_confirmed = False
        self._mid_lateral_share = 0.0
        self._pass_left = 0.0
        self._pass_right = 0.0
        self._write_output()

    def resume(self) -> None:
        """Continue after the runtime stopped stepping (PAUSE/RESUME, inputs healthy again).

        Not a fresh start: like nothing_found the machine re-enters INITIAL, remembers the
        interrupted phase (``navigation.reentry``), waits for the wheels to be measured
        stopped and for lines, and restarts its step clock so that the time it was not
        stepped counts neither as odometry nor towards a stop timeout. A latched fault and
        END are kept.
        """
        if self._fault != _NO_FAULT or self._state == _END:
            return
        if self._state != _INITIAL:
            self._remember_interrupted_phase()
            self._state = _INITIAL
            self._transitions += 1
            self._lost = True
        self._initial_target = _INITIAL
        self._nothing_found_count = 0
        self._has_perception = False  # the latest lines are examined at the next step
        self._entry_pending = True
        self._wheels_below = False
        self._stopped = False
        self._stopped_once = False
        self._last_now = math.nan
        self._write_output()

    def step(self, inputs: NavigationInputs, now: float) -> NavigationOutput:
        """One control cycle: update the state from ``inputs`` and return the output."""
        elapsed = now - self._last_now
        if not (elapsed > 0.0 and math.isfinite(elapsed)):  # first step, or time went back
            elapsed = 0.0
        self._last_now = now
        if self._entry_pending:
            self._entry_pending = False
            self._entry_time = now
            self._entry_wheel_sequence = inputs.wheel_sequence
        new_cycle = (not self._has_perception
                     or inputs.perception_sequence != self._perception_sequence)
        self._has_perception = True
        self._perception_sequence = inputs.perception_sequence
        if inputs.row_count_override > 0:
            self._corridor_limit = inputs.row_count_override
        if self._fault == _NO_FAULT:
            self._integrate(inputs, elapsed)
            self._detect_stop(inputs, now)
            self._update(inputs, now, new_cycle)
        self._write_output()
        return self._output

    # ----------------------------------------------------------------- rules
    def _update(self, inputs: NavigationInputs, now: float, new_cycle: bool) -> None:
        state = self._state
        navigation = self._navigation
        if state in WAITING_STATES and not self._stopped_once \
                and now - self._entry_time >= navigation.stop_timeout_s:
            self._fault = NavigationFault.STOP_TIMEOUT
            return
        if state in PASS_STATES and self._phase_distance > navigation.pass_max_distance:
            self._fault = NavigationFault.GIVE_UP_PASS
            return
        if state in TURN_MID_STATES and self._phase_distance > navigation.turn_mid_max_distance:
            self._fault = NavigationFault.GIVE_UP_TURN_MID
            return
        if state in ROTATION_STATES and (self._phase_angle > navigation.rotation_max_angle
                                         or self._phase_time > navigation.rotation_max_time_s):
            self._fault = NavigationFault.GIVE_UP_ROTATION
            return
        # Lost and no line back in time: stopped either way, but the operator must know.
        if (state == _INITIAL and self._lost and navigation.lost_max_time_s > 0.0
                and self._initial_target == _INITIAL
                and now - self._entry_time >= navigation.lost_max_time_s):
            self._fault = NavigationFault.GIVE_UP_LOST
            return
        if new_cycle:
            if inputs.left.valid or inputs.right.valid:
                self._nothing_found_count = 0
            else:
                if self._nothing_found_count < navigation.nothing_found_cycles:
                    self._nothing_found_count += 1
                if (self._nothing_found_count >= navigation.nothing_found_cycles
                        and state != _INITIAL and state != _END):
                    self._enter_initial_after_loss(inputs, now)
                    return
        self._advance(inputs, now, new_cycle)

    def _advance(self, inputs: NavigationInputs, now: float, new_cycle: bool) -> None:
        state = self._state
        left = inputs.left
        right = inputs.right
        if state == _INITIAL:
            if new_cycle:
                self._initial_target = self._initial_decision(left, right)
            if self._initial_target != _INITIAL and self._stopped:
                target = self._initial_target
                if self._resume_state != _INITIAL and target == self._resume_state:
                    continues = self._resume_continues
                    self._resume_state = _INITIAL
                    self._enter(target, inputs, now, continues=continues)
                else:
                    self._enter(target, inputs, now, continues=False)
        elif state in PASS_STATES:
            if left.valid or right.valid:
                self._steer(left, right, backward=state == _BACKWARD)
            if new_cycle:
                # A far row's end is not the corridor's end.
                left = self._tracked_end(self._corridor_row(left), self._end_left,
                                         self._end_scratch_left)
                right = self._tracked_end(self._corridor_row(right), self._end_right,
                                          self._end_scratch_right)
                limit, every = self._end_of_row_limit, self._end_of_row_every
                if state == _FORWARD:
                    fired = geometry.end_of_row_forward(left, right, limit, every)
                else:
                    fired = geometry.end_of_row_backward(left, right, limit, every)
                self._end_of_row_count = self._end_of_row_count + 1 if fired else 0
                if self._end_of_row_count >= self._navigation.end_of_row_cycles:
                    self._row_index += 1
                    if self._corridors_done():
                        self._stop_then(_LINEAR_STOP, _END, inputs, now)
                    else:
                        self._turn_left = self._next_turn_is_left()
                        self._stop_then(_LINEAR_STOP, _BEGIN[self._turn_left],
                                        inputs, now)
        elif state in _STOP_STATES:
            if self._stopped:
                self._enter(self._pending, inputs, now, continues=False)
        elif state in TURN_BEGIN_STATES:
            # A line joining stems of two rows seen end-on gives a false θ for a cycle:
            # trust θ only after odometry has rotated a share of the angle (0 = always).
            rotated = self._phase_angle >= self._navigation.turn_begin_min_rotation \
                * self._begin_angle
            if new_cycle and rotated and (left.valid or right.valid):
                theta = geometry.heading(left, right)
                done = theta >= self._begin_angle if self._turn_left \
                    else theta <= -self._begin_angle
                if done:
                    self._stop_then(_ANGULAR_STOP, _MID[self._turn_left], inputs, now)
        elif state in TURN_MID_STATES:
            # Turn Mid moves straight: distance × |sin θ at entry| is the travel across the
            # rows. Offsets (0 = off) bound where the intercept switch may fire: not before
            # the next row can be reached (a noisy fit of a distant row), and at the latest
            # when a row was crossed unseen (its first plants beyond the LiDAR's reach).
            lateral = self._phase_distance * self._mid_lateral_share
            navigation = self._navigation
            switched = new_cycle and self._intercept_switched(self._tracked_line(left, right))
            if (switched and lateral >= navigation.turn_mid_min_offset) \
                    or 0.0 < navigation.turn_mid_max_offset <= lateral:
                self._stop_then(_LINEAR_STOP, _MERGE[self._turn_left], inputs, now)
        elif state in TURN_MERGE_STATES and new_cycle and (left.valid or right.valid):
            theta = geometry.heading(left, right)
            merge_angle = self._navigation.turn_merge_angle
            done = theta <= -merge_angle if self._turn_left else theta >= merge_angle
            if done:
                after = _BACKWARD if self._sense > 0 else _FORWARD
                self._stop_then(_ANGULAR_STOP, after, inputs, now)
        # END holds (0, 0) until the next start().

    # ----------------------------------------------------------------- guards and helpers
    def _initial_decision(self, left: LineObservation, right: LineObservation) -> NavState:
        if not (left.valid or right.valid):
            return _INITIAL
        if self._corridors_done():
            return _END
        if self._resume_state != _INITIAL:
            return self._resume_state
        return _BACKWARD if geometry.lines_behind(left, right) else _FORWARD

    def _corridors_done(self) -> bool:
        return self._corridor_limit > 0 and self._row_index >= self._corridor_limit

    def _next_turn_is_left(self) -> bool:
        if self._navigation.turn_pattern == "left-only":
            return True
        first_left = self._navigation.turn_side == "left"
        # Serpentine: a forward pass turns to the configured side, a backward one mirrors it.
        return first_left if self._sense > 0 else not first_left

    def _moving_towards_positive_y(self) -> bool:
        return self._turn_left == (self._sense > 0)

    def _tracked_line(self, left: LineObservation, right: LineObservation) -> LineObservation:
        """Turn Mid tracks the line the robot moves away from."""
        return right if self._moving_towards_positive_y() else left

    def _intercept_switched(self, tracked: LineObservation) -> bool:
        if not tracked.valid:
            return False  # a missing tracked line is never stored
        navigation = self._navigation
        magnitude = abs(tracked.intercept)
        stored = self._stored_intercept
        if stored <= 0.0 and not self._corridor_row(tracked).valid:
            return False  # the first stored value is the row left, not one seen beyond it
        jump = navigation.intercept_update_max_jump
        if jump > 0.0 and not self._mid_confirmed and stored > 0.0:
            # The robot has not moved since entry: the first cycle only confirms the entry
            # value. When the two differ by a jump, one is a farther row seen while the
            # tracked one flickered out (a missing row never looks nearer): keep the smaller.
            self._mid_confirmed = True
            if abs(magnitude - stored) > jump:
                self._stored_intercept = min(magnitude, stored)
                return False
        if navigation.intercept_switch_min <= magnitude <= navigation.intercept_switch_ratio * stored:
            return True
        if magnitude >= navigation.intercept_update_ratio * stored:
            jump = navigation.intercept_update_max_jump
            if jump <= 0.0 or stored <= 0.0 or magnitude - stored <= jump:
                self._stored_intercept = magnitude
        return False

    def _corridor_row(self, line: LineObservation) -> LineObservation:
        """A line within ``pass_line_max_distance`` (0 = any), else a missing line.

        With plants missing in the near row, the nearest line on that side is the next row
        out: taken as a corridor row it would steer the robot into the missing one.
        """
        limit = self._navigation.pass_line_max_distance
        if limit <= 0.0 or not line.valid:
            return line
        distance = abs(line.intercept) / math.sqrt(1.0 + line.slope * line.slope)
        return line if distance <= limit else self._no_line

    def _tracked_end(self, line: LineObservation, tracker: RowEndTracker,
                     scratch: LineObservation) -> LineObservation:
        """``line`` with its row end as ``tracker`` believes it (end_of_row_max_jump)."""
        if self._navigation.end_of_row_max_jump <= 0.0 or not line.valid:
            return line
        forward = self._sense > 0
        measured = line.last_x if forward else line.first_x
        end = tracker.update(measured, self._phase_distance, self._sense)
        if not tracker.holding:
            return line
        scratch.copy_from(line)
        if forward:
            scratch.last_x = end
        else:
            scratch.first_x = end
        return scratch

    def _steer(self, left: LineObservation, right: LineObservation, backward: bool) -> None:
        # A far row says nothing of the robot's place in the corridor, but it is parallel to
        # the corridor's rows: its slope still counts for the orientation.
        position = geometry.fuzzy_position(self._corridor_row(left), self._corridor_row(right),
                                           self._navigation.single_line_distance)
        orientation = geometry.fuzzy_orientation(left, right, backward)
        wheel_left, wheel_right = self._steering(position, orientation)
        self._pass_left = _finite_fraction(wheel_left)
        self._pass_right = _finite_fraction(wheel_right)

    def _integrate(self, inputs: NavigationInputs, elapsed: float) -> None:
        """Odometry from the measured wheel speeds, held since the previous step."""
        speed_left = inputs.wheel_left_speed
        speed_right = inputs.wheel_right_speed
        if not (math.isfinite(speed_left) and math.isfinite(speed_right)):
            return
        self._phase_distance += abs(0.5 * (speed_left + speed_right)) * elapsed
        self._phase_angle += abs((speed_right - speed_left) / self._track_width) * elapsed
        if self._state in ROTATION_STATES:
            self._phase_time += elapsed

    def _detect_stop(self, inputs: NavigationInputs, now: float) -> None:
        """Stopped: both speeds below the threshold for the dwell, statuses after entry."""
        threshold = self._navigation.stop_speed_threshold
        if (inputs.wheel_sequence != self._entry_wheel_sequence
                and abs(inputs.wheel_left_speed) < threshold
                and abs(inputs.wheel_right_speed) < threshold):
            if not self._wheels_below:
                self._wheels_below = True
                self._below_since = now
            self._stopped = now - self._below_since >= self._navigation.stop_dwell_s
        else:
            self._wheels_below = False
            self._stopped = False
        if self._stopped:
            self._stopped_once = True

    # ----------------------------------------------------------------- transitions
    def _stop_then(self, stop_state: NavState, pending: NavState, inputs: NavigationInputs,
                   now: float) -> None:
        self._pending = pending
        self._enter(stop_state, inputs, now, continues=False)

    def _enter_initial_after_loss(self, inputs: NavigationInputs, now: float) -> None:
        """nothing_found: remember the interrupted phase, then wait in INITIAL."""
        self._remember_interrupted_phase()
        self._initial_target = _INITIAL
        self._nothing_found_count = 0
        self._enter(_INITIAL, inputs, now, continues=False)
        self._lost = True

    def _remember_interrupted_phase(self) -> None:
        """Re-entry ``resume``: the phase INITIAL continues when lines return."""
        state = self._state
        if state == _INITIAL:
            return  # already waiting: keep what was remembered
        if self._navigation.reentry == "resume":
            if state in _STOP_STATES:
                # The next phase had not begun yet: begin it fresh.
                self._resume_state = self._pending
                self._resume_continues = False
            else:
                self._resume_state = state
                self._resume_continues = True
        else:
            self._resume_state = _INITIAL

    def _enter(self, state: NavState, inputs: NavigationInputs, now: float,
               continues: bool) -> None:
        """Enter ``state``; ``continues`` resumes an interrupted phase with its memory."""
        self._state = state
        self._transitions += 1
        self._entry_time = now
        self._lost = False
        self._entry_wheel_sequence = inputs.wheel_sequence
        self._wheels_below = False
        self._stopped = False
        self._stopped_once = False
        if state in PASS_STATES:
            self._sense = 1 if state == _FORWARD else -1
            self._end_of_row_count = 0
            self._end_left.reset()
            self._end_right.reset()
            self._pass_left = self._pass_right = 0.0
            if inputs.left.valid or inputs.right.valid:
                self._steer(inputs.left, inputs.right, backward=state == _BACKWARD)
        if continues or state in _NO_PHASE_STATES:
            return
        # A phase begins: give-up odometry restarts.
        self._phase_distance = 0.0
        self._phase_angle = 0.0
        self._phase_time = 0.0
        if state in TURN_MID_STATES:
            # The row just left is a corridor row: a farther line (seen through a gap in it)
            # is not stored. No valid tracked line on entry: 0 makes the first valid one the
            # stored value.
            tracked = self._corridor_row(self._tracked_line(inputs.left, inputs.right))
            self._stored_intercept = abs(tracked.intercept) if tracked.valid else 0.0
            self._mid_confirmed = False
            valid = inputs.left.valid or inputs.right.valid
            theta = geometry.heading(inputs.left, inputs.right) if valid else self._begin_angle
            self._mid_lateral_share = abs(math.sin(theta))

    def _write_output(self) -> None:
        output = self._output
        state = self._state
        left = right = 0.0
        motion = _MOTION[state]
        if self._fault != _NO_FAULT:
            motion = _STOP
        elif state == _FORWARD:
            left, right = self._pass_left, self._pass_right
        elif state == _BACKWARD:
            left, right = -self._pass_left, -self._pass_right
        elif motion == _ROTATION:
            speed = self._navigation.turn_speed
            anticlockwise = self._turn_left == (state in TURN_BEGIN_STATES)
            left, right = (-speed, speed) if anticlockwise else (speed, -speed)
        elif state in TURN_MID_STATES:
            left = right = self._navigation.turn_speed * self._sense
        output.state = state
        output.left = left
        output.right = right
        output.motion = motion
        output.sense = self._sense
        output.row_index = self._row_index
        output.fault = self._fault
        output.transitions = self._transitions
