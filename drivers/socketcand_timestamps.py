"""python-can's socketcand client, sending the frame's own timestamp to the loopback hub.

Plain socketcand ``< send >`` has no timestamp, so the receiver sees the hub's clock. For
simulated time over ``tools.loopback_hub`` (bench → runtime → replay) this client sends
``< sendtime ID SECS.USECS DLC bytes >`` instead, which the hub forwards as the frame's
timestamp. Use it only with the loopback hub: a real socketcand daemon does not know it.
"""

from __future__ import annotations

from can import Message

from drivers.socketcand_handshake import SocketcandBus


def sendtime_command(message: Message) -> str:
    if message.is_extended_id:
        frame_id = f"{message.arbitration_id & 0x1FFFFFFF:08X}"
    else:
        frame_id = f"{message.arbitration_id & 0x7FF:03X}"
    length = min(message.dlc, len(message.data), 8)
    data = " ".join(f"{byte:02X}" for byte in message.data[:length])
    return f"< sendtime {frame_id} {message.timestamp:.6f} {length:X} {data} >"


class TimestampedSocketcandBus(SocketcandBus):
    """Same handshake and receive path as ``SocketcandBus``; ``send`` keeps the timestamp."""

    def send(self, msg: Message, timeout: float | None = None) -> None:
        self._tcp_send(sendtime_command(msg))
