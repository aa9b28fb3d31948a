"""A loopback hub and recorded-like peer traffic in a process of its own (the vehicle side).

``python -m tools.perf.hub_traffic`` starts a ``tools.loopback_hub.LoopbackHub`` on a free
port, prints ``hub port N`` on stdout, then sends on channel ``can0`` what the peers of a
field run send (``tools.benchmarks.runtime_traffic``'s rates): WHEEL_STATUS at 100 Hz echoing
the last WHEEL_COMMAND heard, and a perception cycle of three frames at 40 Hz (both row lines
at ±1.5 m with a slow weave). Unlike ``rowpilot bench --hub`` it never stops because the
controller went quiet: the loop-lateness figure disconnects the controller for its bare
windows, and the traffic around it must stay the same in both kinds of window.

Each source keeps absolute deadlines on the monotonic clock (a source more than a period
behind skips, it does not burst); between events the controller's frames are read. Ends on
SIGTERM/SIGINT, after ``--duration`` seconds, or when its parent process is gone.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from types import FrameType

import can

from drivers.can_bus import open_bus
from drivers.can_database import load_database
from drivers.peer_encoders import PerceptionPeer, WheelCommandDecoder, WheelStatusPeer
from drivers.perception_board import LineModel
from firmware.config_schema import BusConfig
from tools.benchmarks.runtime_traffic import (
    CONTROL_RATE_HZ,
    LATENCY_MS,
    PERCEPTION_RATE_HZ,
    SENSOR_OK,
    WHEEL_STATUS_PHASE_S,
)
from tools.loopback_hub import LoopbackHub

CHANNEL = "can0"
READY_PREFIX = "hub port "


class HubTraffic:
    """The peers' schedule on a socketcand bus; ``run()`` until stopped."""

    def __init__(self, bus: can.BusABC) -> None:
        database = load_database()
        self.bus = bus
        self.perception = PerceptionPeer(database)
        self.wheels = WheelStatusPeer(database)
        self.commands = WheelCommandDecoder(database)
        self.left = LineModel()
        self.right = LineModel()
        self.stop_requested = False
        self.frames_sent = 0
        self.frames_heard = 0
        self.send_failures = 0
        self._parent = os.getppid()

    def request_stop(self, signal_number: int = 0, frame: FrameType | None = None) -> None:
        self.stop_requested = True

    def _lines(self, now: float) -> None:
        weave = 0.05 * math.sin(0.7 * now)
        slope = 0.02 * math.sin(0.3 * now)
        for line, intercept in ((self.left, 1.5 - weave), (self.right, -1.5 - weave)):
            line.valid = True
            line.first_x, line.last_x = 0.2, 3.8
            line.first_y = intercept + slope * line.first_x
            line.last_y = intercept + slope * line.last_x
            line.slope = slope
            line.intercept = intercept

    def _send(self, message: can.Message) -> None:
        try:
            self.bus.send(message)
        except (can.CanError, OSError):
            self.send_failures += 1
            return
        self.frames_sent += 1

    def _listen_until(self, deadline: float) -> None:
        while not self.stop_requested:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return
            message = self.bus.recv(timeout=remaining)
            if message is not None:
                self.frames_heard += 1
                self.commands.handle(message)

    def run(self, duration_s: float) -> None:
        start = time.monotonic()
        status_period = 1.0 / CONTROL_RATE_HZ
        perception_period = 1.0 / PERCEPTION_RATE_HZ
        next_status = WHEEL_STATUS_PHASE_S
        next_perception = 0.0
        while not self.stop_requested and os.getppid() == self._parent:
            due = min(next_status, next_perception)
            if duration_s and due > duration_s:
                break
            self._listen_until(start + due)
            now = time.monotonic() - start
            if next_perception <= next_status:
                self._lines(now)
                for message in self.perception.cycle_messages(self.left, self.right, SENSOR_OK,
                                                              2, LATENCY_MS, now):
                    self._send(message)
                next_perception = _next_deadline(next_perception, perception_period, now)
            else:
                record = self.commands.record
                left = record.left_speed if record.enable else 0.0
                right = record.right_speed if record.enable else 0.0
                self._send(self.wheels.message(left, right, record.enable, False, 0, now))
                next_status = _next_deadline(next_status, status_period, now)


def _next_deadline(deadline: float, period: float, now: float) -> float:
    """The next deadline after ``deadline``; more than a period behind: skip, no burst."""
    deadline += period
    if deadline <= now - period:
        deadline += math.ceil((now - period - deadline) / period) * period
    return deadline


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.perf.hub_traffic",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after N seconds (0: until SIGTERM)")
    arguments = parser.parse_args(argv)
    with LoopbackHub(port=0) as hub:
        bus = open_bus(BusConfig(interface="socketcand", channel=CHANNEL, host="127.0.0.1",
                                 port=hub.port), ())
        traffic = HubTraffic(bus)
        for number in (signal.SIGTERM, signal.SIGINT):
            signal.signal(number, traffic.request_stop)
        print(f"{READY_PREFIX}{hub.port}", flush=True)
        try:
            traffic.run(arguments.duration)
        finally:
            bus.shutdown()
    print(f"sent {traffic.frames_sent} frames, heard {traffic.frames_heard}, "
          f"{traffic.send_failures} send failures", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
