"""Every fault path of the runtime, the supervisor over CAN, boot and flood, on the virtual bus.

A real ``Runtime`` on python-can's ``virtual`` bus with a simulated clock (cycle k at
k·10 ms); the peers are the project's peer encoders. Each fault must command (0, 0) in the
very cycle it is detected (the WHEEL_COMMAND of that cycle, decoded on the bus), set its
bit in CONTROLLER_STATUS and be logged once.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import can
import pytest
from runtime_test_support import (
    CycleOutput,
    PluggableBus,
    RuntimeRig,
    make_config,
    moving,
    row_end_lines,
    stopped,
)

from drivers.can_database import load_database
from drivers.candump_log import CandumpWriter
from drivers.peer_encoders import WheelCommandDecoder
from firmware.fault_monitor import Fault
from firmware.nav_state import NavState
from firmware.supervisor import OperatorCommand, SupervisorState

WHEEL_COMMAND_ID = 0x200


@pytest.fixture(autouse=True)
def _propagate_logs(caplog: pytest.LogCaptureFixture) -> Iterator[None]:
    logger = logging.getLogger("rowpilot")
    previous = logger.propagate
    logger.propagate = True  # the service's configure_logging may have turned it off
    caplog.set_level(logging.INFO, logger="rowpilot")
    yield
    logger.propagate = previous


def raised_count(caplog: pytest.LogCaptureFixture, fault: Fault) -> int:
    assert fault.name
    return sum(1 for record in caplog.records
               if record.getMessage().startswith("fault raised")
               and fault.name in record.getMessage())


def assert_detected_and_stopped(rig: RuntimeRig, fault: Fault, limit: int = 500) -> CycleOutput:
    """Run until ``fault`` shows in CONTROLLER_STATUS; that cycle's command is (0, 0)."""
    previous = rig.last
    assert previous is not None and moving(previous), "the robot must move before the fault"
    for _ in range(limit):
        output = rig.cycle()
        if output.status.faults & fault:
            assert stopped(output), f"{fault.name}: wheels not stopped in the detection cycle"
            return output
        assert moving(output), f"stopped before {fault.name} was flagged: {output.status}"
    raise AssertionError(f"{fault.name} never raised")


def assert_logged_once_while_active(rig: RuntimeRig, caplog: pytest.LogCaptureFixture,
                                    fault: Fault, cycles: int = 50) -> None:
    for output in rig.run(cycles):
        assert output.status.faults & fault
        assert stopped(output)
    assert raised_count(caplog, fault) == 1


# -- boot and supervisor -------------------------------------------------------------------
def test_boot_is_disarmed_with_enable_off_and_zero_speeds() -> None:
    with RuntimeRig() as rig:
        for output in rig.run(20):
            assert output.status.supervisor == SupervisorState.DISARMED
            assert not output.wheel.enable
            assert stopped(output)
            assert output.status.nav_state == NavState.INITIAL


def test_start_pause_resume_stop_over_can() -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.command(OperatorCommand.PAUSE)
        paused = rig.cycle()
        assert paused.status.supervisor == SupervisorState.PAUSED
        assert stopped(paused) and paused.wheel.enable  # controlled stop, driver armed
        assert all(stopped(output) for output in rig.run(30))
        rig.command(OperatorCommand.RESUME)
        resumed = rig.cycle()
        assert resumed.status.supervisor == SupervisorState.RUNNING
        assert resumed.status.nav_state == NavState.INITIAL  # re-entry, waits for the stop
        rig.run_until(lambda output: output.status.nav_state == NavState.FORWARD and moving(output))
        rig.command(OperatorCommand.STOP)
        disarmed = rig.cycle()
        assert disarmed.status.supervisor == SupervisorState.DISARMED
        assert stopped(disarmed) and not disarmed.wheel.enable


def test_estop_is_immediate_and_latched_until_reset_and_start() -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.command(OperatorCommand.ESTOP)
        estop = rig.cycle()
        assert estop.status.supervisor == SupervisorState.ESTOP
        assert stopped(estop) and not estop.wheel.enable
        for command in (OperatorCommand.START, OperatorCommand.RESUME, OperatorCommand.STOP,
                        OperatorCommand.PAUSE):
            rig.command(command)
            output = rig.cycle()
            assert output.status.supervisor == SupervisorState.ESTOP, command.name
            assert stopped(output) and not output.wheel.enable
        rig.command(OperatorCommand.RESET)
        reset = rig.cycle()
        assert reset.status.supervisor == SupervisorState.DISARMED
        assert stopped(reset) and not reset.wheel.enable
        rig.command(OperatorCommand.START)
        assert rig.cycle().status.supervisor == SupervisorState.RUNNING
        rig.run_until(lambda output: moving(output) and output.wheel.enable)


