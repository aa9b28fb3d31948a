"""A loopback CAN hub speaking the socketcand protocol (raw mode) on 127.0.0.1.

python-can's ``socketcand`` interface connects to it, so the bench, ``rowpilot run`` and a
replay can run as separate processes and share one bus, as on ``vcan0``. Every frame a
client sends is forwarded to every *other* client that opened the same channel.

Protocol (the subset python-can uses)::

    hub → client   < hi >
    client → hub   < open CHANNEL >            hub → client  < ok >
    client → hub   < rawmode >                 hub → client  < ok >
    client → hub   < send ID DLC B0 B1 ... >   (bytes in hex)
    hub → others   < frame ID SECS.USECS DATA >  (DATA: the bytes as one hex string)

Extension: ``< sendtime ID SECS.USECS DLC B0 ... >`` carries the sender's timestamp, which
the hub keeps (simulated time over the hub); a plain ``send`` is stamped with the hub's
wall clock. Loopback only: the hub refuses any other address; it never uses multicast.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

log = logging.getLogger(__name__)

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
MAXIMUM_COMMAND_LENGTH = 512


@dataclass(slots=True)
class _Client:
    connection: socket.socket
    address: str
    channel: str | None = None
    raw_mode: bool = False
    send_lock: threading.Lock = field(default_factory=threading.Lock)

    def send_text(self, text: str) -> bool:
        try:
            with self.send_lock:
                self.connection.sendall(text.encode("ascii"))
        except OSError:
            return False
        return True


def format_frame(frame_id_text: str, timestamp: float, data: bytes) -> str:
    """The ``< frame >`` line python-can's socketcand client parses."""
    return f"< frame {frame_id_text} {timestamp:.6f} {data.hex().upper()} >"


def parse_send(command: str) -> tuple[str, float | None, bytes]:
    """(ID text, sender timestamp or None, data) of a ``send``/``sendtime`` command body.

    ``command`` is the text between ``<`` and ``>``. Raises ValueError on bad syntax.
    """
    parts = command.split()
    timestamp: float | None = None
    if parts[0] == "sendtime":
        timestamp = float(parts[2])
        del parts[2]
    frame_id_text, length = parts[1], int(parts[2], 16)
    frame_id = int(frame_id_text, 16)
    extended = len(frame_id_text) > 3
    if frame_id > (0x1FFFFFFF if extended else 0x7FF) or not 0 <= length <= 8:
        raise ValueError(f"bad frame id or length in {command!r}")
    data = bytes(int(byte, 16) for byte in parts[3:3 + length])
    if len(data) != length:
        raise ValueError(f"{length} bytes announced, {len(data)} given in {command!r}")
    normalized = f"{frame_id:08X}" if extended else f"{frame_id:03X}"
    return normalized, timestamp, data


class LoopbackHub:
    """In-process hub: ``start()``, ``port`` (the bound port), ``stop()``."""

    def __init__(self, port: int = 0, host: str = "127.0.0.1") -> None:
        if host not in LOOPBACK_HOSTS:
            raise ValueError(f"the loopback hub binds to loopback only, not {host!r}")
        self._host = "::1" if host == "::1" else "127.0.0.1"
        self._requested_port = port
        self._server: socket.socket | None = None
        self._clients: list[_Client] = []
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._running = threading.Event()
        self.port = 0
        self.frames_forwarded = 0
        self.bad_commands = 0

    def __enter__(self) -> LoopbackHub:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def start(self) -> None:
        family = socket.AF_INET6 if self._host == "::1" else socket.AF_INET
        server = socket.socket(family, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind((self._host, self._requested_port))
        server.listen()
        self._server = server
        self.port = server.getsockname()[1]
        self._running.set()
        self._spawn(self._accept_loop, "loopback-hub-accept")
        log.info("loopback hub listening on %s:%d", self._host, self.port)

    def stop(self) -> None:
        self._running.clear()
        server, self._server = self._server, None
        if server is not None:
            with contextlib.suppress(OSError):
                server.shutdown(socket.SHUT_RDWR)
            server.close()
        with self._lock:
            clients, self._clients = self._clients, []
        for client in clients:
            with contextlib.suppress(OSError):
                client.connection.shutdown(socket.SHUT_RDWR)
            client.connection.close()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=2.0)
        self._threads.clear()

    @property
    def client_count(self) -> int:
        with self._lock:
            return len(self._clients)

    def _spawn(self, target: Callable[..., None], name: str, *args: object) -> None:
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _accept_loop(self) -> None:
        while self._running.is_set() and self._server is not None:
            try:
                connection, address = self._server.accept()
            except OSError:
                return
            connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(connection, f"{address[0]}:{address[1]}")
            with self._lock:
                self._clients.append(client)
            self._spawn(self._serve, f"loopback-hub-{client.address}", client)

    def _serve(self, client: _Client) -> None:
        client.send_text("< hi >")
        buffer = ""
        try:
            while self._running.is_set():
                chunk = client.connection.recv(4096)
                if not chunk:
                    break
                buffer += chunk.decode("ascii", errors="replace")
                while True:
                    start = buffer.find("<")
                    end = buffer.find(">", start + 1)
                    if start < 0 or end < 0:
                        if len(buffer) > MAXIMUM_COMMAND_LENGTH:  # garbage: drop it
                            self.bad_commands += 1
                            buffer = ""
                        break
                    self._command(client, buffer[start + 1:end].strip())
                    buffer = buffer[end + 1:]
        except OSError:
            pass
        finally:
            with self._lock:
                if client in self._clients:
                    self._clients.remove(client)
            client.connection.close()

    def _command(self, client: _Client, command: str) -> None:
        word = command.split(" ", 1)[0]
        if word == "open" and len(command.split()) == 2:
            client.channel = command.split()[1]
            client.send_text("< ok >")
        elif word == "rawmode" and client.channel is not None:
            # Raw mode is on before the ok leaves: a client that has read its ok must get
            # every frame sent after that. The lock keeps any frame behind the ok.
            with client.send_lock:
                client.raw_mode = True
                client.connection.sendall(b"< ok >")
        elif word in ("send", "sendtime") and client.raw_mode:
            try:
                frame_id_text, timestamp, data = parse_send(command)
            except (ValueError, IndexError):
                self.bad_commands += 1
                log.warning("loopback hub: bad command from %s: %r", client.address, command)
                return
            stamp = time.time() if timestamp is None else timestamp
            self._forward(client, format_frame(frame_id_text, stamp, data))
        else:
            self.bad_commands += 1
            log.warning("loopback hub: unsupported command from %s: %r", client.address,
                        command)

    def _forward(self, sender: _Client, line: str) -> None:
        with self._lock:
            receivers = [client for client in self._clients if client is not sender
                         and client.raw_mode and client.channel == sender.channel]
        for client in receivers:
            if client.send_text(line):
                self.frames_forwarded += 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m tools.loopback_hub",
        description="socketcand-protocol CAN hub on the loopback interface")
    parser.add_argument("--port", type=int, default=29536, help="TCP port (0: any free)")
    parser.add_argument("--host", default="127.0.0.1", choices=LOOPBACK_HOSTS)
    arguments = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    hub = LoopbackHub(arguments.port, arguments.host)
    try:
        hub.start()
    except OSError as error:
        parser.exit(2, f"cannot listen on {arguments.host}:{arguments.port}: {error}\n")
    print(f"loopback hub on {arguments.host}:{hub.port}", flush=True)
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda _signal, _frame: stopping.set())
    try:
        while not stopping.wait(1.0):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        hub.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
