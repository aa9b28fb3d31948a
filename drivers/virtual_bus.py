"""python-can's ``virtual`` bus with a cheaper, equivalent per-receiver copy (the bench).

``can.interfaces.virtual.VirtualBus.send`` puts ``copy.deepcopy(message)`` into the queue of
every other bus on the channel. ``Message.__deepcopy__`` builds a new ``Message`` from the
sender's fields, deep-copying ``channel`` and ``data``; ``copy.deepcopy`` around it (memo
dictionary, ``__reduce_ex__`` of the bytearray) costs about 4 µs of the 7 µs a frame takes
to cross. ``CopyingVirtualBus`` makes the same copy directly:

- a new ``can.Message`` per receiver, built by the same constructor with the same fields,
  so the receiver's frame is an object of its own, never the sender's;
- ``data``: a new ``bytearray`` with the sender's bytes (what ``deepcopy`` gives for the
  ``bytearray`` the constructor always stores); anything else is deep-copied as before;
- ``channel`` is not copied: ``VirtualBus.send`` overwrites it with the channel id anyway;
- timestamp (kept or ``time.time()``), ``channel`` and ``is_rx`` set as ``VirtualBus.send``
  sets them; the same queues, lock, filters (``BusABC.recv``), ``receive_own_messages`` and
  full-queue error.

It joins the channel list of ``can.interfaces.virtual``, so it talks to plain
``VirtualBus`` instances on the same channel (tests check both directions and that the
received frames are equal field by field to what ``VirtualBus`` delivers).

``_recv_internal`` with a zero timeout returns at once on an empty queue instead of
entering ``queue.Queue.get`` and raising ``queue.Empty`` (what a zero timeout means).
"""

from __future__ import annotations

import queue
import time
from collections.abc import Iterable
from copy import deepcopy
from typing import Any

import can
from can.interfaces.virtual import VirtualBus

from drivers.can_bus import bus_arguments
from firmware.config_schema import BusConfig
from firmware.errors import BusError


def copy_message(message: can.Message, timestamp: float, channel: Any, is_rx: bool
                 ) -> can.Message:
    """The receiver's copy of ``message``: what ``VirtualBus.send`` delivers."""
    data = message.data
    return can.Message(
        timestamp=timestamp,
        arbitration_id=message.arbitration_id,
        is_extended_id=message.is_extended_id,
        is_remote_frame=message.is_remote_frame,
        is_error_frame=message.is_error_frame,
        channel=channel,
        dlc=message.dlc,
        data=bytearray(data) if type(data) is bytearray else deepcopy(data),
        is_fd=message.is_fd,
        is_rx=is_rx,
        bitrate_switch=message.bitrate_switch,
        error_state_indicator=message.error_state_indicator,
    )


class CopyingVirtualBus(VirtualBus):  # type: ignore[misc]
    """``VirtualBus`` whose ``send`` copies each frame field by field (see module doc)."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        own_queue = self.queue
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is own_queue and not self.receive_own_messages:
                continue
            copied = copy_message(msg, timestamp, self.channel_id, bus_queue is not own_queue)
            try:
                bus_queue.put(copied, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if timeout == 0 and self._open and not self.queue.qsize():
            return None, False
        result: tuple[can.Message | None, bool] = super()._recv_internal(timeout)
        return result


def open_copying_virtual_bus(config: BusConfig, receive_ids: Iterable[int],
                             preserve_timestamps: bool = False) -> can.BusABC:
    """Like ``drivers.can_bus.open_bus`` for a ``virtual`` configuration (same filters)."""
    if config.interface != "virtual":
        raise BusError(f"a copying virtual bus needs interface virtual, got {config.interface}")
    arguments = bus_arguments(config, receive_ids, preserve_timestamps)
    return CopyingVirtualBus(channel=config.channel, can_filters=arguments["can_filters"],
                             preserve_timestamps=preserve_timestamps)
