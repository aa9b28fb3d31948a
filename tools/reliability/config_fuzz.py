"""Configuration fuzzing: every mutated file through `rowpilot run --config FILE`.

    python -m tools.reliability.config_fuzz --count 500 --seed 1 [--valid 45] [--json FILE]

A refused mutation must exit with code 2, print one ``rowpilot run: FILE: KEY: ...`` line
naming the key it breaks (no traceback), and never open the bus: each run gets its own
loopback hub (``--hub``), which counts client connections and frames sent to it, so a file
that were wrongly accepted would show up there (it would run ``--duration`` seconds and
connect). An accepted mutation must exit 0 *having connected and sent frames* to its hub:
that shows the check can fail. Refused files run in-process (``firmware.cli.main``) for
speed, a sample of them (``--subprocess``) and every accepted one in real subprocesses
``python -m firmware.cli run``; accepted ones only there, since a run applies the file's
real-time options (SCHED_FIFO, mlockall, a frozen garbage collector) to its process.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import json
import logging
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

from tools.loopback_hub import LoopbackHub, _Client
from tools.reliability.config_fuzzer import ConfigFuzzer, Mutation

REFUSED_DURATION_S = 1.0  # a wrongly accepted file stops after this (and is counted)
ACCEPTED_DURATION_S = 0.2
SUBPROCESS_TIMEOUT_S = 60.0
EXIT_USAGE = 2
VERDICTS = ("refused", "accepted", "wrong_exit", "key_missing", "bus_opened", "traceback")


class CountingHub(LoopbackHub):
    """The project's loopback hub, also counting every client and every frame it is sent."""

    def __init__(self) -> None:
        super().__init__(0)
        self.connections = 0
        self.frames_received = 0
        self._count_lock = threading.Lock()

    def __enter__(self) -> CountingHub:
        self.start()
        return self

    def _serve(self, client: _Client) -> None:
        with self._count_lock:  # before the hub's hello: a client that opened the bus got it
            self.connections += 1
        super()._serve(client)

    def _command(self, client: _Client, command: str) -> None:
        if command.split(" ", 1)[0] in ("send", "sendtime"):
            with self._count_lock:
                self.frames_received += 1
        super()._command(client, command)

    def wait_for_frames(self, timeout: float) -> None:
        """An accepted run has exited: let the hub's threads read what it sent."""
        deadline = time.monotonic() + timeout
        while self.frames_received == 0 and time.monotonic() < deadline:
            time.sleep(0.01)


@dataclass(slots=True)
class Outcome:
    index: int
    kind: str
    key: str | None
    description: str
    way: str  # "in-process" or "subprocess"
    exit_code: int
    message: str  # stderr's first line
    connections: int
    frames: int
    verdict: str
    seconds: float


def judge(mutation: Mutation, path: Path, exit_code: int, stderr: str, connections: int,
          frames: int) -> str:
    if "Traceback" in stderr:
        return "traceback"
    if mutation.expected_accepted:
        ok = exit_code == 0 and connections >= 1 and frames >= 1
        return "accepted" if ok else "wrong_exit"
    if connections or frames:
        return "bus_opened"
    if exit_code != EXIT_USAGE:
        return "wrong_exit"
    lines = stderr.strip().splitlines()
    head = f"rowpilot run: {path}: "
    if len(lines) != 1 or not lines[0].startswith(head):
        return "key_missing"
    text = lines[0][len(head):]
    if mutation.key is not None:
        named = f"{mutation.key}" if mutation.key_is_prefix else f"{mutation.key}: "
        if not text.startswith(named):
            return "key_missing"
    if mutation.message and mutation.message not in text:
        return "key_missing"
    return "refused"


def _arguments(mutation: Mutation, path: Path, port: int) -> list[str]:
    duration = ACCEPTED_DURATION_S if mutation.expected_accepted else REFUSED_DURATION_S
    return ["run", "--config", str(path), "--hub", f"127.0.0.1:{port}",
            "--duration", str(duration)]