def test_estop_followed_by_a_keepalive_in_the_same_cycle_is_not_lost() -> None:
    """Several OPERATOR_COMMAND frames can wait for one cycle; each is applied in order."""
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.command(OperatorCommand.ESTOP)
        rig.command(OperatorCommand.NONE)  # keep-alive right behind it
        output = rig.cycle()
        assert output.status.supervisor == SupervisorState.ESTOP
        assert stopped(output) and not output.wheel.enable


def test_operator_keepalive_timeout_pauses(caplog: pytest.LogCaptureFixture) -> None:
    config = make_config("timeouts:\n  operator_keepalive_s: 0.3\n")
    with RuntimeRig(config) as rig:
        rig.command(OperatorCommand.START)
        for _ in range(200):  # keep-alives at 10 Hz while it starts moving
            if rig.index % 10 == 0:
                rig.command(OperatorCommand.NONE)
            output = rig.cycle()
            assert not output.status.faults & Fault.OPERATOR_TIMEOUT
        assert moving(output)
        detected = assert_detected_and_stopped(rig, Fault.OPERATOR_TIMEOUT)
        assert detected.status.supervisor == SupervisorState.PAUSED
        assert_logged_once_while_active(rig, caplog, Fault.OPERATOR_TIMEOUT)
        rig.command(OperatorCommand.NONE)  # the operator is back: fault clears, still paused
        back = rig.cycle()
        assert not back.status.faults & Fault.OPERATOR_TIMEOUT
        assert back.status.supervisor == SupervisorState.PAUSED and stopped(back)
        rig.command(OperatorCommand.RESUME)
        assert rig.cycle().status.supervisor == SupervisorState.RUNNING


# -- perception ----------------------------------------------------------------------------
def test_perception_timeout_stops_and_recovery_restarts_from_initial(
        caplog: pytest.LogCaptureFixture) -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.script.perception = False
        detected = assert_detected_and_stopped(rig, Fault.PERCEPTION_TIMEOUT)
        assert detected.status.supervisor == SupervisorState.RUNNING
        assert_logged_once_while_active(rig, caplog, Fault.PERCEPTION_TIMEOUT)
        rig.script.perception = True
        recovery = rig.config.timeouts.recovery_cycles
        held = 0
        while True:
            output = rig.cycle()
            if not output.status.faults & Fault.PERCEPTION_TIMEOUT:
                break
            assert stopped(output)
            held += 1
            assert held < 200
        # cleared after recovery_cycles healthy perception cycles (one every 3 cycles)
        assert held >= 3 * (recovery - 1)
        assert output.status.nav_state == NavState.INITIAL and stopped(output)
        rig.run_until(lambda output: output.status.nav_state == NavState.FORWARD and moving(output))


@pytest.mark.parametrize(("sensor_state", "latency_ms"), [(2, 20.0), (0, 400.0)],
                         ids=["sensor-fault", "stale-cycle"])
def test_sensor_fault_and_stale_cycle_are_perception_faults(
        caplog: pytest.LogCaptureFixture, sensor_state: int, latency_ms: float) -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.script.sensor_state = sensor_state
        rig.script.latency_ms = latency_ms
        assert_detected_and_stopped(rig, Fault.PERCEPTION_FAULT, limit=PERCEPTION_LIMIT)
        assert_logged_once_while_active(rig, caplog, Fault.PERCEPTION_FAULT)
        rig.script.sensor_state = 0
        rig.script.latency_ms = 20.0
        output = rig.run_until(lambda output: not output.status.faults & Fault.PERCEPTION_FAULT)
        assert output.status.nav_state == NavState.INITIAL


PERCEPTION_LIMIT = 4  # the next perception cycle arrives within 3 control cycles


def test_degraded_sensor_scales_the_speed_in_the_same_cycle() -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        steady = rig.run(200)[-1]  # slew limit long over: full commanded speed
        assert steady.wheel.left_speed == pytest.approx(0.8, abs=0.002)
        rig.script.sensor_state = 1
        output = rig.run_until(lambda output: output.wheel.left_speed < 0.79, limit=4)
        scale = rig.config.gate.degraded_speed_scale
        assert output.wheel.left_speed == pytest.approx(0.8 * scale, abs=0.002)
        assert output.status.faults == 0
        rig.script.sensor_state = 0
        rig.run_until(lambda output: output.wheel.left_speed > 0.79, limit=400)


