"""Security (issue 8): the controller acts only on the contract's IDs, an OPERATOR_COMMAND
with bad E2E is ignored and counted, and a frame flood does not starve the real loop.

A real ``Runtime`` on python-can's ``virtual`` bus (``RuntimeRig``), simulated clock, except
for the flood, which runs the real ``ServiceLoop`` in real time
(``tools.reliability.flood_loop``; figures in docs/reliability/security.md).
"""

from __future__ import annotations

import random
from collections.abc import Callable
from pathlib import Path

import can
from runtime_test_support import PERIOD, CycleOutput, RuntimeRig, make_config, moving, stopped

from drivers.can_database import load_database
from drivers.candump_log import CandumpWriter
from drivers.e2e_crc import profile2_crc
from drivers.message_state import RejectReason
from drivers.motor_driver import MotorDriver
from firmware.fault_monitor import Fault
from firmware.runtime import Runtime
from firmware.supervisor import OperatorCommand, SupervisorState
from tools.reliability.flood_loop import failures, run_flood

START_INDEX = 3
CYCLES = 300

Injection = Callable[[RuntimeRig, list[can.Message]], list[can.Message]]


def _copy(message: can.Message, **changes: object) -> can.Message:
    fields: dict[str, object] = {"timestamp": message.timestamp,
                                 "arbitration_id": message.arbitration_id,
                                 "is_extended_id": False, "data": bytearray(message.data),
                                 "dlc": message.dlc}
    fields.update(changes)
    return can.Message(check=False, **fields)  # type: ignore[arg-type]


def _cycle(rig: RuntimeRig, inject: Injection | None) -> CycleOutput:
    """``RuntimeRig.cycle`` with ``inject``'s frames sent *before* the valid ones."""
    now = rig.index * PERIOD
    rig.now = now
    frames = rig.peer_frames(now)
    if rig.index == START_INDEX:
        frames.append(rig.operator.message(OperatorCommand.START, 0, now))
    for message in (inject(rig, frames) if inject else []) + frames:
        rig.send(message)
    rig.runtime.cycle(now)
    rig.index += 1
    rig.now = rig.index * PERIOD
    return rig.collect()


def _outputs(rig: RuntimeRig, inject: Injection | None) -> list[list[tuple[int, bytes]]]:
    return [[(frame.arbitration_id, bytes(frame.data)) for frame in _cycle(rig, inject).frames]
            for _ in range(CYCLES)]


def _compare(inject: Injection) -> tuple[RuntimeRig, RuntimeRig]:
    with RuntimeRig() as plain, RuntimeRig() as attacked:
        expected = _outputs(plain, None)
        observed = _outputs(attacked, inject)
    assert any(moving_frame(cycle) for cycle in expected), "the robot must move in the run"
    assert observed == expected
    return plain, attacked


def moving_frame(cycle: list[tuple[int, bytes]]) -> bool:
    return any(frame_id == 0x200 and any(data[2:6]) for frame_id, data in cycle)


# -- only the contract's IDs ---------------------------------------------------------------
def test_frames_on_other_ids_change_nothing_and_are_counted_as_ignored() -> None:
    """Every cycle 20 frames on IDs the controller does not consume: neighbours of ours,
    spoofed WHEEL_COMMAND / CONTROLLER_STATUS with a valid E2E, extended IDs whose low 11
    bits are ours. Same WHEEL_COMMAND and CONTROLLER_STATUS bytes as without them."""
    draw = random.Random(8)
    ours = set(Runtime.receive_ids())
    neighbours = sorted({frame_id + offset for frame_id in ours for offset in (-1, 1, 0x400)}
                        - ours)
    injected = 0
    spoof = MotorDriver(load_database())  # another node's WHEEL_COMMAND encoder

    def inject(rig: RuntimeRig, frames: list[can.Message]) -> list[can.Message]:
        nonlocal injected
        extra = []
        for _ in range(20):
            choice = draw.random()
            if choice < 0.4:
                extra.append(can.Message(arbitration_id=draw.choice(neighbours),
                                         is_extended_id=False, data=draw.randbytes(8)))
            elif choice < 0.7:  # our outputs, spoofed by another node, valid E2E
                extra.append(_copy(spoof.command_message(3.0, -3.0, True, rig.now)))
            else:
                low = draw.choice(sorted(ours))
                extra.append(_copy(draw.choice(frames),
                                   arbitration_id=(draw.randrange(1, 1 << 18) << 11) | low,
                                   is_extended_id=True))
        injected += len(extra)
        return extra

    plain, attacked = _compare(inject)
    assert attacked.runtime.frames_ignored - plain.runtime.frames_ignored == injected
    assert attacked.runtime.rejected_frames == plain.runtime.rejected_frames