def run_in_process(mutation: Mutation, path: Path) -> Outcome:
    """`firmware.cli.main` in this process; what it changes process-wide is put back."""
    from firmware.cli import main

    logger = logging.getLogger("rowpilot")
    saved_logger = (logger.handlers[:], logger.level, logger.propagate)
    saved_signals = (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT))
    gc_enabled = gc.isenabled()
    error, output = io.StringIO(), io.StringIO()
    started = time.perf_counter()
    with CountingHub() as hub:
        try:
            with contextlib.redirect_stderr(error), contextlib.redirect_stdout(output):
                exit_code = main(_arguments(mutation, path, hub.port))
        except SystemExit as stop:  # argparse
            exit_code = stop.code if isinstance(stop.code, int) else 1
        except Exception:  # a crash is a finding: reported as a traceback
            import traceback

            error.write(traceback.format_exc())
            exit_code = 1
        finally:
            logger.handlers[:], logger.level, logger.propagate = saved_logger
            signal.signal(signal.SIGTERM, saved_signals[0])
            signal.signal(signal.SIGINT, saved_signals[1])
            if gc.get_freeze_count():
                gc.unfreeze()
            if gc_enabled:
                gc.enable()
        if mutation.expected_accepted:
            hub.wait_for_frames(1.0)
        connections, frames = hub.connections, hub.frames_received
    stderr = error.getvalue()
    return Outcome(mutation.index, mutation.kind, mutation.key, mutation.description,
                   "in-process", exit_code, stderr.strip().splitlines()[0] if stderr.strip()
                   else "", connections, frames,
                   judge(mutation, path, exit_code, stderr, connections, frames),
                   time.perf_counter() - started)


def run_subprocess(mutation: Mutation, path: Path) -> Outcome:
    started = time.perf_counter()
    with CountingHub() as hub:
        command = [sys.executable, "-m", "firmware.cli", *_arguments(mutation, path, hub.port)]
        try:
            completed = subprocess.run(command, capture_output=True, text=True, check=False,
                                       timeout=SUBPROCESS_TIMEOUT_S,
                                       cwd=Path(__file__).resolve().parents[2])
            exit_code, stderr = completed.returncode, completed.stderr
        except subprocess.TimeoutExpired:
            exit_code, stderr = -1, f"timed out after {SUBPROCESS_TIMEOUT_S} s"
        if mutation.expected_accepted:
            hub.wait_for_frames(1.0)
        connections, frames = hub.connections, hub.frames_received
    return Outcome(mutation.index, mutation.kind, mutation.key, mutation.description,
                   "subprocess", exit_code, stderr.strip().splitlines()[0] if stderr.strip()
                   else "", connections, frames,
                   judge(mutation, path, exit_code, stderr, connections, frames),
                   time.perf_counter() - started)


def warm_fuzzy_cache() -> None:
    """Compile the default fuzzy table once, not in several parallel runs at the same time."""
    from firmware.config_schema import FuzzyConfig
    from firmware.fuzzy_compiler import load_or_compile_table

    load_or_compile_table(FuzzyConfig())


def write_file(mutation: Mutation, directory: Path) -> Path:
    path = directory / f"mutation-{mutation.index:05d}-{mutation.kind}.yaml"
    path.write_bytes(mutation.content)
    return path


def subprocess_sample_of(mutations: list[Mutation], size: int, seed: int) -> set[int]:
    """Indices of ``size`` refusing mutations: one of each kind (kinds in a seeded order),
    then a second of each, and so on."""
    by_kind: dict[str, list[Mutation]] = defaultdict(list)
    for mutation in mutations:
        if not mutation.expected_accepted:
            by_kind[mutation.kind].append(mutation)
    kinds = sorted(by_kind)
    random.Random(seed).shuffle(kinds)
    chosen: list[int] = []
    for turn in range(max((len(group) for group in by_kind.values()), default=0)):
        chosen += [by_kind[kind][turn].index for kind in kinds if turn < len(by_kind[kind])]
    return set(chosen[:size])


