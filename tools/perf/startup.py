"""Start-up: spawning `rowpilot run` until READY=1 vs spawning an import of its dependencies.

Firmware: ``python -m firmware.cli run --interface virtual --channel …`` (a python-can
virtual bus of its own: nothing to wait for on the bus), timed from just before
``subprocess.Popen`` to the moment READY=1 arrives on the unix datagram socket named by
``NOTIFY_SOCKET`` (as systemd sees a Type=notify unit start). Anchor: ``python -c "import
can, cantools, numpy, yaml"`` followed by the same sd_notify datagram, spawned the same way
(same interpreter, environment, working directory, pipes) and timed the same way, so both
end at "ready" and neither includes the interpreter's exit. A run is one pair, the order
inside a pair alternating; the figure is firmware / anchor per pair.

The fuzzy table comes from the cache (``firmware.fuzzy_cache``): the cache is warmed in
this process first (compiled and written once if the design is new), then one untimed
spawn of each command warms the page cache and the ``.pyc`` files. Every timed start of
`rowpilot run` therefore reads the cached table, as a service restart on the vehicle does.
Bytecode: see ``bytecode_environment``; the ratio without a bytecode cache (this machine's
environment as it is) is reported in the details.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

from firmware.config_schema import RuntimeConfig
from firmware.fuzzy_cache import cache_path, design_key
from firmware.fuzzy_controller import load_fuzzy_controller
from tools.perf.figure_printing import print_measurements
from tools.perf.measurement import Goal, Measurement
from tools.perf.process_support import NotifyListener, spawn, stop

COMMAND = "python -m tools.perf.startup"
RUN_ARGUMENTS = ("-m", "firmware.cli", "run", "--interface", "virtual",
                 "--channel", "rowpilot-perf-startup")
ANCHOR_ARGUMENTS = ("-c", "import can, cantools, numpy, yaml\n"
                    "import os, socket\n"
                    "socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM).sendto("
                    "b'READY=1', os.environ['NOTIFY_SOCKET'])")


def bytecode_environment(listener: NotifyListener, cache: str | None) -> dict[str, str]:
    """The spawn environment: NOTIFY_SOCKET, and with ``cache`` a bytecode cache there.

    This machine's environment sets PYTHONDONTWRITEBYTECODE=1 and the project is an
    editable install: without a cache, every start compiles the project's modules from
    source (site-packages have their ``.pyc`` from pip). An installed service has
    bytecode for every module; PYTHONPYCACHEPREFIX gives both commands that, filled by the
    warm-up spawns.
    """
    environment = listener.environment()
    if cache is not None:
        environment.pop("PYTHONDONTWRITEBYTECODE", None)
        environment["PYTHONPYCACHEPREFIX"] = cache
    return environment


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of ``pid`` so far (``/proc/PID/stat``; also of a zombie)."""
    with open(f"/proc/{pid}/stat", encoding="ascii") as stat:
        fields = stat.read().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def time_to_ready(listener: NotifyListener, arguments: tuple[str, ...],
                  environment: dict[str, str]) -> tuple[float, float]:
    """(wall s, CPU s) from spawning ``python ARGUMENTS`` to its READY=1; then stopped.

    The CPU time is read when READY=1 arrives (the anchor is then exiting or a zombie, not
    yet reaped); it is less disturbed by other jobs than the wall time, at 10 ms ticks."""
    listener.drain()
    started = time.monotonic()
    process = spawn(arguments, environment)
    try:
        ready = listener.wait_ready(process)
        cpu = cpu_seconds(process.pid)
    finally:
        stop(process)
    return ready - started, cpu


def warm_fuzzy_cache() -> str:
    """Compile and cache the default design's table if needed; the cache file's path."""
    fuzzy = RuntimeConfig().fuzzy
    load_fuzzy_controller(fuzzy)
    path = cache_path(fuzzy, design_key(fuzzy))
    if not path.exists():
        raise RuntimeError(f"the fuzzy table cache {path} was not written")
    return str(path)


def timed_pairs(listener: NotifyListener, environment: dict[str, str], runs: int
                ) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """((wall s, CPU s) of the firmware, of the anchor) per pair, after one untimed spawn
    of each."""
    firmware: list[tuple[float, float]] = []
    anchor: list[tuple[float, float]] = []
    time_to_ready(listener, RUN_ARGUMENTS, environment)  # warm-up, not counted
    time_to_ready(listener, ANCHOR_ARGUMENTS, environment)
    for run in range(runs):
        if run % 2:
            firmware.append(time_to_ready(listener, RUN_ARGUMENTS, environment))
            anchor.append(time_to_ready(listener, ANCHOR_ARGUMENTS, environment))
        else:
            anchor.append(time_to_ready(listener, ANCHOR_ARGUMENTS, environment))
            firmware.append(time_to_ready(listener, RUN_ARGUMENTS, environment))
    return firmware, anchor


def _ratios(firmware: list[tuple[float, float]], anchor: list[tuple[float, float]],
            index: int) -> list[float]:
    return [mine[index] / max(theirs[index], 1e-3)
            for mine, theirs in zip(firmware, anchor, strict=True)]


def measure(runs: int, quick: bool) -> list[Measurement]:
    cache = warm_fuzzy_cache()
    with NotifyListener() as listener, \
            tempfile.TemporaryDirectory(prefix="rowpilot-pycache-") as bytecode:
        firmware, anchor = timed_pairs(listener, bytecode_environment(listener, bytecode), runs)
        # as this machine's environment gives it (no bytecode cache for the project)
        uncached_firmware, uncached_anchor = timed_pairs(
            listener, bytecode_environment(listener, None), 1 if quick else 3)
    ratios = tuple(_ratios(firmware, anchor, 0))
    details: dict[str, float | str] = {
        "run_to_ready_ms_median": statistics.median(wall for wall, _ in firmware) * 1e3,
        "import_deps_ms_median": statistics.median(wall for wall, _ in anchor) * 1e3,
        "run_to_ready_ms_min": min(wall for wall, _ in firmware) * 1e3,
        "import_deps_ms_min": min(wall for wall, _ in anchor) * 1e3,
        "cpu_ratio_median": statistics.median(_ratios(firmware, anchor, 1)),
        "run_cpu_ms_median": statistics.median(cpu for _, cpu in firmware) * 1e3,
        "import_deps_cpu_ms_median": statistics.median(cpu for _, cpu in anchor) * 1e3,
        "ratio_without_bytecode_cache_median": statistics.median(
            _ratios(uncached_firmware, uncached_anchor, 0)),
        "fuzzy_cache": f"warm ({cache})",
        "bytecode": "cached (PYTHONPYCACHEPREFIX, both commands)",
    }
    return [Measurement(
        "startup_ratio_vs_import_deps", ratios, "ratio", Goal("at_most", 1.3),
        'python -c "import can, cantools, numpy, yaml" + the same READY=1 datagram, spawned '
        "the same way, interleaved", COMMAND, details)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 pairs")
    parser.add_argument("--runs", type=int, help="pairs (default 7, quick 2)")
    arguments = parser.parse_args(argv)
    runs = arguments.runs or (2 if arguments.quick else 7)
    print_measurements(measure(runs, arguments.quick))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
