"""Resident memory of a `rowpilot run` process after 10,000 control cycles.

Each run is a fresh ``python -m firmware.cli run --hub … --autostart`` on the loopback hub
of ``tools.perf.hub_traffic`` (its own process: WHEEL_STATUS at 100 Hz echoing the
commands, perception at 40 Hz), so the process does a pass's work: it drives FORWARD,
decodes, steps and sends. A watcher on the hub counts the controller's CONTROLLER_STATUS
frames (one per cycle); once it has seen 10,000, VmRSS (and the peak, VmHWM) are read from
``/proc/PID/status`` while the process runs, then it is stopped with SIGTERM.

Rate: the loop runs at 1000 Hz (``loop.rate_hz``' upper limit), so 10,000 cycles take 10 s
instead of 100 s at the default 100 Hz. The lag settings are scaled to keep their
durations (the same 5 ms lag limit, 1 s window, 0.5 s before a loop fault), so that a
loaded machine does not latch a loop fault that a 100 Hz loop would not. Memory per cycle
does not depend on the rate (the hot path allocates nothing that survives a cycle;
``allocations_per_cycle``); docs/perf/process_figures.md compares one 100 Hz run.
MB here are MiB (VmRSS kB / 1024).
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
import time
from pathlib import Path

import can
import yaml

from drivers.can_bus import open_bus
from drivers.can_database import load_database
from drivers.peer_encoders import ControllerStatusDecoder
from firmware.config_schema import BusConfig
from firmware.nav_state import NavState
from tools.perf.figure_printing import print_measurements
from tools.perf.hub_traffic import CHANNEL
from tools.perf.measurement import Goal, Measurement
from tools.perf.process_support import NotifyListener, hub_traffic, spawn, stop
from tools.perf.startup import warm_fuzzy_cache

COMMAND = "python -m tools.perf.resident_memory"
RATE_HZ = 1000.0
CYCLES = 10_000
QUICK_CYCLES = 500
# The default lag settings at 100 Hz as durations, expressed in cycles of a 1000 Hz loop.
LOOP_SETTINGS = {"rate_hz": RATE_HZ, "lag_window_cycles": 1000, "lag_limit_fraction": 5.0,
                 "lag_fault_cycles": 500}
COUNT_TIMEOUT_S = 120.0


def status_fields(pid: int, names: tuple[str, ...] = ("VmRSS", "VmHWM")) -> dict[str, float]:
    """The given ``/proc/PID/status`` fields, in MiB."""
    values: dict[str, float] = {}
    with open(f"/proc/{pid}/status", encoding="ascii") as status:
        for line in status:
            name, _, rest = line.partition(":")
            if name in names:
                amount, unit = rest.split()
                if unit != "kB":
                    raise RuntimeError(f"unexpected unit {unit!r} in /proc/{pid}/status")
                values[name] = int(amount) / 1024.0
    missing = set(names) - set(values)
    if missing:
        raise RuntimeError(f"/proc/{pid}/status lacks {', '.join(sorted(missing))}")
    return values


def count_cycles(watcher: can.BusABC, status: ControllerStatusDecoder, cycles: int,
                 timeout_s: float) -> None:
    """Read the hub until ``cycles`` CONTROLLER_STATUS frames were seen; the last one is
    decoded into ``status`` (the state the process was in)."""
    seen = 0
    frame_id = status.codec.frame_id
    deadline = time.monotonic() + timeout_s
    last: can.Message | None = None
    while seen < cycles:
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            raise RuntimeError(f"only {seen} of {cycles} CONTROLLER_STATUS frames within "
                               f"{timeout_s:g} s")
        message = watcher.recv(timeout=min(remaining, 1.0))
        if message is not None and message.arbitration_id == frame_id:
            seen += 1
            last = message
    if last is None or not status.handle(last):
        raise RuntimeError("the last CONTROLLER_STATUS frame did not decode")


def measure(runs: int, quick: bool) -> list[Measurement]:
    cycles = QUICK_CYCLES if quick else CYCLES
    warm_fuzzy_cache()
    database = load_database()
    # a socketcand read that splits a frame is normal at these rates; python-can warns
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    rss_mb: list[float] = []
    ready_mb: list[float] = []
    peak_mb: list[float] = []
    with tempfile.TemporaryDirectory(prefix="rowpilot-rss-") as directory, \
            NotifyListener() as listener, hub_traffic() as (_traffic, port):
        config = Path(directory) / "rss.yaml"
        config.write_text(yaml.safe_dump({"loop": LOOP_SETTINGS}), encoding="utf-8")
        for _ in range(runs):
            status = ControllerStatusDecoder(database)  # fresh: a new process's counters
            watcher = open_bus(BusConfig(interface="socketcand", channel=CHANNEL,
                                         host="127.0.0.1", port=port), ())
            listener.drain()
            process = spawn(["-m", "firmware.cli", "run", "--config", str(config), "--hub",
                             f"127.0.0.1:{port}", "--autostart"], listener.environment())
            try:
                listener.wait_ready(process)
                ready_mb.append(status_fields(process.pid)["VmRSS"])
                count_cycles(watcher, status, cycles, COUNT_TIMEOUT_S)
                fields = status_fields(process.pid)
                record = status.record
                if record.nav_state != NavState.FORWARD or record.faults:
                    raise RuntimeError(f"rowpilot run was not driving a clean pass: state "
                                       f"{record.nav_state}, faults {record.faults}")
            finally:
                watcher.shutdown()
                output = stop(process)
            if process.returncode != 0 or "stopping:" not in output:
                raise RuntimeError(f"rowpilot run ended with {process.returncode}: {output}")
            rss_mb.append(fields["VmRSS"])
            peak_mb.append(fields["VmHWM"])
    details: dict[str, float | str] = {
        "cycles": float(cycles), "rate_hz": RATE_HZ,
        "rss_at_ready_mb_median": statistics.median(ready_mb),
        "growth_after_ready_mb_median": statistics.median(
            after - before for after, before in zip(rss_mb, ready_mb, strict=True)),
        "peak_vmhwm_mb_median": statistics.median(peak_mb),
    }
    return [Measurement(
        "rss_mb", tuple(rss_mb), "MB", Goal("report"),
        f"VmRSS of a fresh `rowpilot run` (hub, peers' traffic) after {cycles} cycles at "
        f"{RATE_HZ:g} Hz", COMMAND, details)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_CYCLES} cycles, 2 runs")
    parser.add_argument("--runs", type=int, help="processes (default 5, quick 2)")
    arguments = parser.parse_args(argv)
    runs = arguments.runs or (2 if arguments.quick else 5)
    print_measurements(measure(runs, arguments.quick))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