# -- motor driver --------------------------------------------------------------------------
def test_motor_status_timeout(caplog: pytest.LogCaptureFixture) -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.script.wheel_status = False
        detected = assert_detected_and_stopped(rig, Fault.MOTOR_TIMEOUT)
        assert detected.wheel.enable  # not latched: the driver stays armed
        assert_logged_once_while_active(rig, caplog, Fault.MOTOR_TIMEOUT)
        rig.script.wheel_status = True
        output = rig.run_until(lambda output: not output.status.faults & Fault.MOTOR_TIMEOUT)
        assert output.status.nav_state == NavState.INITIAL
        rig.run_until(lambda output: output.status.nav_state == NavState.FORWARD and moving(output))


def test_motor_fault_is_latched_until_reset(caplog: pytest.LogCaptureFixture) -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.script.motor_fault = True
        rig.script.motor_fault_code = 1  # overcurrent
        detected = assert_detected_and_stopped(rig, Fault.MOTOR_FAULT, limit=2)
        assert not detected.wheel.enable
        assert detected.status.supervisor == SupervisorState.FAULT
        assert_logged_once_while_active(rig, caplog, Fault.MOTOR_FAULT)
        rig.script.motor_fault = False  # the driver recovered: still latched
        rig.script.motor_fault_code = 0
        for output in rig.run(30):
            assert output.status.faults & Fault.MOTOR_FAULT and stopped(output)
            assert output.status.supervisor == SupervisorState.FAULT
        rig.command(OperatorCommand.START)  # START alone does not clear it
        assert rig.cycle().status.supervisor == SupervisorState.FAULT
        rig.command(OperatorCommand.RESET)
        reset = rig.cycle()
        assert reset.status.supervisor == SupervisorState.DISARMED
        assert not reset.status.faults & Fault.MOTOR_FAULT
        rig.command(OperatorCommand.START)
        rig.run_until(lambda output: output.status.nav_state == NavState.FORWARD and moving(output))


def test_stop_timeout_is_a_latched_fault(caplog: pytest.LogCaptureFixture) -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.script.lines = row_end_lines()
        rig.script.wheel_speeds = (0.5, 0.5)  # the wheels never report stopped
        rig.run_until(lambda output: output.status.nav_state == NavState.LINEAR_STOP, limit=20)
        entered = rig.now
        output = rig.run_until(lambda output: bool(output.status.faults & Fault.STOP_TIMEOUT),
                               limit=400)
        assert rig.now - entered == pytest.approx(rig.config.navigation.stop_timeout_s, abs=0.05)
        assert stopped(output) and not output.wheel.enable
        assert output.status.supervisor == SupervisorState.FAULT
        assert_logged_once_while_active(rig, caplog, Fault.STOP_TIMEOUT)
        rig.command(OperatorCommand.RESET)
        assert not rig.cycle().status.faults & Fault.STOP_TIMEOUT


# -- loop, bus, frames ---------------------------------------------------------------------
def test_sustained_loop_lag_is_a_latched_fault(caplog: pytest.LogCaptureFixture) -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        rig.runtime.timing.lagging = True  # set by the service loop's rate keeper
        cycles = rig.config.loop.lag_fault_cycles
        outputs = rig.run(cycles - 1)
        assert all(moving(output) for output in outputs)  # a short lag is tolerated
        rig.runtime.timing.lagging = True
        detected = rig.cycle()
        assert detected.status.faults & Fault.LOOP_OVERRUN
        assert stopped(detected) and not detected.wheel.enable
        assert detected.status.supervisor == SupervisorState.FAULT
        rig.runtime.timing.lagging = False
        assert_logged_once_while_active(rig, caplog, Fault.LOOP_OVERRUN)


def test_error_frames_on_the_bus_raise_a_bus_error(caplog: pytest.LogCaptureFixture) -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        limit = rig.config.timeouts.bus_error_limit
        bus_off = can.Message(arbitration_id=0x040, is_extended_id=True, is_error_frame=True,
                              data=bytes(8), dlc=8)
        for _ in range(limit + 1):
            rig.script.extra.append(bus_off)
        detected = assert_detected_and_stopped(rig, Fault.BUS_ERROR, limit=2)
        assert rig.port.error_frames == limit + 1 and rig.port.bus_off_events == limit + 1
        assert detected.wheel.enable
        assert_logged_once_while_active(rig, caplog, Fault.BUS_ERROR, cycles=20)
        output = rig.run_until(lambda output: not output.status.faults & Fault.BUS_ERROR,
                               limit=300)
        assert output.status.nav_state == NavState.INITIAL