def test_extended_fd_and_remote_twins_of_our_frames_are_rejected_and_change_nothing() -> None:
    """A twin of a valid frame (same ID number and payload, same Counter) as a 29-bit,
    FD or remote frame is sent just before the original: it must be rejected as the wrong
    frame type and must not use up the original's Counter. One twin every 10 cycles keeps
    the reject rate under the bad-frames limit, so the outputs stay identical; three twins
    of the START come right before it."""
    variants = ({"is_extended_id": True}, {"is_fd": True}, {"is_remote_frame": True,
                                                            "data": bytearray(), "dlc": 8})
    injected = 0

    def inject(rig: RuntimeRig, frames: list[can.Message]) -> list[can.Message]:
        nonlocal injected
        if rig.index == START_INDEX:
            start = frames[-1]
            twins = [_copy(start, **variant) for variant in variants]
        elif rig.index % 10 == 0 and frames:
            twins = [_copy(frames[rig.index % len(frames)],
                           **variants[(rig.index // 10) % len(variants)])]
        else:
            twins = []
        injected += len(twins)
        return twins

    plain, attacked = _compare(inject)
    rejected = sum(state.rejects[RejectReason.WRONG_FRAME_TYPE]
                   for owner in (attacked.runtime.perception, attacked.runtime.motor,
                                 attacked.runtime.operator) for state in owner.states.values())
    assert injected > 25 and rejected == injected
    assert plain.runtime.rejected_frames == 0


def test_twins_of_a_start_do_not_start_the_robot() -> None:
    with RuntimeRig() as rig:
        rig.run(3)
        start = rig.operator.message(OperatorCommand.START, 0, rig.now)
        for variant in ({"is_extended_id": True}, {"is_fd": True},
                        {"is_remote_frame": True, "data": bytearray()}):
            rig.send(_copy(start, **variant))
        for output in rig.run(20):
            assert output.status.supervisor == SupervisorState.DISARMED
            assert not output.wheel.enable
        assert rig.runtime.operator.state.rejects[RejectReason.WRONG_FRAME_TYPE] == 3
        rig.send(start)  # the original (its Counter was not used up by the twins)
        assert rig.cycle().status.supervisor == SupervisorState.RUNNING


def test_a_burst_of_rejected_twins_over_the_limit_stops_the_wheels() -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        limit = rig.config.timeouts.bad_frame_limit
        status = rig.wheel_status.message(0.5, 0.5, True, False, 0, rig.now)
        rig.script.extra.extend(_copy(status, is_extended_id=True) for _ in range(limit + 1))
        output = rig.cycle()
        assert output.status.faults & Fault.BAD_FRAMES and stopped(output)


# -- OPERATOR_COMMAND with bad E2E -------------------------------------------------------------
def _bad_crc(message: can.Message) -> can.Message:
    data = bytearray(message.data)
    data[0] ^= 0x5A
    return _copy(message, data=data)


def _crc_of_another_data_id(message: can.Message) -> can.Message:
    """A right CRC, but for another message's data ID (a payload moved to our ID)."""
    data = bytearray(message.data)
    data[0] = profile2_crc(data, 0x20)
    return _copy(message, data=data)


def test_a_start_with_bad_e2e_does_not_start_and_is_counted() -> None:
    with RuntimeRig() as rig:
        rig.run(3)
        operator = rig.runtime.operator.state
        start = rig.operator.message(OperatorCommand.START, 0, rig.now, counter=5)
        rig.send(_bad_crc(start))
        rig.send(_crc_of_another_data_id(rig.operator.message(OperatorCommand.START, 0,
                                                              rig.now, counter=6)))
        for output in rig.run(10):
            assert output.status.supervisor == SupervisorState.DISARMED
            assert not output.wheel.enable and not moving(output)
        assert operator.rejects[RejectReason.BAD_CRC] == 2
        assert rig.runtime.supervisor.rejected_commands == 0  # never reached the supervisor
        rig.send(start)
        assert rig.cycle().status.supervisor == SupervisorState.RUNNING


def test_an_operator_command_repeating_the_last_counter_is_ignored() -> None:
    with RuntimeRig() as rig:
        rig.run(3)
        rig.send(rig.operator.message(OperatorCommand.START, 0, rig.now, counter=9))
        assert rig.cycle().status.supervisor == SupervisorState.RUNNING
        rig.send(rig.operator.message(OperatorCommand.STOP, 0, rig.now, counter=9))
        assert rig.cycle().status.supervisor == SupervisorState.RUNNING
        assert rig.runtime.operator.state.rejects[RejectReason.REPEATED_COUNTER] == 1
        rig.send(rig.operator.message(OperatorCommand.STOP, 0, rig.now, counter=10))
        assert rig.cycle().status.supervisor == SupervisorState.DISARMED


def test_a_corrupted_estop_is_not_trusted_the_next_valid_one_stops_at_once() -> None:
    """A frame whose E2E is wrong cannot be told from noise: its Command is not read, so a
    corrupted ESTOP neither stops nor does anything else; it is counted. The panel repeats
    ESTOP (keep-alive ≥ 2 Hz) and the next valid one stops in its own cycle."""
    with RuntimeRig() as rig:
        rig.start_moving()
        operator = rig.runtime.operator.state
        estop = rig.operator.message(OperatorCommand.ESTOP, 0, rig.now)
        rig.send(_bad_crc(estop))
        output = rig.cycle()
        assert output.status.supervisor == SupervisorState.RUNNING and moving(output)
        assert operator.rejects[RejectReason.BAD_CRC] == 1
        rig.send(estop)
        output = rig.cycle()
        assert output.status.supervisor == SupervisorState.ESTOP
        assert stopped(output) and not output.wheel.enable


def test_a_panel_sending_only_corrupted_frames_stops_the_robot() -> None:
    """Nothing from a broken panel is trusted, yet the robot does not drive on: at ≥ 21
    rejected frames per second the bad-frames fault stops the wheels; below that rate the
    operator keep-alive timeout (when configured) pauses it."""
    with RuntimeRig() as rig:  # a panel spamming corrupted ESTOPs at 50 Hz
        rig.start_moving()
        estop = rig.operator.message(OperatorCommand.ESTOP, 0, rig.now)
        for index in range(100):
            if index % 2 == 0:
                rig.script.extra.append(_bad_crc(estop))
            output = rig.cycle()
            if output.status.faults & Fault.BAD_FRAMES:
                break
        assert output.status.faults & Fault.BAD_FRAMES and stopped(output)
        assert index < 50  # within one bad-frame window
    config = make_config("timeouts:\n  operator_keepalive_s: 0.5\n")
    with RuntimeRig(config) as rig:  # a panel whose keep-alives all arrive corrupted (5 Hz)
        rig.run(3)
        rig.command(OperatorCommand.START)
        output = rig.run_until(lambda output: moving(output))
        keepalive = rig.operator.message(OperatorCommand.NONE, 0, rig.now)
        for index in range(100):
            if index % 20 == 0:
                rig.script.extra.append(_bad_crc(keepalive))
            output = rig.cycle()
            if output.status.supervisor == SupervisorState.PAUSED:
                break
        assert output.status.faults & Fault.OPERATOR_TIMEOUT and stopped(output)
        assert not output.status.faults & Fault.BAD_FRAMES


# -- the flood, in real time -----------------------------------------------------------------
FLOOD_SECONDS = 4.0
FLOOD_RATE = 40_000.0  # ten times a 500 kbit/s bus


def test_a_flood_at_ten_times_bus_capacity_does_not_starve_the_loop() -> None:
    result = run_flood(FLOOD_SECONDS, FLOOD_RATE)
    config = make_config()
    assert failures(result, config) == []
    # the flood happened, and every one of its frames was filtered out before the runtime
    assert result.flood_fps > 10_000
    assert result.filtered_frames >= result.flood_frames - result.final_queue_depth
    assert result.final_queue_depth < 0.05 * result.flood_frames  # no unbounded growth
    # the loop kept running and drained at most its limit per cycle
    assert result.cycles >= 0.5 * result.nominal_cycles
    assert result.cycles + result.overruns >= 0.95 * result.nominal_cycles
    assert result.max_frames_handled <= config.loop.max_frames_per_cycle
    # the valid traffic got through and the robot moved on it, never on old input
    assert result.perception_cycles_used >= 0.8 * result.perception_cycles_sent
    assert result.moving_cycles > 0
    # The runtime measures an input's age from the cycle that consumed it, so a frame that
    # waited in the queue is older than the runtime believes by that wait. The wait is at
    # most the longest time the loop did not run (no backlog behind the flood): the true
    # age of what it moves on stays under the timeout plus that gap and one period.
    assert result.max_cycle_gap_ms < 500.0
    slack_ms = result.max_cycle_gap_ms + PERIOD * 1e3
    assert result.max_motor_age_moving_ms <= config.timeouts.motor_status_s * 1e3 + slack_ms
    assert result.max_perception_age_moving_ms <= config.timeouts.perception_s * 1e3 + slack_ms
    assert result.rejected_frames == 0


# -- after a stall of the loop, queued inputs are aged from the cycle before the stall ------
STALL_CYCLES = 50  # a 500 ms stall of the loop (GIL, scheduler, swap)


def test_after_a_loop_stall_the_oldest_queued_inputs_do_not_move_the_robot() -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        stall_start = rig.now
        for _ in range(STALL_CYCLES):  # the peers go on sending, no cycle runs
            for message in rig.peer_frames(rig.index * PERIOD):
                rig.send(message)
            rig.index += 1
        now = rig.index * PERIOD
        rig.runtime.cycle(now)
        output = rig.collect()
        consumed = rig.runtime.frames_received
        assert now - stall_start >= STALL_CYCLES * PERIOD and consumed > 0
        # the 64 oldest frames were sent in the first ~32 cycles of the stall: the newest
        # WHEEL_STATUS among them is older than timeouts.motor_status_s
        assert not moving(output)


def _stall(rig: RuntimeRig, cycles: int) -> CycleOutput:
    """The peers go on sending for ``cycles`` periods while no cycle runs; then one cycle."""
    for _ in range(cycles):
        for message in rig.peer_frames(rig.index * PERIOD):
            rig.send(message)
        rig.index += 1
    now = rig.index * PERIOD
    rig.runtime.cycle(now)
    rig.index += 1
    rig.now = rig.index * PERIOD
    return rig.collect()


def test_a_stall_shorter_than_the_timeouts_does_not_stop_the_robot() -> None:
    """50 ms (4 skipped deadlines): the inputs are at most 50 ms old, under every timeout."""
    with RuntimeRig() as rig:
        rig.start_moving()
        output = _stall(rig, 5)
        assert moving(output) and rig.runtime.faults.active == Fault.NONE


def test_after_a_long_stall_the_robot_stops_then_recovers_on_fresh_inputs() -> None:
    with RuntimeRig() as rig:
        rig.start_moving()
        output = _stall(rig, STALL_CYCLES)
        assert stopped(output)
        assert rig.runtime.faults.active & Fault.MOTOR_TIMEOUT
        assert rig.runtime.faults.active & Fault.PERCEPTION_TIMEOUT
        # The operator's keep-alives queued through the stall are not aged: no pause.
        assert rig.runtime.supervisor.state is SupervisorState.RUNNING
        recovered = rig.run_until(moving, limit=200)
        assert recovered.wheel.enable and rig.runtime.faults.active == Fault.NONE


def test_the_recording_keeps_the_consuming_cycle_time_after_a_stall(tmp_path: Path) -> None:
    """A frame re-aged after a stall is still written at the cycle that consumed it, so a
    replay feeds it to the same cycle."""
    log = tmp_path / "stall.log"
    writer = CandumpWriter(log)
    with RuntimeRig(recorder=writer) as rig:
        rig.start_moving()
        before = writer.frames
        _stall(rig, STALL_CYCLES)
        writer.close()
        consuming = (rig.index - 1) * PERIOD
        assert rig.runtime.motor.feedback.receive_time < consuming - 0.4  # re-aged
    lines = log.read_text(encoding="ascii").splitlines()[before:]
    assert lines and all(line.startswith(f"({consuming:.6f})") for line in lines)
