"""The `rowpilot` command: run, bench, replay, config, check-config, fuzzy-surface.

Exit codes: 0 success, 1 a run failed (fault, replay mismatch), 2 bad usage or configuration.
Subcommands import their modules lazily so that `rowpilot run` loads only what it needs.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from firmware import __version__
from firmware.errors import RowpilotError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2


def _config_command(arguments: argparse.Namespace) -> int:
    from firmware.config_loader import render_defaults

    if not arguments.defaults:
        print("rowpilot config: use --defaults to print the default file", file=sys.stderr)
        return EXIT_USAGE
    if arguments.scenario:
        from tools.bench.scenario_schema import SCENARIO_SECTION_DOCS, ScenarioConfig

        sys.stdout.write(render_defaults(ScenarioConfig, SCENARIO_SECTION_DOCS))
    else:
        sys.stdout.write(render_defaults())
    return EXIT_OK


def _check_config_command(arguments: argparse.Namespace) -> int:
    from firmware.config_loader import config_hash, load_config
    from firmware.config_schema import RuntimeConfig

    config: RuntimeConfig = load_config(arguments.file)
    print(f"{arguments.file}: valid (configuration hash {config_hash(config)})")
    return EXIT_OK


def _run_command(arguments: argparse.Namespace) -> int:
    from firmware.service import run_service

    return run_service(arguments)


def _bench_command(arguments: argparse.Namespace) -> int:
    from tools.bench.bench_command import run_bench_command

    return run_bench_command(arguments)


def _replay_command(arguments: argparse.Namespace) -> int:
    from tools.replay.replay_command import run_replay_command

    return run_replay_command(arguments)


def _perf_command(arguments: argparse.Namespace) -> int:
    from tools.perf.perf_command import run_perf_command

    return run_perf_command(arguments)


def _fuzzy_surface_command(arguments: argparse.Namespace) -> int:
    from firmware.config_loader import load_config
    from firmware.config_schema import RuntimeConfig
    from firmware.fuzzy_surface import plot_fuzzy_surface

    config: RuntimeConfig = load_config(arguments.config) if arguments.config else RuntimeConfig()
    plot_fuzzy_surface(config.fuzzy, arguments.out)
    print(f"fuzzy surfaces written to {arguments.out}")
    return EXIT_OK


def build_parser(perf_arguments: bool = True) -> argparse.ArgumentParser:
    """The parser; ``perf_arguments=False`` leaves out the options of `perf` (``main`` does
    so unless "perf" is among the arguments: they import the suite, which `run` never needs
    and which cost its start-up ~10 ms)."""
    parser = argparse.ArgumentParser(prog="rowpilot", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"rowpilot {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log the runtime's events (bench, replay; `run` always logs)")
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run the firmware on a CAN bus (the service)")
    run.add_argument("--config", help="YAML configuration file (defaults when omitted)")
    run.add_argument("--log", help="flight recorder: candump log of every frame received and sent")
    run.add_argument("--interface", help="override bus.interface")
    run.add_argument("--channel", help="override bus.channel")
    run.add_argument("--hub", metavar="HOST:PORT", help="join the loopback hub (socketcand)")
    run.add_argument("--autostart", action="store_true", help="start RUNNING without START")
    run.add_argument("--duration", type=float, default=0.0, help="stop after N seconds (tests)")
    run.set_defaults(handler=_run_command)

    bench = commands.add_parser("bench", help="simulated field, robot and peers on a virtual bus")
    bench.add_argument("--scenario", default=None, help="built-in scenario (seed, vineyard, ...)")
    bench.add_argument("--field", help="scenario/field YAML file")
    bench.add_argument("--seed", type=int, help="override field and noise seeds")
    bench.add_argument("--json", help="write the metrics as JSON")
    bench.add_argument("--plot", help="write a PNG of the run")
    bench.add_argument("--log", help="write the bus traffic as a candump log")
    bench.add_argument("--realtime", action="store_true", help="run in real time")
    bench.add_argument("--hub", metavar="HOST:PORT", help="peers only, on the loopback hub")
    bench.add_argument("--duration", type=float, help="simulated seconds at most")
    bench.add_argument("--quiet", action="store_true", help="no progress line")
    bench.set_defaults(handler=_bench_command)

    replay = commands.add_parser("replay", help="replay a CAN log through the firmware")
    replay.add_argument("input", help="log file (.log .asc .blf .trc .csv, optionally .gz)")
    replay.add_argument("--config", help="YAML configuration file")
    replay.add_argument("--out", help="write the controller's frames as a candump log")
    replay.add_argument("--check", metavar="REF", help="compare the output with a reference log")
    replay.add_argument("--update", metavar="REF", help="write the output as a reference log")
    replay.add_argument("--autostart", action="store_true", help="start RUNNING without START")
    replay.add_argument("--summary", action="store_true", help="print transitions and rejects")
    replay.add_argument("--play", action="store_true", help="play the log onto a bus in real time")
    replay.add_argument("--interface", default="socketcan", help="bus interface for --play")
    replay.add_argument("--channel", default="can0", help="bus channel for --play")
    replay.add_argument("--hub", metavar="HOST:PORT", help="play onto the loopback hub")
    replay.add_argument("--quiet", action="store_true", help="no progress line")
    replay.set_defaults(handler=_replay_command)

    perf = commands.add_parser("perf", help="the performance suite (figures vs their anchors)")
    if perf_arguments:
        from tools.perf.perf_command import add_arguments as add_perf_arguments

        add_perf_arguments(perf)
    perf.set_defaults(handler=_perf_command)

    config = commands.add_parser("config", help="print the default configuration")
    config.add_argument("--defaults", action="store_true", help="print every key with its default")
    config.add_argument("--scenario", action="store_true", help="include the bench sections")
    config.set_defaults(handler=_config_command)

    check = commands.add_parser("check-config", help="validate a configuration file")
    check.add_argument("file")
    check.set_defaults(handler=_check_config_command)

    surface = commands.add_parser("fuzzy-surface", help="draw the fuzzy output surfaces")
    surface.add_argument("--out", required=True, help="PNG file")
    surface.add_argument("--config", help="YAML configuration file")
    surface.set_defaults(handler=_fuzzy_surface_command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = sys.argv[1:] if argv is None else list(argv)
    if words[:1] == ["run"]:
        # before anything else: a stop signal is a clean stop from here (firmware.service)
        from firmware.stop_request import install_for_process

        install_for_process()
    arguments = build_parser(perf_arguments="perf" in words).parse_args(words)
    if arguments.command != "run":
        # Offline commands print their own report; the runtime's log is opt-in there.
        logging.basicConfig(level=logging.INFO if arguments.verbose else logging.ERROR,
                            format="%(levelname)s %(name)s: %(message)s")
    handler: Callable[[argparse.Namespace], int] = arguments.handler
    try:
        return handler(arguments)
    except RowpilotError as error:
        from firmware.errors import ConfigError, LogFormatError

        print(f"rowpilot {arguments.command}: {error}", file=sys.stderr)
        return EXIT_USAGE if isinstance(error, (ConfigError, LogFormatError)) else EXIT_FAILED
    except KeyboardInterrupt:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
