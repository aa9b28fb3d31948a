"""`rowpilot run` as a process on the loopback hub with the bench peers in another process.

SIGTERM mid-motion: exit code 0 and the last WHEEL_COMMAND of its flight recorder is speeds
0 with Enable 0. sd_notify: READY=1, WATCHDOG=1 ..., STOPPING=1 arrive in that order on a
unix datagram socket the test owns. Polls with generous deadlines (a loaded 2-core CI
machine); nothing waits a fixed time.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from drivers.can_database import load_database
from drivers.peer_encoders import WheelCommandDecoder
from tools.loopback_hub import LoopbackHub

WHEEL_COMMAND_ID = 0x200
PROJECT = Path(__file__).resolve().parents[1]


def rowpilot(*arguments: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "firmware.cli", *arguments], cwd=PROJECT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.fixture
def hub() -> Iterator[LoopbackHub]:
    with LoopbackHub(port=0) as running:
        yield running


def receive_notifications(listener: socket.socket, into: list[str], until: float) -> None:
    listener.settimeout(max(until - time.monotonic(), 0.01))
    with contextlib.suppress(TimeoutError):
        into.append(listener.recv(4096).decode())


def test_sigterm_mid_motion_ends_with_speeds_zero_enable_zero(
        hub: LoopbackHub, tmp_path: Path) -> None:
    address = f"127.0.0.1:{hub.port}"
    notify_path = str(tmp_path / "notify.sock")
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    listener.bind(notify_path)
    log_path = tmp_path / "flight.log"
    environment = {**os.environ, "NOTIFY_SOCKET": notify_path, "WATCHDOG_USEC": "1000000"}
    environment.pop("WATCHDOG_PID", None)
    service = rowpilot("run", "--hub", address, "--log", str(log_path), "--autostart",
                       env=environment)
    bench: subprocess.Popen[str] | None = None
    watcher: can.BusABC | None = None
    notifications: list[str] = []
    decoder = WheelCommandDecoder(load_database())
    try:
        deadline = time.monotonic() + 30.0
        while not any(message.startswith("READY=1") for message in notifications):
            assert service.poll() is None, service.communicate()[0]
            assert time.monotonic() < deadline, "no READY=1"
            receive_notifications(listener, notifications, time.monotonic() + 0.5)
        bench = rowpilot("bench", "--hub", address, "--duration", "60", "--quiet")
        watcher = can.Bus(interface="socketcand", channel="can0", host="127.0.0.1",
                          port=hub.port, ignore_config=True)
        deadline = time.monotonic() + 30.0
        while not (decoder.record.enable and decoder.record.left_speed > 0.2):
            assert service.poll() is None, service.communicate()[0]
            assert bench.poll() is None, bench.communicate()[0]
            assert time.monotonic() < deadline, "the robot never moved"
            message = watcher.recv(0.5)
            if message is not None and message.arbitration_id == WHEEL_COMMAND_ID:
                decoder.handle(message)
        service.send_signal(signal.SIGTERM)
        output, _ = service.communicate(timeout=20.0)
        assert service.returncode == 0, output
        deadline = time.monotonic() + 5.0
        while not any("STOPPING=1" in message for message in notifications):
            assert time.monotonic() < deadline, f"no STOPPING=1: {notifications}"
            receive_notifications(listener, notifications, deadline)
    finally:
        listener.close()
        if watcher is not None:
            watcher.shutdown()
        for process in (service, bench):
            if process is not None and process.poll() is None:
                process.send_signal(signal.SIGTERM)
                try:
                    process.communicate(timeout=10.0)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.communicate()

    kinds = [message.split("\n")[0] for message in notifications]
    assert kinds[0] == "READY=1" and kinds[-1] == "STOPPING=1", kinds
    assert set(kinds[1:-1]) == {"WATCHDOG=1"}, kinds  # the loop pinged (every 0.5 s)
    assert "rowpilot 0.1.0 starting" in output and "hash" in output

    commands = WheelCommandDecoder(load_database())
    speeds = []
    for message in can.LogReader(str(log_path)):
        if message.arbitration_id == WHEEL_COMMAND_ID and commands.handle(message):
            record = commands.record
            speeds.append((record.enable, record.left_speed, record.right_speed))
    assert any(enable and left > 0.2 for enable, left, _right in speeds), "moving in the log"
    assert speeds[-1] == (False, 0.0, 0.0)
