"""`rowpilot perf`: run the performance suite, print the table, write JSON and the docs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tools.perf.report import markdown_table, update_document, write_json
from tools.perf.suite import GROUPS, MINIMUM_FULL_RUNS, run_suite


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", help="write every figure (min / median / max, runs) as JSON")
    parser.add_argument("--quick", action="store_true",
                        help="tiny sizes: proves the suite runs (CI); the figures mean nothing")
    parser.add_argument("--runs", type=int, default=None,
                        help=f"runs per figure (default {MINIMUM_FULL_RUNS}; quick: 2)")
    parser.add_argument("--only", help=f"comma-separated groups: {', '.join(GROUPS)}")
    parser.add_argument("--write-docs", metavar="FILE",
                        help="write the table into FILE between its markers "
                             "(docs/PERFORMANCE.md)")


def run_perf_command(arguments: argparse.Namespace) -> int:
    runs = arguments.runs if arguments.runs is not None else (2 if arguments.quick
                                                               else MINIMUM_FULL_RUNS)
    if runs < 1:
        print("rowpilot perf: --runs must be at least 1", file=sys.stderr)
        return 2
    if not arguments.quick and runs < MINIMUM_FULL_RUNS:
        print(f"rowpilot perf: note: fewer than {MINIMUM_FULL_RUNS} runs per figure",
              file=sys.stderr)
    only = [name.strip() for name in arguments.only.split(",")] if arguments.only else None
    try:
        result = run_suite(runs, arguments.quick, only,
                           progress=lambda group: print(f"measuring {group} ...",
                                                        file=sys.stderr, flush=True))
    except ValueError as error:
        print(f"rowpilot perf: {error}", file=sys.stderr)
        return 2
    table = markdown_table(result)
    print(table)
    if arguments.json:
        write_json(result, Path(arguments.json))
    if arguments.write_docs:
        update_document(Path(arguments.write_docs), table)
    return 0