def fuzz(count: int, seed: int, valid: int, subprocess_sample: int, jobs: int,
         directory: Path) -> list[Outcome]:
    """Generate and check the mutations; ``subprocess_sample`` refusing ones (different
    kinds) and every accepted one run as subprocesses, the rest in-process."""
    mutations = ConfigFuzzer(seed, cache_dir=str(directory / "fuzzy-cache")).generate(count,
                                                                                    valid)
    paths = {mutation.index: write_file(mutation, directory) for mutation in mutations}
    sample = subprocess_sample_of(mutations, subprocess_sample, seed)
    in_subprocess = [mutation for mutation in mutations
                     if mutation.expected_accepted or mutation.index in sample]
    warm_fuzzy_cache()
    outcomes = [run_in_process(mutation, paths[mutation.index]) for mutation in mutations
                if not mutation.expected_accepted and mutation.index not in sample]
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        outcomes += pool.map(lambda mutation: run_subprocess(mutation, paths[mutation.index]),
                             in_subprocess)
    return sorted(outcomes, key=lambda outcome: outcome.index)


def summary(outcomes: list[Outcome]) -> dict[str, dict[str, int]]:
    table: dict[str, Counter[str]] = defaultdict(Counter)
    for outcome in outcomes:
        table[outcome.kind][outcome.verdict] += 1
    return {kind: {verdict: counts[verdict] for verdict in VERDICTS}
            for kind, counts in sorted(table.items())}


def failures(outcomes: list[Outcome]) -> list[Outcome]:
    return [outcome for outcome in outcomes if outcome.verdict not in ("refused", "accepted")]


def print_report(outcomes: list[Outcome], seconds: float) -> None:
    header = f"{'kind':<24}" + "".join(f"{verdict:>12}" for verdict in VERDICTS)
    print(header)
    for kind, counts in summary(outcomes).items():
        print(f"{kind:<24}" + "".join(f"{counts[verdict]:>12}" for verdict in VERDICTS))
    totals = Counter(outcome.verdict for outcome in outcomes)
    print(f"{'total':<24}" + "".join(f"{totals[verdict]:>12}" for verdict in VERDICTS))
    ways = Counter(outcome.way for outcome in outcomes)
    print(f"{len(outcomes)} files ({ways['in-process']} in-process, {ways['subprocess']} "
          f"subprocesses), {sum(outcome.connections for outcome in outcomes)} bus connections "
          f"and {sum(outcome.frames for outcome in outcomes)} frames, all from accepted files "
          f"when 'bus_opened' is 0; {seconds:.1f} s")
    for outcome in failures(outcomes)[:20]:
        print(f"FAIL {outcome.verdict} #{outcome.index} {outcome.kind} {outcome.description}: "
              f"exit {outcome.exit_code}, {outcome.connections} connections, {outcome.frames} "
              f"frames: {outcome.message[:200]}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.reliability.config_fuzz",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=500, help="refused mutations")
    parser.add_argument("--valid", type=int, default=45, help="accepted mutations (valid)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--subprocess", type=int, default=30,
                        help="refused mutations that also run as real subprocesses")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="subprocesses at the same time")
    parser.add_argument("--json", help="write every outcome and the summary as JSON")
    parser.add_argument("--keep", help="write the mutated files to this directory")
    arguments = parser.parse_args(argv)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rowpilot-config-fuzz-") as temporary:
        directory = Path(arguments.keep or temporary)
        directory.mkdir(parents=True, exist_ok=True)
        outcomes = fuzz(arguments.count, arguments.seed, arguments.valid, arguments.subprocess,
                        arguments.jobs, directory)
    seconds = time.perf_counter() - started
    print_report(outcomes, seconds)
    if arguments.json:
        Path(arguments.json).write_text(json.dumps(
            {"seed": arguments.seed, "count": arguments.count, "valid": arguments.valid,
             "seconds": round(seconds, 2), "summary": summary(outcomes),
             "outcomes": [asdict(outcome) for outcome in outcomes]}, indent=1))
    return 1 if failures(outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
