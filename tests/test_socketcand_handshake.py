"""The socketcand handshake when a frame arrives in the same read as the rawmode ``ok``.

A scripted server sends the ok and frames in one segment; python-can's own client refuses
that ("Expected '< ok >' got: '< ok >< frame ...'"), which under load made `rowpilot run`
on the loopback hub fail to open its bus. ``open_bus`` must open it and deliver the frames.
"""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator

import can
import pytest

from drivers.can_bus import open_bus
from firmware.config_schema import BusConfig
from firmware.errors import BusError


class ScriptedServer:
    """Replies to open and rawmode; after rawmode sends ``after_ok`` in the same write, then
    ``later`` once the client has sent something (a frame)."""

    def __init__(self, after_ok: str, later: str = "") -> None:
        self.after_ok = after_ok
        self.later = later
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(1)
        self.port = self.server.getsockname()[1]
        self.received = ""
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _read_until(self, connection: socket.socket, text: str) -> None:
        while text not in self.received:
            chunk = connection.recv(4096).decode("ascii")
            if not chunk:
                return
            self.received += chunk

    def _serve(self) -> None:
        connection, _address = self.server.accept()
        with connection:
            connection.sendall(b"< hi >")
            self._read_until(connection, "< open")
            connection.sendall(b"< ok >")
            self._read_until(connection, "< rawmode >")
            connection.sendall(f"< ok >{self.after_ok}".encode("ascii"))
            self._read_until(connection, "< send")
            connection.sendall(self.later.encode("ascii"))
            self._read_until(connection, "never")  # until the client closes

    def close(self) -> None:
        self.server.close()
        self._thread.join(timeout=5.0)


@pytest.fixture
def make_server() -> Iterator[list[ScriptedServer]]:
    servers: list[ScriptedServer] = []
    yield servers
    for server in servers:
        server.close()


def config(port: int) -> BusConfig:
    return BusConfig(interface="socketcand", channel="vcan0", host="127.0.0.1", port=port)


@pytest.mark.parametrize("preserve_timestamps", [False, True])
def test_frames_in_the_same_read_as_the_ok_are_received(
        make_server: list[ScriptedServer], preserve_timestamps: bool) -> None:
    server = ScriptedServer("< frame 210 1.000000 0102 >< frame 100 2.000000 03 >< fra",
                            later="me 300 3.000000 0405 >")
    make_server.append(server)
    bus = open_bus(config(server.port), (), preserve_timestamps=preserve_timestamps)
    try:
        first = bus.recv(5.0)
        second = bus.recv(5.0)
        bus.send(can.Message(arbitration_id=0x200, data=b"\x00", is_extended_id=False))
        third = bus.recv(5.0)  # the incomplete rest, completed by the next segment
    finally:
        bus.shutdown()
    assert first is not None and first.arbitration_id == 0x210 and first.data == b"\x01\x02"
    assert second is not None and second.arbitration_id == 0x100 and second.data == b"\x03"
    assert third is not None and third.arbitration_id == 0x300
    assert third.data == b"\x04\x05"


def test_python_can_alone_refuses_that_handshake(make_server: list[ScriptedServer]) -> None:
    """What the fix is for: the stock client fails on the same bytes."""
    server = ScriptedServer("< frame 210 1.000000 0102 >")
    make_server.append(server)
    with pytest.raises(can.CanError, match="Expected '< ok >'"):
        can.Bus(interface="socketcand", channel="vcan0", host="127.0.0.1", port=server.port,
                ignore_config=True)


class RefusingServer(ScriptedServer):
    def _serve(self) -> None:
        connection, _address = self.server.accept()
        with connection:
            connection.sendall(b"< hi >")
            self._read_until(connection, "< open")
            connection.sendall(b"< error no such channel >")
            self._read_until(connection, "never")


def test_a_wrong_reply_is_still_refused(make_server: list[ScriptedServer]) -> None:
    server = RefusingServer("")
    make_server.append(server)
    with pytest.raises(BusError, match="Expected '< ok >' got: '< error no such channel >'"):
        open_bus(config(server.port), ())
