"""Spawning the figures' processes: the hub with its traffic, `rowpilot run`, sd_notify.

Every child is started with ``subprocess.Popen`` from the project directory with this
interpreter (``sys.executable``) and the caller's environment, so the anchors and the
firmware are spawned the same way. A child is always ended by the caller (``stop``): SIGTERM,
then SIGKILL after a grace period.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from tools.perf.hub_traffic import READY_PREFIX

PROJECT = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 60.0  # generous: a loaded 2-core machine


def spawn(arguments: Sequence[str], environment: dict[str, str] | None = None,
          capture: bool = True) -> subprocess.Popen[str]:
    """``python ARGUMENTS`` from the project directory; stdout and stderr merged."""
    return subprocess.Popen(
        [sys.executable, *arguments], cwd=PROJECT, env=environment, text=True,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE if capture else subprocess.DEVNULL,
        stderr=subprocess.STDOUT if capture else subprocess.DEVNULL)


def stop(process: subprocess.Popen[str], grace_s: float = 10.0) -> str:
    """SIGTERM, wait, SIGKILL if needed; returns what the process printed."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
    try:
        output, _ = process.communicate(timeout=grace_s)
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
    return output or ""


@contextlib.contextmanager
def hub_traffic() -> Iterator[tuple[subprocess.Popen[str], int]]:
    """``python -m tools.perf.hub_traffic`` running: (process, hub port)."""
    process = spawn(["-m", "tools.perf.hub_traffic"])
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        if not line.startswith(READY_PREFIX):
            raise RuntimeError(f"hub traffic did not start: {line}{stop(process)}")
        yield process, int(line[len(READY_PREFIX):])
    finally:
        stop(process)


class NotifyListener:
    """A unix datagram socket for NOTIFY_SOCKET (what systemd gives a Type=notify unit)."""

    def __init__(self) -> None:
        self._directory = tempfile.TemporaryDirectory(prefix="rowpilot-perf-")
        self.path = str(Path(self._directory.name) / "notify.sock")
        self.socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.socket.bind(self.path)

    def __enter__(self) -> NotifyListener:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def environment(self, base: dict[str, str] | None = None) -> dict[str, str]:
        environment = dict(os.environ if base is None else base)
        environment["NOTIFY_SOCKET"] = self.path
        for name in ("WATCHDOG_USEC", "WATCHDOG_PID"):
            environment.pop(name, None)
        return environment

    def drain(self) -> None:
        """Forget datagrams left by an earlier process."""
        self.socket.setblocking(False)
        with contextlib.suppress(BlockingIOError):
            while True:
                self.socket.recv(4096)
        self.socket.setblocking(True)

    def wait_ready(self, process: subprocess.Popen[str], timeout_s: float = START_TIMEOUT_S
                   ) -> float:
        """Block until READY=1 arrives; the monotonic time it was received.

        Polls the process too, so that a child that died says why instead of a timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                raise RuntimeError(f"no READY=1 within {timeout_s:g} s: {stop(process)}")
            self.socket.settimeout(min(remaining, 0.5))
            try:
                message = self.socket.recv(4096)
            except TimeoutError:
                if process.poll() is not None:
                    raise RuntimeError(f"exited {process.returncode} before READY=1: "
                                       f"{stop(process)}") from None
                continue
            received = time.monotonic()
            if message.startswith(b"READY=1"):
                return received

    def close(self) -> None:
        self.socket.close()
        self._directory.cleanup()
