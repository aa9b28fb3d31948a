"""python-can's socketcand client with a handshake that keeps frames arriving with its ``ok``.

python-can reads each handshake reply with one ``recv`` and compares it whole: when the
server forwards a frame right behind the ``< ok >`` of ``rawmode`` (the loopback hub does,
so that no frame is lost; a socketcand daemon on a busy bus does too) and both arrive in one
read, the open fails with "Expected '< ok >' got: '< ok >< frame ... >'". Under load that
is a controller that does not start (BusError, exit 1). Here a reply is read up to its
``>``; what follows is parsed into the receive queue, as python-can's receive path would.
"""

from __future__ import annotations

import socket
from collections import deque

import can
from can.interfaces.socketcand.socketcand import (
    SocketCanDaemonBus,
    convert_ascii_message_to_can_message,
)

_PRIVATE = "_SocketCanDaemonBus__"  # python-can's name-mangled attributes
MAXIMUM_REPLY = 256


class SocketcandBus(SocketCanDaemonBus):
    """Same protocol and receive path as python-can's; only the handshake reads differ."""

    def _expect_msg(self, msg: str) -> None:
        connection: socket.socket = getattr(self, _PRIVATE + "socket")
        pending: str = getattr(self, _PRIVATE + "receive_buffer")
        while ">" not in pending:
            if len(pending) > MAXIMUM_REPLY:
                raise can.CanError(f"Expected '{msg}' got: '{pending[:MAXIMUM_REPLY]}'")
            chunk = connection.recv(MAXIMUM_REPLY).decode("ascii")
            if not chunk:
                raise can.CanError(f"Expected '{msg}', the server closed the connection")
            pending += chunk
        end = pending.index(">") + 1
        reply, rest = pending[:end].strip(), pending[end:]
        if reply != msg:
            raise can.CanError(f"Expected '{msg}' got: '{reply}'")
        setattr(self, _PRIVATE + "receive_buffer", self._queue_frames(rest))

    def _queue_frames(self, text: str) -> str:
        """Complete frames in ``text`` onto the receive queue; returns the incomplete rest."""
        queue: deque[can.Message] = getattr(self, _PRIVATE + "message_buffer")
        while (end := text.find(">")) >= 0:
            start = text.find("<")
            message = convert_ascii_message_to_can_message(text[start:end + 1]) \
                if 0 <= start < end else None
            if message is not None:
                message.channel = self.channel
                queue.append(message)
            text = text[end + 1:]
        return text
