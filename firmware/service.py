"""`rowpilot run`: the firmware as a service on a CAN bus, under systemd or by hand.

Order of start-up: configuration (refused with exit code 2 before any bus is opened), the
fuzzy table (from the cache when the design did not change), the bus, then READY=1. The loop
pings the watchdog itself so that a stalled loop is killed by systemd. SIGTERM and SIGINT
end the loop; the last frames sent are speeds 0 with Enable 0, then STOPPING=1 and exit 0.
They are caught before anything heavy is imported (``firmware.stop_request``): a stop during
start-up ends with exit 0, with nothing sent before the bus is open and with the stop frames
after; only the interpreter's own start-up, before this module runs, keeps the defaults.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import signal
import sys
import time
from types import FrameType
from typing import TYPE_CHECKING

from firmware import __version__
from firmware.clock import Clock
from firmware.errors import BusError
from firmware.rate_keeper import RateKeeper
from firmware.stop_request import STOP_SIGNALS, StopRequest, install_for_process

if TYPE_CHECKING:  # imported by run_service once the stop signals are caught
    from firmware.config_schema import RuntimeConfig
    from firmware.runtime import Runtime
    from firmware.systemd_notify import SystemdNotifier

log = logging.getLogger("rowpilot.service")

EXIT_OK = 0


def configure_logging() -> None:
    """Levels as journald priorities (<N> prefixes) when under systemd, plain otherwise."""
    import os

    handler = logging.StreamHandler(sys.stdout)
    if os.environ.get("JOURNAL_STREAM") or os.environ.get("INVOCATION_ID"):
        priorities = {logging.DEBUG: 7, logging.INFO: 6, logging.WARNING: 4,
                      logging.ERROR: 3, logging.CRITICAL: 2}

        class JournalFormatter(logging.Formatter):
            def format(self, record: logging.LogRecord) -> str:
                return f"<{priorities.get(record.levelno, 6)}>{super().format(record)}"

        handler.setFormatter(JournalFormatter("%(name)s: %(message)s"))
    else:
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger("rowpilot")
    root.handlers[:] = [handler]
    root.setLevel(logging.INFO)
    root.propagate = False


def effective_config(arguments: argparse.Namespace) -> RuntimeConfig:
    from firmware.config_loader import load_config
    from firmware.config_schema import RuntimeConfig

    config = load_config(arguments.config) if arguments.config else RuntimeConfig()
    bus = config.bus
    if getattr(arguments, "hub", None):
        host, _, port = arguments.hub.rpartition(":")
        bus = dataclasses.replace(bus, interface="socketcand", host=host or "127.0.0.1",
                                  port=int(port))
    if getattr(arguments, "interface", None):
        bus = dataclasses.replace(bus, interface=arguments.interface)
    if getattr(arguments, "channel", None):
        bus = dataclasses.replace(bus, channel=arguments.channel)
    recorder = config.recorder
    if getattr(arguments, "log", None):
        recorder = dataclasses.replace(recorder, path=arguments.log)
    supervisor = config.supervisor
    if getattr(arguments, "autostart", False):
        supervisor = dataclasses.replace(supervisor, autostart=True)
    return dataclasses.replace(config, bus=bus, recorder=recorder, supervisor=supervisor)


class ServiceLoop:
    """The fixed-rate loop around a runtime; the clock decides real or simulated time."""

    def __init__(self, runtime: Runtime, clock: Clock, notifier: SystemdNotifier | None = None
                 ) -> None:
        self.runtime = runtime
        self.clock = clock
        loop = runtime.config.loop
        self.keeper = RateKeeper(loop.rate_hz, clock, loop.lag_window_cycles,
                                 loop.lag_limit_fraction)
        self.notifier = notifier
        self.stop_requested = False
        self._watchdog_interval = notifier.watchdog_interval_s if notifier else 0.0
        self._next_watchdog = 0.0

    def request_stop(self, signal_number: int = 0, frame: FrameType | None = None) -> None:
        self.stop_requested = True

    def run(self, duration_s: float = 0.0) -> None:
        start = self.clock.now()
        runtime = self.runtime
        keeper = self.keeper
        period = keeper.period
        try:
            while not self.stop_requested:
                deadline = keeper.wait()
                started = self.clock.now()
                runtime.timing.lagging = keeper.lagging
                runtime.cycle(deadline)
                # the share of the period the cycle's own work used (lateness is separate)
                runtime.timing.cycle_load = (self.clock.now() - started) / period
                if self._watchdog_interval and deadline >= self._next_watchdog:
                    self.notifier.watchdog()  # type: ignore[union-attr]
                    self._next_watchdog = deadline + self._watchdog_interval
                if duration_s and deadline - start >= duration_s:
                    break
        finally:
            # also after an exception in a cycle: the last command is speeds 0, Enable 0
            runtime.shutdown(self.clock.now())


def run_service(arguments: argparse.Namespace) -> int:
    """The process's main: on a clean return (exit 0) the stop signals stay ignored until
    the process has ended; on an error the handlers from before are back."""
    # First, before the heavy imports: a stop signal from here on is a clean stop, not
    # Python's default (SIGTERM kills with no last frame, SIGINT raises anywhere).
    stop = install_for_process()  # installed by the CLI already when it saw `run` first
    try:
        result = _run_service(arguments, stop)
    except BaseException:
        stop.restore()
        raise
    stop.ignore_further()
    return result


def _run_service(arguments: argparse.Namespace, stop: StopRequest) -> int:
    configure_logging()
    from firmware.config_loader import config_hash

    config = effective_config(arguments)  # ConfigError → exit 2 before any bus is opened
    log.info("rowpilot %s starting, configuration %s (hash %s)", __version__,
             arguments.config or "defaults", config_hash(config))
    if stop.requested:
        return _stopped_before_bus(stop)

    from drivers.can_bus import BusPort
    from drivers.candump_log import CandumpWriter
    from firmware.clock import MonotonicClock
    from firmware.fuzzy_controller import load_fuzzy_controller
    from firmware.realtime import apply_scheduling, freeze_garbage_collector
    from firmware.runtime import Runtime
    from firmware.systemd_notify import SystemdNotifier

    steering = load_fuzzy_controller(config.fuzzy)
    if stop.requested:
        return _stopped_before_bus(stop)
    recorder = None
    if config.recorder.path:
        recorder = CandumpWriter(config.recorder.path, channel=config.bus.channel,
                                 max_bytes=config.recorder.max_bytes,
                                 backups=config.recorder.backups,
                                 time_offset=time.time() - time.monotonic())
    port = BusPort.from_config(config.bus, Runtime.receive_ids())
    if port.bus is None:
        if recorder is not None:
            recorder.close()
        if stop.requested:  # a stop during a failed connect is still a stop
            return _stopped_before_bus(stop)
        raise BusError(f"cannot open the CAN bus: {port.last_error}")
    # The bus is open: from here every way out sends the last frames (speeds 0, Enable 0),
    # also when the stop came during the connect or the set-up below.
    runtime = Runtime(config, port, steering=steering, recorder=recorder)
    notifier = SystemdNotifier()
    loop = ServiceLoop(runtime, MonotonicClock(), notifier)
    for number in STOP_SIGNALS:
        signal.signal(number, loop.request_stop)
    if stop.requested:  # after the hand-over: a signal in between reaches the loop's handler
        log.info("stop requested (%s) while starting; sending the stop frames", stop.signal_name)
        loop.request_stop()
    apply_scheduling(config.realtime)
    freeze_garbage_collector(config.realtime)
    if not loop.stop_requested:
        notifier.ready(f"running at {config.loop.rate_hz:g} Hz on {config.bus.interface}:"
                       f"{config.bus.channel}")
        log.info("ready: %g Hz loop on %s %s", config.loop.rate_hz, config.bus.interface,
                 config.bus.channel)
    try:
        loop.run(arguments.duration or 0.0)
    finally:
        notifier.stopping()
        report = loop.keeper.report()
        log.info("stopping: %d cycles, lateness p50 %.2f ms p99 %.2f ms max %.2f ms, "
                 "%d overruns", report.cycles, report.p50_s * 1e3, report.p99_s * 1e3,
                 report.max_s * 1e3, report.overruns)
        if recorder is not None:
            recorder.close()
        port.close()
        notifier.close()
    return EXIT_OK


def _stopped_before_bus(stop: StopRequest) -> int:
    log.info("stop requested (%s) before the bus was opened; nothing was sent",
             stop.signal_name)
    return EXIT_OK
