"""`rowpilot bench --hub HOST:PORT`: the bench's peers alone, in real time, on the loopback hub.

The simulated field, robot, motor driver, perception board and operator join the socketcand
hub (``tools.loopback_hub``) as one client; a separately started ``rowpilot run --hub
HOST:PORT`` is the controller, on its own monotonic clock. The peers run on the wall clock
(seconds since they started): each source keeps its own schedule without drift, a source
that falls more than one period behind skips the missed events instead of bursting, and
between events the peers read the controller's WHEEL_COMMAND and CONTROLLER_STATUS.

The run ends after ``--duration`` seconds, one second after END (or a latched fault), when
the controller has been silent for ``CONTROLLER_SILENCE_S`` after having been heard, or on
SIGTERM/SIGINT; then the summary is printed as by the in-process bench. Only the peers'
side is measured: the controller's configuration is whatever ``rowpilot run`` was given.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from types import FrameType

import can

from drivers.can_bus import open_bus
from drivers.can_database import load_database
from drivers.candump_log import CandumpWriter
from firmware.config_schema import BusConfig
from firmware.errors import ConfigError
from firmware.nav_state import NavState
from firmware.supervisor import SupervisorState
from tools.bench.bench_runner import (
    CONTROLLER_STATUS_ID,
    END_LINGER_S,
    MICROSECONDS,
    OPERATOR,
    PERCEPTION,
    WHEEL_COMMAND_ID,
    WHEEL_STATUS,
    WHEEL_STATUS_PHASE_US,
    WHEEL_STATUS_RATE_HZ,
    BenchResult,
    BenchRun,
    Trajectory,
    schedule_time_us,
)
from tools.bench.scenario_schema import ScenarioConfig
from tools.bench.simulated_world import build_world

# Over TCP on a loaded computer a frame can be late by tens of milliseconds; the emulated
# driver's own command timeout is therefore longer than in simulated time (still a real
# driver's order of magnitude), so that scheduling jitter is not mistaken for a dead link.
HUB_COMMAND_TIMEOUT_S = 0.5
CONTROLLER_SILENCE_S = 2.0


def parse_hub_address(text: str) -> tuple[str, int]:
    host, separator, port_text = text.rpartition(":")
    if not separator or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise ConfigError(f"--hub: {text!r} is not HOST:PORT (for example 127.0.0.1:29536)")
    return host or "127.0.0.1", int(port_text)


class HubPeers:
    """The bench's peers on a socketcand bus, stepped on the wall clock."""

    def __init__(self, scenario: ScenarioConfig, bus: can.BusABC, log_path: str | None = None
                 ) -> None:
        self.scenario = scenario
        self.bus = bus
        database = load_database()
        world = build_world(scenario, database, HUB_COMMAND_TIMEOUT_S)
        (self.field, self.robot, self.motor, self.perception, self.operator, self.status,
         self.metrics) = world
        self.trajectory = Trajectory()
        self.recorder = CandumpWriter(log_path, channel="vcan0") if log_path else None
        self.stop_requested = False
        self.send_failures = 0
        self.controller_frames = 0
        self._last_controller_time = 0.0
        self._start = 0.0

    def request_stop(self, signal_number: int = 0, frame: FrameType | None = None) -> None:
        self.stop_requested = True

    def elapsed(self) -> float:
        return time.monotonic() - self._start

    def _send(self, message: can.Message) -> None:
        try:
            self.bus.send(message)
        except (can.CanError, OSError) as error:  # the hub went away: counted, shown at the end
            self.send_failures += 1
            if self.send_failures == 1:
                print(f"rowpilot bench: send failed: {error}", file=sys.stderr)
            return
        if self.recorder is not None:
            self.recorder.write(message)

    def _receive_until(self, deadline: float) -> None:
        """Handle the controller's frames until ``deadline`` (elapsed seconds)."""
        while not self.stop_requested:
            remaining = deadline - self.elapsed()
            message = self.bus.recv(timeout=max(remaining, 0.0))
            if message is None:
                if remaining <= 0.0:
                    return
                continue
            now = self.elapsed()
            message.timestamp = now
            if self.recorder is not None:
                self.recorder.write(message)
            if message.arbitration_id == WHEEL_COMMAND_ID:
                self.robot.advance(now)
                self.motor.handle(message, now)
            elif message.arbitration_id == CONTROLLER_STATUS_ID and self.status.handle(message):
                self.controller_frames += 1
                self._last_controller_time = now
                self._sample(now)

    def _sample(self, now: float) -> None:
        self.robot.advance(now)
        record = self.status.record
        faults = record.faults if record.supervisor != SupervisorState.DISARMED else 0
        self.metrics.update(self.robot, record.nav_state, faults)
        state = self.robot.state
        trajectory = self.trajectory
        trajectory.time.append(now)
        trajectory.x.append(state.x)
        trajectory.y.append(state.y)
        trajectory.heading.append(state.heading)
        trajectory.state.append(record.nav_state)

    def run(self, duration_s: float, progress: bool = True) -> BenchResult:
        scenario = self.scenario
        rates = {WHEEL_STATUS: (WHEEL_STATUS_RATE_HZ, WHEEL_STATUS_PHASE_US),
                 PERCEPTION: (scenario.sensor.rate_hz, 0)}
        keepalive = scenario.operator.keepalive_hz
        index = dict.fromkeys(rates, 0)
        next_s = {source: schedule_time_us(0, *rates[source]) / MICROSECONDS for source in rates}
        next_s[OPERATOR] = scenario.operator.start_delay_s
        stop_at = duration_s
        next_progress = 1.0
        self._start = time.monotonic()
        record = self.status.record
        while not self.stop_requested:
            source = min(next_s, key=lambda item: (next_s[item], item))
            due = next_s[source]
            if due > stop_at:
                self._receive_until(stop_at)
                break
            self._receive_until(due)
            if self.stop_requested:
                break
            now = self.elapsed()
            self.robot.advance(now)
            if source == OPERATOR:
                message = self.operator.message(max(now, due))
                if message is not None:
                    self._send(message)
                next_s[OPERATOR] = now + 1.0 / keepalive if keepalive > 0 else float("inf")
            else:
                rate, phase = rates[source]
                index[source] += 1
                while schedule_time_us(index[source], rate, phase) / MICROSECONDS <= now - 1.0 / rate:
                    index[source] += 1  # more than a period behind: skip, do not burst
                next_s[source] = schedule_time_us(index[source], rate, phase) / MICROSECONDS
                if source == WHEEL_STATUS:
                    self._send(self.motor.status_message(now))
                else:
                    for message in self.perception.cycle_messages(now):
                        self._send(message)
            if stop_at == duration_s and BenchRun._finished(record.nav_state, record.supervisor):
                stop_at = min(duration_s, now + END_LINGER_S)
            if (self.controller_frames
                    and now - self._last_controller_time > CONTROLLER_SILENCE_S):
                print(f"rowpilot bench: no frame from the controller for "
                      f"{CONTROLLER_SILENCE_S:g} s; stopping", file=sys.stderr)
                break
            if progress and now >= next_progress:
                state = NavState(record.nav_state).name if record.nav_state < len(NavState) else "?"
                sys.stderr.write(f"\r  t = {now:6.1f} s  state {state:<17} "
                                 f"corridors {record.row_index}  ")
                sys.stderr.flush()
                next_progress = now + 1.0
        if progress:
            sys.stderr.write("\n")
        wall = self.elapsed()
        supervisor = (SupervisorState(record.supervisor).name
                      if record.supervisor < len(SupervisorState) else str(record.supervisor))
        metrics = self.metrics.finish(wall, wall, record.nav_state, supervisor)
        metrics.perception_cycles = self.perception.cycles
        metrics.perception_dropped = self.perception.dropped
        if self.recorder is not None:
            self.recorder.close()
        return BenchResult(metrics, self.trajectory, self.field, scenario)


