"""Opening the CAN bus from settings, and a port that never raises into the control loop."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from typing import Any

import can

from drivers.socketcand_handshake import SocketcandBus
from drivers.socketcand_timestamps import TimestampedSocketcandBus
from firmware.config_schema import BusConfig
from firmware.errors import BusError

log = logging.getLogger(__name__)

STANDARD_ID_MASK = 0x7FF
# SocketCAN error-frame classes (linux/can/error.h), as python-can reports them
CAN_ERROR_CONTROLLER = 0x004
CAN_ERROR_BUS_OFF = 0x040
CONTROLLER_ERROR_PASSIVE = 0x10 | 0x20  # RX and TX passive, data[1]
# Interfaces whose python-can filters run in the kernel (SocketCAN's CAN_RAW_FILTER). Every
# other one filters in python-can's BusABC.recv (virtual, socketcand, pcan, slcan and gs_usb
# always, kvaser with more than one filter), whose recv(0) returns None when the frame it took
# was filtered out: BusPort filters those itself (see bus_arguments).
KERNEL_FILTERED = ("socketcan",)
SEND_FAILURES_BEFORE_UNHEALTHY = 50  # a full buffer is transient; this many in a row is not


def bus_arguments(config: BusConfig, receive_ids: Iterable[int],
                  preserve_timestamps: bool = False) -> dict[str, Any]:
    """Keyword arguments of ``can.Bus`` for these settings (pure: testable without a bus).

    Only interfaces that filter in the kernel (socketcan) get python-can filters. On every
    other one python-can filters in software, and its ``recv(0)`` returns None when the frame
    it took was filtered out, which ends a cycle's drain at the first foreign frame: under a
    flood of foreign traffic the drain takes a frame or two per cycle, the valid frames queue
    behind it and the inputs time out (tools/reliability, scenario frame-flood-10x).
    ``BusPort`` filters those itself, before the drain budget.
    """
    filters: list[dict[str, Any]] | None = None
    if config.interface in KERNEL_FILTERED:
        filters = [{"can_id": frame_id, "can_mask": STANDARD_ID_MASK, "extended": False}
                   for frame_id in sorted(set(receive_ids))] or None
    arguments: dict[str, Any] = {
        "interface": config.interface, "channel": config.channel,
        "can_filters": filters, "ignore_config": True,
    }
    if config.interface == "socketcand":
        arguments["host"] = config.host
        arguments["port"] = config.port
        arguments["tcp_tune"] = True  # TCP_NODELAY: no Nagle delay of small frames
    elif config.interface == "virtual":
        arguments["preserve_timestamps"] = preserve_timestamps
    elif config.interface != "socketcan":  # socketcan takes its bit rate from `ip link`
        arguments["bitrate"] = config.bitrate
    return arguments


def open_bus(config: BusConfig, receive_ids: Iterable[int],
             preserve_timestamps: bool = False) -> can.BusABC:
    """Open the configured bus with receive filters for ``receive_ids``.

    ``preserve_timestamps``: a sent frame keeps its own timestamp (virtual bus; socketcand
    through ``tools.loopback_hub`` via its ``sendtime`` extension), as the bench and replay
    need for simulated time.

    ``ignore_config=True``: a stray ``can.conf`` or ``CAN_*`` environment cannot change it.
    """
    arguments = bus_arguments(config, receive_ids, preserve_timestamps)
    try:
        if config.interface == "socketcand":
            # the loopback hub's timestamp extension (simulated time across processes), and
            # either way a handshake that keeps a frame arriving with its ok
            client = TimestampedSocketcandBus if preserve_timestamps else SocketcandBus
            return client(channel=config.channel, host=config.host, port=config.port,
                          tcp_tune=True, can_filters=arguments["can_filters"])
        return can.Bus(**arguments)
    except (can.CanError, OSError, ValueError, TimeoutError, ImportError) as error:
        raise BusError(f"cannot open {config.interface} bus {config.channel!r}: {error}") \
            from error


class BusPort:
    """Send and receive on a bus that may fail; failures are counted, never raised.

    ``bus_factory`` opens a new bus (e.g. ``lambda: open_bus(config, ids)``); it is called
    at construction and by :meth:`reopen`.
    """

    def __init__(self, bus_factory: Callable[[], can.BusABC],
                 backoff_initial_s: float = 0.1, backoff_max_s: float = 5.0,
                 open_now: bool = True, accept_ids: Iterable[int] | None = None) -> None:
        self._factory = bus_factory
        # Software receive filter (interfaces without kernel filters); None: take all.
        self._accept_ids = frozenset(accept_ids) if accept_ids else None
        self.filtered_frames = 0
        self._backoff_initial = backoff_initial_s
        self._backoff_max = backoff_max_s
        self._backoff = backoff_initial_s
        self._next_attempt = -math.inf
        self.bus: can.BusABC | None = None
        self.healthy = False
        self.send_failures = 0
        self.consecutive_send_failures = 0
        self.receive_failures = 0
        self.error_frames = 0
        self.bus_off_events = 0
        self.error_passive_events = 0
        self.reopens = 0  # successful re-openings after a failure
        self.open_failures = 0
        self.last_error = ""
        if open_now:
            self._open()

    @classmethod
    def from_config(cls, config: BusConfig, receive_ids: Iterable[int],
                    preserve_timestamps: bool = False) -> BusPort:
        ids = tuple(receive_ids)
        software_filter = None if config.interface in KERNEL_FILTERED else ids
        return cls(lambda: open_bus(config, ids, preserve_timestamps),
                   config.reopen_backoff_initial_s, config.reopen_backoff_max_s,
                   accept_ids=software_filter)

    @property
    def accept_ids(self) -> frozenset[int] | None:
        """The IDs the port's software filter passes (None: it passes every frame)."""
        return self._accept_ids

    def _open(self) -> bool:
        try:
            self.bus = self._factory()
        except (BusError, can.CanError, OSError, ValueError, TimeoutError) as error:
            self.open_failures += 1
            self.last_error = str(error)
            self.bus = None
            self.healthy = False
            return False
        self.healthy = True
        self.consecutive_send_failures = 0
        return True

    def _fail(self, error: BaseException) -> None:
        self.last_error = f"{type(error).__name__}: {error}"
        log.warning("CAN bus failure: %s", self.last_error)

    def send(self, message: can.Message) -> bool:
        """Send one frame; False (counted) when the bus refused it or is down."""
        bus = self.bus
        if bus is None:
            self.send_failures += 1
            return False
        try:
            bus.send(message, timeout=0.0)
        except (can.CanError, OSError, ValueError) as error:  # CanOperationError, buffer full
            self.send_failures += 1
            self.consecutive_send_failures += 1
            if self.consecutive_send_failures >= SEND_FAILURES_BEFORE_UNHEALTHY:
                self.healthy = False
            self._fail(error)
            return False
        self.consecutive_send_failures = 0
        return True

    def receive(self, timeout: float) -> can.Message | None:
        """The next data frame, or None. Error frames and (software-filtered interfaces)
        frames on other IDs are counted and skipped; after one, the wait is not repeated:
        the caller's cycle goes on."""
        bus = self.bus
        if bus is None:
            return None
        wait = timeout
        while True:
            try:
                message = bus.recv(timeout=wait)
            except (can.CanError, OSError, ValueError) as error:
                self.receive_failures += 1
                self.healthy = False
                self._fail(error)
                return None
            if message is None:
                return None
            wait = 0.0
            if message.is_error_frame:
                self._count_error_frame(message)
                continue
            accept = self._accept_ids
            if accept is not None and message.arbitration_id not in accept:
                self.filtered_frames += 1
                continue
            return message

    def _count_error_frame(self, message: can.Message) -> None:
        self.error_frames += 1
        error_class = message.arbitration_id
        if error_class & CAN_ERROR_BUS_OFF:
            self.bus_off_events += 1
        if (error_class & CAN_ERROR_CONTROLLER and len(message.data) > 1
                and message.data[1] & CONTROLLER_ERROR_PASSIVE):
            self.error_passive_events += 1

    def mark_unhealthy(self, reason: str) -> None:
        """Let the caller force a reopen (e.g. after bus-off reported by the loop)."""
        self.healthy = False
        self.last_error = reason

    def reopen(self, now: float) -> bool:
        """If unhealthy and the back-off has elapsed, close and reopen the bus.

        The delay doubles after each failed attempt, from ``backoff_initial_s`` up to
        ``backoff_max_s``; True when the port is healthy afterwards.
        """
        if self.healthy:
            return True
        if now < self._next_attempt:
            return False
        self.close()
        if self._open():
            self.reopens += 1
            self._backoff = self._backoff_initial
            self._next_attempt = -math.inf
            return True
        self._next_attempt = now + self._backoff
        self._backoff = min(self._backoff * 2.0, self._backoff_max)
        return False

    def close(self) -> None:
        bus, self.bus = self.bus, None
        if bus is None:
            return
        try:
            bus.shutdown()
        except (can.CanError, OSError, ValueError) as error:
            self._fail(error)
