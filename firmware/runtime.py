"""The runtime: one control cycle at a given time — the embedding API.

``Runtime(config, port)`` joins the drivers (CAN), the navigation core (pure) and the safety
gate. ``cycle(now)`` drains at most ``loop.max_frames_per_cycle`` received frames from the
port (the rest stay queued in the bus for the next cycle), steps the supervisor, the fault
monitor and the state machine, passes the command through the gate and sends WHEEL_COMMAND
and CONTROLLER_STATUS stamped ``now``. The service, the bench and the replay all drive this
same object; only the clock and the port differ.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import can

from drivers.can_database import load_database
from drivers.candump_log import CandumpWriter
from drivers.controller_status import ControllerStatusEncoder
from drivers.message_state import MessageState
from drivers.motor_driver import MotorDriver
from drivers.operator_link import OperatorLink
from drivers.perception_board import PerceptionBoard
from firmware.config_schema import RuntimeConfig
from firmware.fault_monitor import Fault, FaultInputs, FaultMonitor
from firmware.nav_state import NavigationFault, NavState
from firmware.navigation_inputs import NavigationInputs
from firmware.safety_gate import GateOutput, SafetyGate
from firmware.state_machine import NavigationStateMachine
from firmware.supervisor import CoreAction, OperatorCommand, Supervisor, SupervisorState

log = logging.getLogger("rowpilot.runtime")

Steering = Callable[[float, float], tuple[float, float]]


class FramePort(Protocol):
    """Where frames come from and go to: a ``drivers.can_bus.BusPort`` or a replay sink."""

    send_failures: int  # counted, never raised: they feed the bus-error fault
    error_frames: int

    def receive(self, timeout: float) -> can.Message | None: ...

    def send(self, message: can.Message) -> bool: ...

    def reopen(self, now: float) -> bool: ...


CONTROLLER_NODE = "CONTROLLER"
_MOTOR_FAULT = int(Fault.MOTOR_FAULT)  # a plain int: IntFlag's & is a Python call per cycle


class NullPort:
    """A port with nothing to receive that keeps the frames sent (replay, tests)."""

    def __init__(self, sink: Callable[[can.Message], None] | None = None) -> None:
        self._sink = sink
        self.send_failures = 0
        self.error_frames = 0

    def receive(self, timeout: float) -> can.Message | None:
        return None

    def send(self, message: can.Message) -> bool:
        if self._sink is not None:
            self._sink(message)
        return True

    def reopen(self, now: float) -> bool:
        return True


@dataclass(slots=True)
class CycleTiming:
    """Set by the service loop before each cycle; zero in simulated time."""

    lagging: bool = False
    cycle_load: float = 0.0  # share of the period the previous cycle used


class Runtime:
    def __init__(self, config: RuntimeConfig, port: FramePort, steering: Steering | None = None,
                 recorder: CandumpWriter | None = None) -> None:
        self.config = config
        self.port = port
        self.recorder = recorder
        self.period = 1.0 / config.loop.rate_hz
        database = load_database()
        self.perception = PerceptionBoard(database)
        self.motor = MotorDriver(database)
        self.operator = OperatorLink(database)
        self.status_encoder = ControllerStatusEncoder(database)
        if steering is None:
            from firmware.fuzzy_controller import load_fuzzy_controller

            steering = load_fuzzy_controller(config.fuzzy)
        self.navigation = NavigationStateMachine(config.navigation, config.vehicle, steering)
        self.gate = SafetyGate(config.vehicle, config.gate, self.period)
        self.supervisor = Supervisor()
        self.faults = FaultMonitor(config.timeouts, config.loop)
        self.timing = CycleTiming()
        self.inputs = NavigationInputs()
        self.fault_inputs = FaultInputs()
        self.command: GateOutput = GateOutput()
        self.nav_state = NavState.INITIAL
        self.cycles = 0
        self.frames_received = 0
        self.frames_ignored = 0  # IDs we do not consume (including our own outputs)
        self.port_down_cycles = 0
        self._handlers: dict[int, Callable[[can.Message], bool]] = {}
        for handler_owner in (self.perception, self.motor, self.operator):
            for frame_id in handler_owner.states:
                self._handlers[frame_id] = handler_owner.handle
        self._receive_states: tuple[MessageState, ...] = tuple(
            state for owner in (self.perception, self.motor, self.operator)
            for state in owner.states.values())
        self._perception_sequence = 0  # last cycle copied into the navigation inputs
        self._fault_perception_sequence = 0  # last cycle the fault monitor has seen
        self._motor_sequence = 0
        self._operator_sequence = 0
        self._max_frames = config.loop.max_frames_per_cycle
        self._previous_step_time = math.nan  # the time of the last step (none yet)
        self._stall_gap = 1.5 * self.period  # cycles run on the deadline grid: > 1.5 periods
        # apart means at least one deadline was skipped
        self._operator_id = self.operator.codec.frame_id
        if config.supervisor.autostart:
            self._apply_command(OperatorCommand.START, 0)

    @staticmethod
    def receive_ids() -> tuple[int, ...]:
        """The IDs the controller consumes (receive filters), from the DBC's receivers."""
        return tuple(sorted(message.frame_id for message in load_database().messages
                            if CONTROLLER_NODE in message.receivers))

    # -- inputs -------------------------------------------------------------------------
    def receive(self, message: can.Message, now: float) -> None:
        """Hand one received frame to its driver (replay calls this directly).

        The frame is stamped with the time of the cycle that consumes it, whatever clock
        its interface stamped it with (socketcan: wall clock; bench: simulated time), so
        ages and timeouts use one time base and a recording replays cycle for cycle.
        After a gap of more than one period (the loop skipped a deadline: a stall) the
        frame may have waited in the queue since the previous cycle, so its age counts
        from then, the oldest it can be: a backlog that waited through a stall never looks
        fresh. Not the operator's: a queued keep-alive proves the panel was alive, and
        an ESTOP is acted on whatever its age. The recording keeps the consuming cycle's
        time.
        """
        message.timestamp = now
        self.frames_received += 1
        if self.recorder is not None:
            self.recorder.write(message)
        previous = self._previous_step_time
        if now - previous > self._stall_gap and message.arbitration_id != self._operator_id:
            message.timestamp = previous  # NaN before the first step: never taken
        handler = self._handlers.get(message.arbitration_id)
        if handler is None:
            self.frames_ignored += 1
            return
        if handler(message) and message.arbitration_id == self._operator_id:
            # Applied frame by frame: several commands may wait for one cycle (ESTOP then a
            # keep-alive), and only the last one would survive in the record.
            self._take_operator_command()

    def drain(self, now: float) -> int:
        """Take at most ``max_frames_per_cycle`` frames from the port; the rest wait."""
        count = 0
        while count < self._max_frames:
            message = self.port.receive(0.0)
            if message is None:
                break
            self.receive(message, now)
            count += 1
        return count

    @property
    def rejected_frames(self) -> int:
        """Everything refused, by any reason, plus the dropped perception cycles (report)."""
        total = self.perception.dropped_cycles
        for state in self._receive_states:
            total += sum(state.rejects)
        return total

    @property
    def bad_frames(self) -> int:
        """Frames refused for their own content (type, DLC, CRC, repeated counter, range):
        what the bad-frame rate counts. The valid frames of a cycle that never completed
        (INCOMPLETE_CYCLE) and the dropped cycle itself are the loss of one frame, which the
        perception timeout covers; counted with them, one corrupted perception frame was four
        "bad frames" and 1 % corruption raised BAD_FRAMES."""
        total = 0
        for state in self._receive_states:  # read every cycle: no sum over the lists
            total += state.refused
        return total

    # -- one cycle ------------------------------------------------------------------------
    def cycle(self, now: float) -> None:
        """Drain the port, then step at ``now`` (the service, bench and replay entry)."""
        if not self.port.reopen(now):  # a failed bus is reopened with back-off
            self.port_down_cycles += 1
        self.drain(now)
        self.step(now)

    def step(self, now: float) -> None:
        self.cycles += 1
        self._previous_step_time = now
        self._take_operator_command()  # frames handed to the drivers without receive()

        faults = self._update_faults(now)
        output = self.navigation.output
        moving_allowed = self.supervisor.running and faults == Fault.NONE
        if moving_allowed:
            self._fill_navigation_inputs()
            output = self.navigation.step(self.inputs, now)
            if output.fault:
                self._latch_navigation_fault(output.fault)
                moving_allowed = False
        self._track_state(output.state, now)

        scale = self.config.gate.degraded_speed_scale if self.faults.speed_scale_degraded else 1.0
        command = self.gate.apply(output.left, output.right, output.motion, moving_allowed, scale)
        command.enable = self.supervisor.enable and not (int(self.faults.active) & _MOTOR_FAULT)
        self.command = command
        self._send_outputs(now)

    def shutdown(self, now: float) -> None:
        """Last frames before exit: speeds 0 with Enable 0."""
        self.gate.reset()
        self.command.left_mps = 0.0
        self.command.right_mps = 0.0
        self.command.enable = False
        self._send_outputs(now)

    # -- internals ------------------------------------------------------------------------
    def _take_operator_command(self) -> None:
        operator = self.operator.command
        if operator.sequence != self._operator_sequence:
            self._operator_sequence = operator.sequence
            self._apply_command(operator.command, operator.row_count)

    def _apply_command(self, command: int, row_count: int) -> None:
        before = self.supervisor.state
        action = self.supervisor.command(command, row_count)
        if self.supervisor.state is not before:
            log.info("supervisor %s -> %s (%s)", before.name, self.supervisor.state.name,
                     _command_name(command))
        if self.supervisor.state is SupervisorState.DISARMED and (
                before in (SupervisorState.FAULT, SupervisorState.ESTOP)
                or command == OperatorCommand.RESET):
            # RESET clears latched faults, also one latched while DISARMED (loop lag at
            # boot), which would otherwise turn the next START into FAULT at once.
            self.faults.reset()
        if action is CoreAction.START:
            self.gate.reset()
            self.navigation.start(row_count)
        elif action is CoreAction.RESUME:
            self.navigation.resume()

    def _update_faults(self, now: float) -> Fault:
        inputs = self.fault_inputs
        snapshot = self.perception.snapshot
        inputs.perception_age = self.perception.age(now)
        inputs.new_perception_cycle = snapshot.sequence != self._fault_perception_sequence
        self._fault_perception_sequence = snapshot.sequence
        inputs.sensor_state = snapshot.sensor_state
        inputs.latency_ms = snapshot.latency_ms
        feedback = self.motor.feedback
        inputs.motor_status_age = now - feedback.receive_time
        inputs.motor_fault = feedback.fault
        inputs.operator_age = now - self.operator.command.receive_time
        inputs.loop_lagging = self.timing.lagging
        inputs.rejected_frames_total = self.bad_frames
        inputs.bus_errors_total = self.port.send_failures + self.port.error_frames
        faults = self.faults.update(inputs, now)
        if self.faults.raised:
            log.warning("fault raised: %s", _fault_names(self.faults.raised))
            if self.faults.raised & Fault.OPERATOR_TIMEOUT:
                self.supervisor.pause()
            if self.faults.active & (Fault.MOTOR_FAULT | Fault.LOOP_OVERRUN):
                self.supervisor.fault()
        if self.faults.cleared:
            log.info("fault cleared: %s", _fault_names(self.faults.cleared))
        if self.faults.restart_core and self.supervisor.running:
            log.info("inputs healthy again: navigation restarts from INITIAL")
            self.navigation.resume()
        return faults

    def _latch_navigation_fault(self, fault: NavigationFault) -> None:
        bits = Fault.STOP_TIMEOUT if fault & NavigationFault.STOP_TIMEOUT else Fault.NONE
        if fault & ~NavigationFault.STOP_TIMEOUT:
            bits |= Fault.NAVIGATION_GIVE_UP
        self.faults.latch(bits)
        log.warning("fault raised: %s (%s)", _fault_names(bits), repr(fault))
        self.supervisor.fault()

    def _fill_navigation_inputs(self) -> None:
        snapshot = self.perception.snapshot
        inputs = self.inputs
        if snapshot.sequence != self._perception_sequence:
            self._perception_sequence = snapshot.sequence
            inputs.left.copy_from(snapshot.left)
            inputs.right.copy_from(snapshot.right)
            inputs.perception_sequence = snapshot.sequence
        feedback = self.motor.feedback
        if feedback.sequence != self._motor_sequence:
            self._motor_sequence = feedback.sequence
            inputs.wheel_left_speed = feedback.left_speed
            inputs.wheel_right_speed = feedback.right_speed
            inputs.wheel_sequence = feedback.sequence
        inputs.row_count_override = self.supervisor.row_count

    def _track_state(self, state: NavState, now: float) -> None:
        if state is not self.nav_state:
            log.debug("t=%.3f navigation %s -> %s", now, self.nav_state.name, state.name)
            self.nav_state = state

    def _send_outputs(self, now: float) -> None:
        command = self.command
        wheel = self.motor.command_message(command.left_mps, command.right_mps, command.enable, now)
        output = self.navigation.output
        status = self.status_encoder.message(
            int(output.state), int(self.supervisor.state), 0 if output.sense > 0 else 1,
            int(self.faults.active), output.row_index,
            min(self.timing.cycle_load * 100.0, 127.5), now)
        for message in (wheel, status):
            self.port.send(message)
            if self.recorder is not None:
                self.recorder.write(message)


def _fault_names(faults: Fault) -> str:
    return ", ".join(fault.name or "?" for fault in Fault if fault and fault in faults)


def _command_name(command: int) -> str:
    try:
        return OperatorCommand(command).name
    except ValueError:
        return f"command {command}"
