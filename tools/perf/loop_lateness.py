"""Wake-up lateness of the 100 Hz service loop vs a bare loop sleeping to the same deadlines.

Real window: ``firmware.service.ServiceLoop`` with its ``RateKeeper`` runs a fresh
``Runtime`` (autostart, the default configuration, GC frozen and disabled as `rowpilot run`
does) on a python-can ``socketcand`` bus joined to a loopback hub. Bare window: a
``RateKeeper`` alone on the same clock — same absolute deadlines ``start + k·period``, same
sleep (``MonotonicClock.sleep_until``: ``time.sleep`` of the remaining time), no work.
Lateness = wake-up time − deadline, taken by the clock right after the sleep returns (the
same clock object in both windows). Windows of 5 s alternate real, bare, real, bare ...;
each begins with a 1 s lead-in that is not counted (a fresh runtime's first cycle has seen
no perception yet: PERCEPTION_TIMEOUT, cleared after 10 healthy cycles, then INITIAL →
FORWARD, about 0.5 s). A run is one window pair; its figure is p99(real) / p99(bare), and the suite's
median is over the pairs (6 pairs = 60 s of windows in a full run).

Where the parts run, and why:

- Real and bare loop in the same process, one after the other: same interpreter, same
  imported modules, same (frozen, disabled) garbage collector, same scheduler settings.
- The peers (WHEEL_STATUS at 100 Hz echoing WHEEL_COMMAND, perception at 40 Hz) and the hub
  run in another process (``tools.perf.hub_traffic``), as other ECUs on a vehicle's bus do.
  Peers in a thread of this process would take the GIL at their own deadlines, and the
  loop would wait for it on waking: a cost no vehicle has. The peers keep sending through
  both kinds of window, so the bare loop sleeps under the same background load; only the
  controller's connection is closed during a bare window (the hub forwards to nobody, no
  backlog builds up for the next real window). The CPU the peers and the hub use is small
  (a few hundred frames per second) but shared on a 2-core machine: it is in both windows.
- Scheduler: SCHED_FIFO priority 50 for this process during the measurement, as the
  vehicle's unit runs `rowpilot run` (firmware/rowpilot.service: CPUSchedulingPolicy=fifo,
  CPUSchedulingPriority=50); the policy from before is restored afterwards. Under the
  default scheduler the wake-ups of both loops wait behind whatever else the shared machine
  runs (p99 of several ms at a load average of 5 on 2 cores) and the ratio is that noise;
  ``--scheduler other`` measures it so. Where SCHED_FIFO is not allowed the default is
  used and the details say so.
- Each real window opens its own bus connection and runtime, outside the timed window: a
  runtime left alone for 5 s would come back with timed-out inputs and latched faults and do
  less work than in a pass. The window then checks the runtime drove FORWARD, enabled.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from array import array
from dataclasses import replace

from drivers.can_bus import BusPort
from firmware.clock import MonotonicClock
from firmware.config_schema import BusConfig, RealtimeConfig, RuntimeConfig, SupervisorConfig
from firmware.fuzzy_controller import load_fuzzy_controller
from firmware.nav_state import NavState
from firmware.rate_keeper import RateKeeper
from firmware.realtime import apply_scheduling, freeze_garbage_collector
from firmware.runtime import Runtime, Steering
from firmware.service import ServiceLoop
from tools.perf.figure_printing import print_measurements
from tools.perf.hub_traffic import CHANNEL
from tools.perf.measurement import Goal, Measurement
from tools.perf.process_support import hub_traffic

RATE_HZ = 100.0
WINDOW_S = 5.0
QUICK_WINDOW_S = 0.5
LEAD_IN_S = 1.0
QUICK_LEAD_IN_S = 0.5
VEHICLE_FIFO_PRIORITY = 50  # firmware/rowpilot.service
COMMAND = "python -m tools.perf.loop_lateness"


class RecordingClock(MonotonicClock):
    """The service clock; records each wake-up's lateness (s) and, on the next sleep, the
    time spent awake (the cycle's work) into preallocated arrays."""

    def __init__(self, capacity: int) -> None:
        self.lateness = array("d", bytes(8 * capacity))
        self.awake = array("d", bytes(8 * capacity))
        self.count = 0
        self._woke = 0.0

    def sleep_until(self, deadline: float) -> None:
        if 0 < self.count <= len(self.awake):
            self.awake[self.count - 1] = time.monotonic() - self._woke
        super().sleep_until(deadline)
        self._woke = woke = time.monotonic()
        if self.count < len(self.lateness):
            self.lateness[self.count] = woke - deadline
            self.count += 1

    def reset(self) -> None:
        self.count = 0

    def window(self, cycles: int) -> tuple[list[float], list[float]]:
        """(lateness, awake) of the last ``cycles`` wake-ups (the lead-in is dropped; the
        last wake-up's awake time is that of the one before)."""
        if self.count < cycles:
            raise RuntimeError(f"{self.count} wake-ups recorded, {cycles} expected")
        first = self.count - cycles
        return (list(self.lateness[first:self.count]),
                list(self.awake[first - 1:self.count - 1]))


def percentile(values: list[float], share: float) -> float:
    """Nearest-rank percentile (as ``RateKeeper.report``)."""
    ordered = sorted(values)
    return ordered[max(0, min(len(ordered) - 1, math.ceil(share * len(ordered)) - 1))]


class LatenessWindows:
    """Real and bare windows on one clock, against the hub at ``port``."""

    def __init__(self, port: int, window_s: float, lead_in_s: float) -> None:
        config = RuntimeConfig()
        self.config = replace(
            config,
            bus=BusConfig(interface="socketcand", channel=CHANNEL, host="127.0.0.1", port=port),
            loop=replace(config.loop, rate_hz=RATE_HZ),
            # no give-up in a long straight pass (the traffic is one endless corridor)
            navigation=replace(config.navigation, pass_max_distance=10_000.0),
            supervisor=SupervisorConfig(autostart=True))
        self.window_cycles = round(window_s * RATE_HZ)
        self.lead_in_cycles = round(lead_in_s * RATE_HZ)
        self.clock = RecordingClock(self.window_cycles + self.lead_in_cycles + 16)
        self.steering: Steering = load_fuzzy_controller(self.config.fuzzy)
        self.overruns = {"real": 0, "bare": 0}
        self.frames_received = 0
        self.cycles = 0

    def _prepare(self) -> None:
        freeze_garbage_collector(self.config.realtime)  # collect now, then no GC pass
        self.clock.reset()

    def real(self) -> tuple[list[float], list[float]]:
        port = BusPort.from_config(self.config.bus, Runtime.receive_ids())
        if port.bus is None:
            raise RuntimeError(f"cannot join the hub: {port.last_error}")
        try:
            runtime = Runtime(self.config, port, steering=self.steering)
            self._prepare()
            loop = ServiceLoop(runtime, self.clock)  # its RateKeeper starts now
            loop.run((self.lead_in_cycles + self.window_cycles) / RATE_HZ)
        finally:
            port.close()
        # (the last command is the shutdown's Enable 0: check the state, faults, rejects)
        if not (runtime.nav_state is NavState.FORWARD and runtime.supervisor.running
                and not runtime.faults.active and runtime.rejected_frames == 0):
            raise RuntimeError(f"the real loop was not driving a clean pass: state "
                               f"{runtime.nav_state.name}, faults {runtime.faults.active!r}, "
                               f"{runtime.rejected_frames} rejected frames")
        self.overruns["real"] += loop.keeper.overruns
        self.frames_received += runtime.frames_received
        self.cycles += runtime.cycles
        return self.clock.window(self.window_cycles)

    def bare(self) -> tuple[list[float], list[float]]:
        self._prepare()
        keeper = RateKeeper(RATE_HZ, self.clock, self.config.loop.lag_window_cycles,
                            self.config.loop.lag_limit_fraction)
        for _ in range(self.lead_in_cycles + self.window_cycles):
            keeper.wait()
        self.overruns["bare"] += keeper.overruns
        return self.clock.window(self.window_cycles)


class Scheduler:
    """SCHED_FIFO for this thread while measuring (when allowed); the old policy after."""

    def __init__(self, fifo_priority: int) -> None:
        self.fifo_priority = fifo_priority
        self._policy = os.sched_getscheduler(0)
        self._parameters = os.sched_getparam(0)
        self.description = "SCHED_OTHER (default)"

    def __enter__(self) -> Scheduler:
        if self.fifo_priority:
            refused = apply_scheduling(RealtimeConfig(sched_fifo_priority=self.fifo_priority,
                                                      mlockall=False, freeze_gc=False))
            self.description = (f"SCHED_OTHER (SCHED_FIFO {self.fifo_priority} not allowed)"
                                if refused else f"SCHED_FIFO {self.fifo_priority}")
        return self

    def __exit__(self, *exc_info: object) -> None:
        os.sched_setscheduler(0, self._policy, self._parameters)


def measure(runs: int, quick: bool, fifo_priority: int = VEHICLE_FIFO_PRIORITY,
            bare_vs_bare: bool = False) -> list[Measurement]:
    """``bare_vs_bare``: both windows bare (the noise floor of the ratio on this machine)."""
    window_s = QUICK_WINDOW_S if quick else WINDOW_S
    lead_in_s = QUICK_LEAD_IN_S if quick else LEAD_IN_S
    ratios: list[float] = []
    real_p99_us: list[float] = []
    bare_p99_us: list[float] = []
    real_p50_us: list[float] = []
    bare_p50_us: list[float] = []
    real_all: list[float] = []
    bare_all: list[float] = []
    awake_all: list[float] = []
    with hub_traffic() as (_process, port), Scheduler(fifo_priority) as scheduler:
        windows = LatenessWindows(port, window_s, lead_in_s)
        for _ in range(runs):
            real, awake = windows.bare() if bare_vs_bare else windows.real()
            bare, _ = windows.bare()
            real_p99 = percentile(real, 0.99)
            bare_p99 = percentile(bare, 0.99)
            ratios.append(real_p99 / max(bare_p99, 1e-9))
            real_p99_us.append(real_p99 * 1e6)
            bare_p99_us.append(bare_p99 * 1e6)
            real_p50_us.append(percentile(real, 0.50) * 1e6)
            bare_p50_us.append(percentile(bare, 0.50) * 1e6)
            real_all.extend(real)
            bare_all.extend(bare)
            awake_all.extend(awake)
    details: dict[str, float | str] = {
        "scheduler": scheduler.description + (", bare vs bare" if bare_vs_bare else ""),
        "bare_p99_us_median": statistics.median(bare_p99_us),
        "real_p50_us_median": statistics.median(real_p50_us),
        "bare_p50_us_median": statistics.median(bare_p50_us),
        "pooled_p99_ratio": percentile(real_all, 0.99) / max(percentile(bare_all, 0.99), 1e-9),
        "real_max_us": max(real_all) * 1e6,
        "bare_max_us": max(bare_all) * 1e6,
        "real_cycle_awake_us_p50": percentile(awake_all, 0.50) * 1e6,
        "real_cycle_awake_us_p99": percentile(awake_all, 0.99) * 1e6,
        "real_p99_us_windows": " ".join(f"{value:.0f}" for value in real_p99_us),
        "bare_p99_us_windows": " ".join(f"{value:.0f}" for value in bare_p99_us),
        "window_s": window_s, "lead_in_s": lead_in_s, "rate_hz": RATE_HZ,
        "overruns_real": float(windows.overruns["real"]),
        "overruns_bare": float(windows.overruns["bare"]),
        "frames_per_real_cycle": windows.frames_received / max(windows.cycles, 1),
    }
    anchor = ("a bare loop (RateKeeper alone, no work) sleeping to the same absolute "
              f"deadlines in the same process; interleaved {window_s:g} s windows, "
              f"{scheduler.description}")
    return [
        Measurement("loop_lateness_p99_ratio_vs_bare_loop", tuple(ratios), "ratio",
                    Goal("at_most", 1.2), anchor, COMMAND, details),
        Measurement("loop_lateness_p99_us", tuple(real_p99_us), "µs", Goal("report"),
                    f"the real loop alone, absolute, p99 of a {window_s:g} s window, "
                    f"{scheduler.description}", COMMAND,
                    {"bare_p99_us_median": statistics.median(bare_p99_us)}),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 pairs of 0.5 s windows")
    parser.add_argument("--runs", type=int, help="window pairs (default 6, quick 2)")
    parser.add_argument("--scheduler", choices=("fifo", "other"), default="fifo",
                        help=f"fifo: SCHED_FIFO {VEHICLE_FIFO_PRIORITY} as on the vehicle "
                             "(default); other: the default scheduler")
    parser.add_argument("--bare-vs-bare", action="store_true",
                        help="both windows bare: the ratio's noise floor on this machine")
    arguments = parser.parse_args(argv)
    runs = arguments.runs or (2 if arguments.quick else 6)
    priority = VEHICLE_FIFO_PRIORITY if arguments.scheduler == "fifo" else 0
    print_measurements(measure(runs, arguments.quick, priority, arguments.bare_vs_bare))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
