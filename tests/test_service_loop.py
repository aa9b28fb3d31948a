"""The service loop on a simulated clock: same frames as stepping the runtime, lag, stop."""

from __future__ import annotations

import socket
from collections.abc import Callable
from pathlib import Path

import can
import pytest
from runtime_test_support import PERIOD, RuntimeRig

from drivers.can_database import load_database
from drivers.peer_encoders import ControllerStatusDecoder, WheelCommandDecoder
from firmware.clock import SimulatedClock
from firmware.fault_monitor import Fault
from firmware.service import ServiceLoop
from firmware.supervisor import OperatorCommand, SupervisorState
from firmware.systemd_notify import SystemdNotifier

START_INDEX = 3


class PeerClock(SimulatedClock):
    """Simulated time; on each sleep the peers read the last cycle's output and send the
    frames due at the deadline (the bench's rule: peers send before the cycle at t)."""

    def __init__(self, rig: RuntimeRig, late_fraction: float = 0.0,
                 hook: Callable[[int], None] | None = None) -> None:
        super().__init__(0.0)
        self.rig = rig
        self.late = late_fraction * PERIOD
        self.hook = hook
        self.frames: list[can.Message] = []  # everything the runtime sent

    def collect(self) -> list[can.Message]:
        self.frames.extend(self.rig.collect().frames)
        return self.frames

    def sleep_until(self, deadline: float) -> None:
        rig = self.rig
        self.collect()
        rig.index = round(deadline / PERIOD)
        if self.hook is not None:
            self.hook(rig.index)
        if rig.index == START_INDEX:
            rig.command(OperatorCommand.START)
        for message in rig.peer_frames(deadline):
            rig.send(message)
        super().sleep_until(deadline + self.late)


def frame_tuples(frames: list[can.Message]) -> list[tuple[int, float, bytes]]:
    return [(frame.arbitration_id, round(frame.timestamp, 9), bytes(frame.data))
            for frame in frames]


def test_service_loop_on_a_simulated_clock_sends_the_frames_of_direct_stepping() -> None:
    cycles = 300
    with RuntimeRig() as direct:
        sent: list[can.Message] = []
        for index in range(1, cycles + 1):  # the rate keeper's first deadline is one period
            direct.index = index
            if index == START_INDEX:
                direct.command(OperatorCommand.START)
            for message in direct.peer_frames(index * PERIOD):
                direct.send(message)
            direct.runtime.cycle(index * PERIOD)
            sent.extend(direct.collect().frames)
        direct.runtime.shutdown(cycles * PERIOD)
        sent.extend(direct.collect().frames)
    with RuntimeRig() as looped:
        clock = PeerClock(looped)
        loop = ServiceLoop(looped.runtime, clock)
        loop.run(duration_s=(cycles - 0.5) * PERIOD)
        looped_frames = clock.collect()
        assert loop.keeper.cycle == cycles
    assert frame_tuples(looped_frames) == frame_tuples(sent)
    assert any(frame.arbitration_id == 0x200 and any(frame.data[2:6]) for frame in sent)


def _decode(frames: list[can.Message]) -> list[tuple[int, int, bool, float]]:
    """(supervisor, faults, enable, left speed) per cycle."""
    database = load_database()
    wheel = WheelCommandDecoder(database)
    status = ControllerStatusDecoder(database)
    rows = []
    for frame in frames:
        if wheel.handle(frame):
            continue
        if status.handle(frame):
            rows.append((status.record.supervisor, status.record.faults, wheel.record.enable,
                         wheel.record.left_speed))
    return rows


def test_sustained_lateness_in_the_loop_raises_the_loop_fault() -> None:
    with RuntimeRig() as rig:
        clock = PeerClock(rig, late_fraction=0.8)  # every cycle 8 ms late at 100 Hz
        loop = ServiceLoop(rig.runtime, clock)
        loop.run(duration_s=1.0)
        rows = _decode(clock.collect())
        report = loop.keeper.report()
    assert report.p50_s == pytest.approx(0.008)
    assert report.lagging
    first = next(index for index, row in enumerate(rows) if row[1] & Fault.LOOP_OVERRUN)
    assert first == rig.config.loop.lag_fault_cycles - 1
    supervisor, _faults, enable, speed = rows[first]
    assert supervisor == SupervisorState.FAULT and not enable and speed == 0.0


def test_stop_request_and_a_failing_cycle_both_end_with_speeds_zero_enable_zero() -> None:
    for failing in (False, True):
        with RuntimeRig() as rig:
            loops: list[ServiceLoop] = []

            def hook(index: int, failing: bool = failing, loops: list[ServiceLoop] = loops
                     ) -> None:
                if index == 150:
                    if failing:
                        raise RuntimeError("a bug in a cycle")
                    loops[0].request_stop()  # what SIGTERM does

            clock = PeerClock(rig, hook=hook)
            loop = ServiceLoop(rig.runtime, clock)
            loops.append(loop)
            if failing:
                with pytest.raises(RuntimeError):
                    loop.run()
            else:
                loop.run()
            rows = _decode(clock.collect())
        assert any(row[3] > 0.0 and row[2] for row in rows), "it was moving"
        _supervisor, _faults, enable, speed = rows[-1]
        assert speed == 0.0 and not enable


def test_a_manager_that_does_not_read_never_blocks_the_loop(tmp_path: Path) -> None:
    address = str(tmp_path / "notify.sock")
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    listener.bind(address)
    notifier = SystemdNotifier({"NOTIFY_SOCKET": address, "WATCHDOG_USEC": "20000"})
    try:
        with RuntimeRig() as rig:
            loop = ServiceLoop(rig.runtime, PeerClock(rig), notifier)
            loop.run(duration_s=2.0)  # 200 pings, far more than the datagram queue holds
            assert loop.keeper.cycle == 200
    finally:
        notifier.close()
        listener.close()
    assert notifier.failures > 0


def test_watchdog_pings_come_from_the_loop(tmp_path: Path) -> None:
    address = str(tmp_path / "notify.sock")
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    listener.bind(address)
    listener.setblocking(False)
    notifier = SystemdNotifier({"NOTIFY_SOCKET": address, "WATCHDOG_USEC": "100000"})
    messages: list[str] = []

    def read_notifications(index: int = 0) -> None:
        while True:
            try:
                messages.append(listener.recv(256).decode())
            except BlockingIOError:
                return

    try:
        with RuntimeRig() as rig:
            loop = ServiceLoop(rig.runtime, PeerClock(rig, hook=read_notifications), notifier)
            loop.run(duration_s=1.0)
        read_notifications()
    finally:
        notifier.close()
        listener.close()
    assert notifier.failures == 0
    # half the 100 ms watchdog timeout: every 50 ms of loop time, 1 s → about 20 pings
    assert messages == ["WATCHDOG=1"] * len(messages)
    assert 19 <= len(messages) <= 21
