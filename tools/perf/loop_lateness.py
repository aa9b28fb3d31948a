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
- Each real window opens its own bus connection and runtime, outside the timed window: a
  runtime left alone for 5 s would come back with timed-out inputs and latched faults and do
  less work than in a pass. The window then checks the runtime drove FORWARD, enabled.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from array import array
from dataclasses import replace

from drivers.can_bus import BusPort
from firmware.clock import MonotonicClock
from firmware.config_schema import BusConfig, RuntimeConfig, SupervisorConfig
from firmware.fuzzy_controller import load_fuzzy_controller
from firmware.nav_state import NavState
from firmware.rate_keeper import RateKeeper
from firmware.realtime import freeze_garbage_collector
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
COMMAND = "python -m tools.perf.loop_lateness"


class RecordingClock(MonotonicClock):
    """The service clock; after each sleep, records lateness (s) into a preallocated array."""

    def __init__(self, capacity: int) -> None:
        self.lateness = array("d", bytes(8 * capacity))
        self.count = 0

    def sleep_until(self, deadline: float) -> None:
        super().sleep_until(deadline)
        late = time.monotonic() - deadline
        if self.count < len(self.lateness):
            self.lateness[self.count] = late
            self.count += 1

    def reset(self) -> None:
        self.count = 0

    def window(self, cycles: int) -> list[float]:
        """The last ``cycles`` recorded values (the lead-in before them is dropped)."""
        if self.count < cycles:
            raise RuntimeError(f"{self.count} wake-ups recorded, {cycles} expected")
        return list(self.lateness[self.count - cycles:self.count])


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

    def real(self) -> list[float]:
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

    def bare(self) -> list[float]:
        self._prepare()
        keeper = RateKeeper(RATE_HZ, self.clock, self.config.loop.lag_window_cycles,
                            self.config.loop.lag_limit_fraction)
        for _ in range(self.lead_in_cycles + self.window_cycles):
            keeper.wait()
        self.overruns["bare"] += keeper.overruns
        return self.clock.window(self.window_cycles)


def measure(runs: int, quick: bool) -> list[Measurement]:
    window_s = QUICK_WINDOW_S if quick else WINDOW_S
    lead_in_s = QUICK_LEAD_IN_S if quick else LEAD_IN_S
    ratios: list[float] = []
    real_p99_us: list[float] = []
    bare_p99_us: list[float] = []
    real_p50_us: list[float] = []
    bare_p50_us: list[float] = []
    with hub_traffic() as (_process, port):
        windows = LatenessWindows(port, window_s, lead_in_s)
        for _ in range(runs):
            real = windows.real()
            bare = windows.bare()
            real_p99 = percentile(real, 0.99)
            bare_p99 = percentile(bare, 0.99)
            ratios.append(real_p99 / max(bare_p99, 1e-9))
            real_p99_us.append(real_p99 * 1e6)
            bare_p99_us.append(bare_p99 * 1e6)
            real_p50_us.append(percentile(real, 0.50) * 1e6)
            bare_p50_us.append(percentile(bare, 0.50) * 1e6)
    details: dict[str, float | str] = {
        "bare_p99_us_median": statistics.median(bare_p99_us),
        "real_p50_us_median": statistics.median(real_p50_us),
        "bare_p50_us_median": statistics.median(bare_p50_us),
        "window_s": window_s, "lead_in_s": lead_in_s, "rate_hz": RATE_HZ,
        "overruns_real": float(windows.overruns["real"]),
        "overruns_bare": float(windows.overruns["bare"]),
        "frames_per_real_cycle": windows.frames_received / max(windows.cycles, 1),
    }
    anchor = ("a bare loop (RateKeeper alone, no work) sleeping to the same absolute "
              f"deadlines in the same process; interleaved {window_s:g} s windows")
    return [
        Measurement("loop_lateness_p99_ratio_vs_bare_loop", tuple(ratios), "ratio",
                    Goal("at_most", 1.2), anchor, COMMAND, details),
        Measurement("loop_lateness_p99_us", tuple(real_p99_us), "µs", Goal("report"),
                    f"the real loop alone, absolute, p99 of a {window_s:g} s window", COMMAND,
                    {"bare_p99_us_median": statistics.median(bare_p99_us)}),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 pairs of 0.5 s windows")
    parser.add_argument("--runs", type=int, help="window pairs (default 6, quick 2)")
    arguments = parser.parse_args(argv)
    runs = arguments.runs or (2 if arguments.quick else 6)
    print_measurements(measure(runs, arguments.quick))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
