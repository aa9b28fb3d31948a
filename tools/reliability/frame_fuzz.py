"""Frame fuzzing, the full run (issue 8): seeded frames through the drivers, the runtime
and ``rowpilot replay``, judged by an independent validator.

    python -m tools.reliability.frame_fuzz --frames 1000000 --seed 1 [--json FILE]

Prints a table per generation kind (generated, accepted, ignored, rejected per reason,
exceptions, false accepts/rejects) for the drivers path, one line per path, the replay's
aggregate comparison, and the wall time. Exit 1 when any path raised, accepted a frame the
validator refuses or disagrees with it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

from tools.reliability.fuzz_harness import REASONS, FuzzReport, run_fuzz

SHORT_REASONS = {"WRONG_FRAME_TYPE": "type", "BAD_DLC": "dlc", "BAD_CRC": "crc",
                 "REPEATED_COUNTER": "repeat", "OUT_OF_RANGE": "range"}


def failures(report: FuzzReport) -> list[str]:
    """What makes the run fail (empty: every check held)."""
    problems = []
    for name, path in report.paths.items():
        for label, value in (("exceptions", path.exceptions),
                             ("false accepts", path.false_accepts),
                             ("false rejects", path.false_rejects),
                             ("reason differences", path.reason_differences),
                             ("cycle mismatches", path.cycle_mismatches),
                             ("value mismatches", path.value_mismatches),
                             ("supervisor changes on refused frames", path.supervisor_violations),
                             ("wheels commanded while not allowed", path.unsafe_outputs)):
            if value:
                problems.append(f"{name}: {value} {label}")
    if report.bus is not None and not report.bus.agrees:
        problems.append("bus: decisions differ from the validator"
                        + (f" ({report.bus.first_exception.splitlines()[-1]})"
                           if report.bus.first_exception else ""))
    if report.replay is not None and not report.replay.agrees:
        problems.append("replay: decisions differ from the validator"
                        + (f" ({report.replay.exception.splitlines()[-1]})"
                           if report.replay.exception else ""))
    return problems


def format_report(report: FuzzReport) -> str:
    lines = [f"frame fuzzing: {report.frames:,} frames, seed {report.seed}", "",
             "drivers path (PerceptionBoard, MotorDriver, OperatorLink), per generation kind:"]
    header = (f"{'kind':<18} {'generated':>9} {'accepted':>8} {'ignored':>8} "
              + " ".join(f"{SHORT_REASONS[reason]:>7}" for reason in REASONS)
              + f" {'exc':>4} {'false+':>6} {'false-':>6}")
    lines += [header, "-" * len(header)]
    drivers = report.paths["drivers"]
    for kind, tally in sorted(drivers.kinds.items(), key=lambda item: -item[1].generated):
        lines.append(f"{kind.lower():<18} {tally.generated:>9,} {tally.accepted:>8,} "
                     f"{tally.ignored:>8,} "
                     + " ".join(f"{tally.rejects[reason]:>7,}" for reason in REASONS)
                     + f" {tally.exceptions:>4} {tally.false_accepts:>6} {tally.false_rejects:>6}")
    lines.append("")
    for name, path in report.paths.items():
        lines.append(
            f"{name:<8} exceptions {path.exceptions}, false accepts {path.false_accepts}, "
            f"false rejects {path.false_rejects}, reason differences {path.reason_differences}, "
            f"cycles {path.cycles:,} (validator {path.validator_cycles:,}, mismatches "
            f"{path.cycle_mismatches}), value mismatches {path.value_mismatches}, counter "
            f"jumps accepted {path.counter_jumps:,}"
            + (f", supervisor changes on refused frames {path.supervisor_violations}, "
               f"wheels commanded while not allowed {path.unsafe_outputs}"
               if name == "runtime" else ""))
        if path.first_exception:
            lines.append("  first exception: " + path.first_exception)
    lines.append(f"validator: {report.validator_accepted:,} frames accepted, "
                 f"{report.validator_dropped_cycles:,} unfinished perception cycles dropped; "
                 f"a lenient assembler (interleaved cycles allowed) would complete "
                 f"{report.lenient_cycles:,} cycles instead of "
                 f"{report.paths['drivers'].validator_cycles:,}")
    bus = report.bus
    if bus is not None:
        lines.append(
            f"bus      {bus.frames_sent:,} frames over a virtual bus into BusPort and "
            f"Runtime.cycle ({bus.runtime_cycles:,} cycles, at most {bus.max_frames_per_cycle} "
            f"frames handled in one): exceptions {bus.exceptions}, {bus.filtered_frames:,} "
            f"filtered by the port, error frames {bus.error_frames:,} counted by the port (of "
            f"{bus.error_frames_sent:,}); accepted per message and rejects per reason "
            f"{'equal to' if bus.agrees else 'DIFFERENT from'} the validator's; cycles "
            f"{bus.cycles:,} (validator {bus.validator_cycles:,})")
        if bus.first_exception:
            lines.append("  first exception: " + bus.first_exception)
    replay = report.replay
    if replay is not None:
        if replay.exception:
            lines.append("replay   raised: " + replay.exception)
        else:
            lines.append(
                f"replay   {replay.frames_read:,} frames read back from the candump log in "
                f"{replay.wall_s:.1f} s, {replay.ignored:,} on other IDs; accepted per "
                f"message and rejects per reason "
                f"{'equal to' if replay.agrees else 'DIFFERENT from'} the validator's; "
                f"cycles {replay.cycles:,} (validator {replay.validator_cycles:,})")
    lines.append(f"wall time {report.wall_s:.1f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--replay-frames", type=int, default=None,
                        help="frames written to the candump log and replayed (default all)")
    parser.add_argument("--log", type=Path, default=None,
                        help="keep the fuzzed candump log here (default: a temporary file)")
    parser.add_argument("--json", type=Path, default=None, help="write the figures as JSON")
    arguments = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="rowpilot-fuzz-") as directory:
        log_path = arguments.log or Path(directory) / "fuzz.log"
        report = run_fuzz(arguments.frames, arguments.seed, log_path, arguments.replay_frames)
    print(format_report(report))
    problems = failures(report)
    for problem in problems:
        print("FAIL " + problem, file=sys.stderr)
    if arguments.json:
        arguments.json.write_text(json.dumps(dataclasses.asdict(report), indent=1) + "\n",
                                  encoding="utf-8")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