def run_peers_on_hub(scenario: ScenarioConfig, arguments: argparse.Namespace) -> int:
    """The peers on the hub at ``arguments.hub`` for ``--duration`` s (default: the
    scenario's ``bench.max_sim_time_s``) or until END; prints the summary. Exit 0 when
    every expected corridor was completed without a plant contact, else 1."""
    from tools.bench.bench_command import summary_table

    host, port = parse_hub_address(arguments.hub)
    bus_config = BusConfig(interface="socketcand", channel="can0", host=host, port=port)
    bus = open_bus(bus_config, ())  # BusError (exit 1) when the hub is not there
    peers = HubPeers(scenario, bus, getattr(arguments, "log", None))
    previous_handlers = {number: signal.signal(number, peers.request_stop)
                         for number in (signal.SIGTERM, signal.SIGINT)}
    try:
        result = peers.run(scenario.bench.max_sim_time_s,
                           progress=not getattr(arguments, "quiet", False))
    finally:
        for number, handler in previous_handlers.items():
            signal.signal(number, handler)
        bus.shutdown()
    metrics = result.metrics.as_dict()
    name = getattr(arguments, "field", None) or getattr(arguments, "scenario", None) or "seed"
    print(f"rowpilot bench: {name} (peers on the hub {host}:{port}, real time)")
    print(summary_table(metrics))
    print(f"  controller_status_frames  {peers.controller_frames}")
    if getattr(arguments, "json", None):
        with open(arguments.json, "w", encoding="utf-8") as output:
            json.dump(metrics, output, indent=2)
            output.write("\n")
    if getattr(arguments, "plot", None):
        from tools.bench.bench_plot import plot_bench

        plot_bench(result, arguments.plot, title=f"rowpilot bench --hub: {name}")
    success = (result.metrics.corridors_completed >= result.metrics.corridors_expected
               and result.metrics.plant_contacts == 0)
    return 0 if success else 1
