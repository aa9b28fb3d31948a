"""One `rowpilot run` and one `rowpilot bench --hub` as processes on a loopback hub.

The pieces the signal trials share: starting both, reading the controller's sd_notify
datagrams, telling from /proc when the controller catches SIGTERM, timing its exit to the
millisecond (a pidfd, not a polling wait), and reading the last WHEEL_COMMAND from the bus
frames the observer kept and from the flight recorder.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import can

from drivers.can_database import load_database
from drivers.peer_encoders import WheelCommandDecoder
from tools.reliability.bus_observer import ObservedFrame

PROJECT = Path(__file__).resolve().parents[2]
WHEEL_COMMAND_ID = 0x200
WHEEL_STATUS_ID = 0x210
CONTROLLER_STATUS_ID = 0x300


_PIDFDS: dict[int, int] = {}  # pid → pidfd, opened at the start: valid after the reaping


def rowpilot(arguments: list[str], output: Path, environment: dict[str, str] | None = None
             ) -> subprocess.Popen[bytes]:
    with output.open("wb") as stream:  # the child keeps its own copy of the descriptor
        process = subprocess.Popen([sys.executable, "-m", "firmware.cli", *arguments],
                                   cwd=PROJECT, env=environment, stdout=stream,
                                   stderr=subprocess.STDOUT)
    _PIDFDS[process.pid] = os.pidfd_open(process.pid)
    return process


def catches(pid: int, number: int) -> bool:
    """True once process ``pid`` has a handler for signal ``number`` (/proc SigCgt)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    for line in status.splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (number - 1) & 1)
    return False


def connected_to(pid: int, port: int) -> bool:
    """True once process ``pid`` holds an established TCP connection to 127.0.0.1:``port``
    (its socket inodes in /proc/PID/fd matched against /proc/net/tcp)."""
    inodes = set()
    try:
        for entry in Path(f"/proc/{pid}/fd").iterdir():
            with contextlib.suppress(OSError):
                target = os.readlink(entry)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        table = Path("/proc/net/tcp").read_text().splitlines()[1:]
    except OSError:
        return False
    for line in table:
        fields = line.split()
        remote, state, inode = fields[2], fields[3], fields[9]
        if state == "01" and inode in inodes and int(remote.split(":")[1], 16) == port:
            return True
    return False


class NotifyListener:
    """The unix datagram socket a controller's NOTIFY_SOCKET points to."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.messages: list[str] = []
        self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._socket.bind(str(path))

    def close(self) -> None:
        self._socket.close()
        with contextlib.suppress(OSError):
            self.path.unlink()

    def wait_for(self, prefix: str, deadline: float, alive: subprocess.Popen[bytes]) -> bool:
        while not any(message.startswith(prefix) for message in self.messages):
            if time.monotonic() >= deadline or alive.poll() is not None:
                return False
            self._socket.settimeout(min(max(deadline - time.monotonic(), 0.001), 0.1))
            with contextlib.suppress(TimeoutError):
                self.messages.append(self._socket.recv(4096).decode())
        return True


def wait_exit(process: subprocess.Popen[bytes], timeout_s: float) -> float | None:
    """The monotonic time the process ended (within a millisecond: its pidfd turns readable
    then, also when ``poll()`` has reaped it meanwhile), None after the timeout."""
    descriptor = _PIDFDS.get(process.pid)
    if descriptor is None:  # not started by rowpilot(): as precise as polling
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None
        return time.monotonic()
    ready, _, _ = select.select([descriptor], [], [], timeout_s)
    ended = time.monotonic()
    if not ready:
        return None
    process.wait()
    del _PIDFDS[process.pid]
    os.close(descriptor)
    return ended


def stop_process(process: subprocess.Popen[bytes], timeout_s: float = 10.0) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        if wait_exit(process, timeout_s) is None:
            process.kill()
    process.wait()


@dataclass(slots=True, frozen=True)
class CommandRecord:
    enable: bool
    left: float
    right: float

    def is_stop(self) -> bool:
        return not self.enable and self.left == 0.0 and self.right == 0.0


@dataclass(slots=True)
class CommandSummary:
    frames: int = 0
    rejected: int = 0  # frames the motor driver's validation refused
    enabled_frames: int = 0
    last: CommandRecord | None = None
    last_valid: bool = True  # the very last WHEEL_COMMAND frame passed validation


def summarize_commands(messages: list[can.Message]) -> CommandSummary:
    """The WHEEL_COMMANDs as the motor driver validates them (fresh counter state)."""
    decoder = WheelCommandDecoder(load_database())
    summary = CommandSummary()
    for message in messages:
        if message.arbitration_id != WHEEL_COMMAND_ID:
            continue
        summary.frames += 1
        summary.last_valid = decoder.handle(message)
        if not summary.last_valid:
            summary.rejected += 1
            continue
        record = decoder.record
        summary.last = CommandRecord(record.enable, record.left_speed, record.right_speed)
        summary.enabled_frames += record.enable
    return summary


def bus_commands(frames: list[ObservedFrame]) -> CommandSummary:
    return summarize_commands([frame.message for frame in frames])


def recorder_commands(path: Path) -> CommandSummary:
    """The flight recorder's WHEEL_COMMANDs (the log holds received and sent frames)."""
    if not path.exists():
        return CommandSummary()
    return summarize_commands(list(can.LogReader(str(path))))
