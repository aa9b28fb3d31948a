"""A stop signal during `rowpilot run`'s start-up: exit 0, and once the bus is open the last
WHEEL_COMMAND is speeds 0 with Enable 0.

Before the fix the handlers were installed just before READY=1: SIGTERM during the imports,
the configuration, the fuzzy table or the bus connect killed the process (status -15) and
SIGINT raised KeyboardInterrupt. Here the bus is a socketcand server the test holds in the
handshake, so the signal arrives while the controller is inside the bus's connect; the
controller's own catching of the signal is read from /proc (SigCgt), so no test waits a
fixed time. Polls with generous deadlines (a loaded 2-core CI machine).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from drivers.can_database import load_database
from drivers.peer_encoders import WheelCommandDecoder
from firmware.stop_request import StopRequest
from tools.loopback_hub import LoopbackHub, parse_send
from tools.reliability.bus_observer import BusObserver
from tools.reliability.controller_process import (
    NotifyListener,
    bus_commands,
    catches,
    rowpilot,
    stop_process,
)

PROJECT = Path(__file__).resolve().parents[1]
WHEEL_COMMAND_ID = 0x200


def test_stop_request_keeps_the_first_signal() -> None:
    previous = {number: signal.getsignal(number) for number in (signal.SIGTERM, signal.SIGINT)}
    try:
        stop = StopRequest().install()
        assert not stop.requested and stop.signal_name == "none"
        os.kill(os.getpid(), signal.SIGINT)  # handled: no KeyboardInterrupt
        os.kill(os.getpid(), signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        while not stop.requested:
            assert time.monotonic() < deadline
            time.sleep(0.001)
        assert stop.signal_name == "SIGINT"
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def read_until(connection: socket.socket, buffer: bytearray, deadline: float) -> bool:
    """Appends what arrives to ``buffer``; False at end of stream."""
    connection.settimeout(max(deadline - time.monotonic(), 0.01))
    chunk = connection.recv(65536)
    buffer.extend(chunk)
    return bool(chunk)


@pytest.mark.parametrize("number", [signal.SIGTERM, signal.SIGINT])
def test_signal_during_the_bus_connect_sends_the_stop_frame_and_exits_0(
        number: signal.Signals) -> None:
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    server.settimeout(60.0)
    port = server.getsockname()[1]
    controller = subprocess.Popen(
        [sys.executable, "-m", "firmware.cli", "run", "--hub", f"127.0.0.1:{port}",
         "--autostart"], cwd=PROJECT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    try:
        connection, _address = server.accept()  # the controller is in the bus's connect
        # SIGTERM: Python itself catches SIGINT (KeyboardInterrupt) from its start
        assert catches(controller.pid, signal.SIGTERM), "the stop signals are not caught yet"
        controller.send_signal(number)
        deadline = time.monotonic() + 30.0
        received = bytearray()
        connection.sendall(b"< hi >")
        while b"< open" not in received:
            assert read_until(connection, received, deadline), received
        connection.sendall(b"< ok >")
        while b"< rawmode >" not in received:
            assert read_until(connection, received, deadline), received
        connection.sendall(b"< ok >")
        while read_until(connection, received, deadline):
            assert time.monotonic() < deadline, "the controller did not end"
        connection.close()
        output, _ = controller.communicate(timeout=30.0)
    finally:
        server.close()
        if controller.poll() is None:
            controller.kill()
            controller.communicate()
    assert controller.returncode == 0, output
    assert "Traceback" not in output, output
    decoder = WheelCommandDecoder(load_database())
    commands = []
    for line in received.decode("ascii").split(">"):
        command = line.strip().lstrip("<").strip()
        if not command.startswith("send "):
            continue
        frame_id_text, _stamp, data = parse_send(command)
        if int(frame_id_text, 16) != WHEEL_COMMAND_ID:
            continue
        message = can.Message(arbitration_id=WHEEL_COMMAND_ID, data=data,
                              is_extended_id=False)
        assert decoder.handle(message), f"invalid WHEEL_COMMAND {data.hex()}"
        record = decoder.record
        commands.append((record.enable, record.left_speed, record.right_speed))
    assert commands, f"no WHEEL_COMMAND after the stop during the connect: {received!r}"
    assert commands[-1] == (False, 0.0, 0.0)
    assert all(not enable for enable, _left, _right in commands)  # never enabled


def test_a_burst_of_signals_until_the_end_still_exits_0_after_the_stop_frames(
        tmp_path: Path) -> None:
    """SIGTERM every millisecond from READY=1 until the process has ended: one of them lands
    in the interpreter's finalization, which put Python-handled signals back to SIG_DFL
    (status -15 after a clean stop) before the service ignored them once done."""
    with LoopbackHub(port=0) as hub, BusObserver(hub.port) as observer:
        notify = NotifyListener(tmp_path / "notify.sock")
        environment = {**os.environ, "NOTIFY_SOCKET": str(notify.path)}
        environment.pop("WATCHDOG_USEC", None)
        start = observer.count()
        controller = rowpilot(["run", "--hub", f"127.0.0.1:{hub.port}", "--autostart"],
                              tmp_path / "controller.out", environment)
        try:
            assert notify.wait_for("READY=1", time.monotonic() + 60.0, controller), \
                (tmp_path / "controller.out").read_text()
            deadline = time.monotonic() + 30.0
            signals = 0
            while controller.poll() is None:
                assert time.monotonic() < deadline, "no exit under a burst of SIGTERM"
                with contextlib.suppress(ProcessLookupError):
                    controller.send_signal(signal.SIGTERM)
                    signals += 1
                time.sleep(0.001)
        finally:
            notify.close()
            stop_process(controller)
        while hub.client_count > 1:  # the controller's frames are all forwarded
            assert time.monotonic() < deadline
            time.sleep(0.01)
        end = observer.sync(deadline)
        summary = bus_commands(observer.slice(start, end))
    output = (tmp_path / "controller.out").read_text()
    assert controller.returncode == 0, (signals, output)
    assert summary.frames > 0 and summary.last is not None and summary.last.is_stop(), summary
    assert summary.last_valid and summary.rejected == 0, summary


def test_the_cli_and_the_service_share_one_request_and_give_the_handlers_back(
        tmp_path: Path) -> None:
    """`run` installs the request before parsing; the service takes the same one (a signal
    in between is kept); a refused configuration puts the caller's handlers back."""
    from firmware.cli import main
    from firmware.stop_request import install_for_process

    before = {number: signal.getsignal(number) for number in (signal.SIGTERM, signal.SIGINT)}
    try:
        first = install_for_process()
        assert install_for_process() is first
        first.restore()
        assert install_for_process() is not first
        install_for_process().restore()
        assert {number: signal.getsignal(number) for number in before} == before
        bad = tmp_path / "bad.yaml"
        bad.write_text("loop:\n  rate_hz: 5\n")
        assert main(["run", "--config", str(bad)]) == 2
        assert {number: signal.getsignal(number) for number in before} == before
    finally:
        for number, handler in before.items():
            signal.signal(number, handler)
