"""`rowpilot replay`: offline lockstep replay, golden-reference check, real-time playback."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from firmware.config_loader import load_config
from firmware.config_schema import BusConfig, RuntimeConfig
from firmware.errors import ConfigError, LogFormatError
from tools.replay.log_input import LogSource
from tools.replay.reference_check import first_divergence, read_reference, write_candump
from tools.replay.replay_engine import ReplayEngine, ReplayResult

EXIT_OK = 0
EXIT_MISMATCH = 1


def replay_config(path: str | None) -> RuntimeConfig:
    """A runtime configuration, or a bench scenario file (its runtime sections are used)."""
    if not path:
        return RuntimeConfig()
    from tools.bench.scenario_schema import ScenarioConfig, runtime_config

    scenario: ScenarioConfig = load_config(path, ScenarioConfig)
    return runtime_config(scenario)


def _progress(now: float, frames: int) -> None:
    sys.stderr.write(f"\r  replayed {frames:>9,} input frames, t = {now:10.3f} s ")
    sys.stderr.flush()


def print_summary(result: ReplayResult, source: LogSource) -> None:
    statistics = source.statistics
    print(f"replay: {result.input_frames} input frames over "
          f"{result.end_time - result.start_time:.3f} s, {result.cycles} cycles, "
          f"{len(result.outputs)} frames sent, {result.ignored_frames} frames on other IDs ignored")
    if statistics.skipped_lines:
        print(f"skipped {statistics.skipped_lines} unreadable lines (first: {statistics.first_skipped})")
    print("state transitions:")
    for when, before, after in result.transitions:
        print(f"  {when:12.3f}  {before} -> {after}")
    print("supervisor:")
    for when, before, after in result.supervisor_changes:
        print(f"  {when:12.3f}  {before} -> {after}")
    print("faults raised:" + ("" if result.faults_raised else " none"))
    for when, name in result.faults_raised:
        print(f"  {when:12.3f}  {name}")
    print("frames rejected:" + ("" if result.rejects or result.dropped_cycles else " none"))
    for message, counts in result.rejects.items():
        print(f"  {message}: " + ", ".join(f"{reason} {count}" for reason, count in counts.items()))
    if result.dropped_cycles:
        print(f"  perception cycles dropped (incomplete or mixed): {result.dropped_cycles}")


def run_replay_command(arguments: argparse.Namespace) -> int:
    config = replay_config(arguments.config)
    source = LogSource(Path(arguments.input))
    if arguments.play:
        return _play(arguments, source, config)
    progress = None if arguments.quiet or not sys.stderr.isatty() else _progress
    engine = ReplayEngine(config, autostart=arguments.autostart, progress=progress)
    started = time.perf_counter()
    result = engine.run(source.frames())
    if progress is not None:
        sys.stderr.write("\n")
    if source.statistics.skipped_lines and not arguments.summary:
        print(f"rowpilot replay: skipped {source.statistics.skipped_lines} unreadable lines "
              f"(first: {source.statistics.first_skipped})", file=sys.stderr)
    if arguments.summary:
        print_summary(result, source)
        print(f"wall time {time.perf_counter() - started:.3f} s")
    if arguments.out:
        write_candump(result.outputs, arguments.out)
    if arguments.update:
        write_candump(result.outputs, arguments.update)
        print(f"reference written: {arguments.update} ({len(result.outputs)} frames)")
    if arguments.check:
        try:
            expected = read_reference(arguments.check)
        except LogFormatError as error:
            raise LogFormatError(f"reference {error}") from error
        divergence = first_divergence(expected, result.outputs)
        if divergence is not None:
            print(f"rowpilot replay: output differs from {arguments.check}: "
                  f"{divergence.describe()}", file=sys.stderr)
            return EXIT_MISMATCH
        print(f"matches {arguments.check} ({len(expected)} frames)")
    return EXIT_OK


def _play(arguments: argparse.Namespace, source: LogSource, config: RuntimeConfig) -> int:
    from drivers.can_bus import open_bus
    from tools.replay.playback import play

    bus_config = BusConfig(interface=arguments.interface, channel=arguments.channel)
    if arguments.hub:
        host, _, port = arguments.hub.rpartition(":")
        if not port.isdigit():
            raise ConfigError(f"--hub: {arguments.hub!r} is not HOST:PORT")
        bus_config = dataclasses.replace(bus_config, interface="socketcand",
                                         host=host or "127.0.0.1", port=int(port))
    bus = open_bus(bus_config, ())
    try:
        sent = play(source.frames(), bus)
    finally:
        bus.shutdown()
    print(f"played {sent} frames onto {bus_config.interface}:{bus_config.channel}")
    return EXIT_OK