def test_send_failures_raise_a_bus_error_and_the_bus_is_reopened(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """The interface disappears: every send fails (counted by BusPort), reopening fails
    with back-off; the commands the runtime tried to send are in its flight recorder."""
    interface = PluggableBus()
    log_path = tmp_path / "flight.log"
    with CandumpWriter(log_path, channel="vcan0") as recorder, \
            RuntimeRig(recorder=recorder, bus_factory=interface) as rig:
        rig.start_moving()
        moving_until = rig.now
        interface.plugged = False
        assert rig.port.bus is not None
        rig.port.bus.shutdown()
        for _ in range(20):
            rig.cycle()  # nothing arrives on the bus
        assert rig.port.send_failures > rig.config.timeouts.bus_error_limit
        assert raised_count(caplog, Fault.BUS_ERROR) == 1
        interface.plugged = True
        rig.run_until(lambda output: bool(output.frames), limit=600)
        # the first frames after the gap may repeat the last Counter the decoder saw
        # (4-bit counters after 16·k lost frames): judge by the next cycle
        output = rig.cycle()
        assert rig.port.reopens == 1
        assert output.status.faults & Fault.BUS_ERROR and stopped(output)
        rig.run_until(lambda output: not output.status.faults & Fault.BUS_ERROR, limit=300)
    decoder = WheelCommandDecoder(load_database())
    commands = []
    for message in can.LogReader(str(log_path)):
        if message.arbitration_id == WHEEL_COMMAND_ID and decoder.handle(message):
            commands.append((round(message.timestamp, 3), decoder.record.left_speed))
    unplugged = [speed for stamp, speed in commands if stamp > moving_until]
    detection = next(index for index, speed in enumerate(unplugged) if speed == 0.0)
    assert unplugged[:detection], "the robot was moving when the interface went away"
    # (0, 0) from the detection cycle on, in the cycle after the limit was crossed
    assert all(speed == 0.0 for speed in unplugged[detection:detection + 10])
    limit = rig.config.timeouts.bus_error_limit
    assert detection <= limit // 2 + 2  # two failed sends per cycle


def test_bad_frame_rate_raises_bad_frames(caplog: pytest.LogCaptureFixture) -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        good = rig.wheel_status.message(0.0, 0.0, True, False, 0, rig.now)
        corrupted = can.Message(timestamp=rig.now, arbitration_id=good.arbitration_id,
                                is_extended_id=False, data=bytes([good.data[0] ^ 0xFF])
                                + bytes(good.data[1:]), dlc=8)
        limit = rig.config.timeouts.bad_frame_limit
        rejected_before = rig.runtime.rejected_frames
        rig.script.extra.extend([corrupted] * (limit // 2))
        assert moving(rig.cycle())  # under the limit: counted only
        assert rig.runtime.rejected_frames == rejected_before + limit // 2
        rig.script.extra.extend([corrupted] * (limit // 2 + 1))
        detected = assert_detected_and_stopped(rig, Fault.BAD_FRAMES, limit=2)
        assert detected.wheel.enable
        assert_logged_once_while_active(rig, caplog, Fault.BAD_FRAMES, cycles=20)
        output = rig.run_until(lambda output: not output.status.faults & Fault.BAD_FRAMES,
                               limit=300)
        assert output.status.nav_state == NavState.INITIAL


def test_reset_while_disarmed_clears_a_latched_fault() -> None:
    with RuntimeRig() as rig:
        rig.run(3)
        for _ in range(rig.config.loop.lag_fault_cycles):
            rig.runtime.timing.lagging = True
            output = rig.cycle()
        assert output.status.faults & Fault.LOOP_OVERRUN
        rig.runtime.timing.lagging = False
        rig.command(OperatorCommand.RESET)
        output = rig.cycle()
        assert not output.status.faults & Fault.LOOP_OVERRUN
        rig.command(OperatorCommand.START)
        rig.run_until(lambda output: output.status.supervisor == SupervisorState.RUNNING
                      and moving(output))


def test_flood_beyond_max_frames_per_cycle_waits_for_the_next_cycle() -> None:
    """At most loop.max_frames_per_cycle frames are taken per cycle; the rest stay queued
    in the bus (python-can's queue, the SocketCAN socket buffer) in arrival order and are
    taken first by the next cycle, so the loop keeps its rate under a flood."""
    config = make_config("loop:\n  max_frames_per_cycle: 16\n")
    with RuntimeRig(config) as rig:
        rig.script.perception = False
        rig.script.wheel_status = False
        rig.run(2)
        flood = [rig.operator.message(OperatorCommand.NONE, 0, rig.now) for _ in range(40)]
        for message in flood:
            rig.send(message)
        before = rig.runtime.frames_received
        counts = []
        for _ in range(4):
            rig.cycle()
            counts.append(rig.runtime.frames_received - before)
        assert counts == [16, 32, 40, 40]
        assert rig.runtime.operator.command.sequence == 40  # none lost, in order
