"""The suite's outputs: the ``--json`` document and the table of docs/PERFORMANCE.md.

The table is written between two markers of the document, so the hand-written parts around
it (method, misses and what holds them back) stay as they are.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from tools.perf.measurement import Measurement
from tools.perf.suite import SuiteResult

BEGIN_MARKER = "<!-- perf-table:begin (written by `rowpilot perf --write-docs`) -->"
END_MARKER = "<!-- perf-table:end -->"


def _number(value: float) -> float | None:
    return value if math.isfinite(value) else None


def measurement_document(measurement: Measurement) -> dict[str, Any]:
    return {
        "min": _number(measurement.minimum),
        "median": _number(measurement.median),
        "max": _number(measurement.maximum),
        "values": [_number(value) for value in measurement.values],
        "runs": len(measurement.values),
        "unit": measurement.unit,
        "goal": measurement.goal.text(),
        "goal_met": measurement.holds(),
        "anchor": measurement.anchor,
        "command": measurement.command,
        "details": measurement.details,
    }


def json_document(result: SuiteResult) -> dict[str, Any]:
    return {
        "machine": result.machine,
        "runs": result.runs,
        "quick": result.quick,
        "seconds": round(result.seconds, 1),
        "group_seconds": {name: round(value, 1) for name, value in result.group_seconds.items()},
        "figures": {item.name: measurement_document(item) for item in result.ordered()},
    }


def write_json(result: SuiteResult, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(json_document(result), indent=2) + "\n", encoding="utf-8")


def format_value(value: float, unit: str) -> str:
    if not math.isfinite(value):
        return "n/a"
    magnitude = abs(value)
    if unit == "×" and magnitude >= 1000:
        return f"{value:,.0f}×"
    if unit == "×":
        return f"{value:.0f}×" if magnitude >= 100 else f"{value:.1f}×"
    if unit in ("ratio",):
        return f"{value:.2f}"
    if unit == "output units":
        return f"{value:.4f}"
    if unit == "blocks":
        return f"{value:g}"
    if unit == "µs":
        return f"{value:.1f} µs"
    if unit == "MB":
        return f"{value:.1f} MB"
    return f"{value:.3g} {unit}"


def _verdict(measurement: Measurement) -> str:
    holds = measurement.holds()
    if holds is None:
        return "report"
    return "met" if holds else "**missed**"


def markdown_table(result: SuiteResult) -> str:
    machine = result.machine
    lines = [
        f"Measured {machine['date']} by `rowpilot perf` ({result.runs} runs per figure"
        f"{', quick sizes' if result.quick else ''}, {result.seconds / 60:.1f} min in all) on "
        f"{machine['cpu']}, {machine['cores']} cores, Python {machine['python']}, python-can "
        f"{machine['python_can']}, cantools {machine['cantools']}, numpy {machine['numpy']}; "
        f"load average {machine['load_average_start']} at the start, "
        f"{machine.get('load_average_end', 'n/a')} at the end (a shared machine).",
        "",
        "| figure | goal | median | min – max | runs | verdict | anchor (side by side) "
        "| command |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for item in result.ordered():
        lines.append(
            f"| `{item.name}` | {item.goal.text()} | **{format_value(item.median, item.unit)}** "
            f"| {format_value(item.minimum, item.unit)} – "
            f"{format_value(item.maximum, item.unit)} | {len(item.values)} | {_verdict(item)} "
            f"| {item.anchor} | `{item.command}` |")
    return "\n".join(lines)


def update_document(path: Path, table: str) -> None:
    """Replace the text between the markers of ``path`` (appended when they are missing)."""
    text = path.read_text(encoding="utf-8") if path.exists() else "# Performance\n"
    block = f"{BEGIN_MARKER}\n{table}\n{END_MARKER}"
    if BEGIN_MARKER in text and END_MARKER in text:
        head, rest = text.split(BEGIN_MARKER, 1)
        _, tail = rest.split(END_MARKER, 1)
        text = head + block + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(text, encoding="utf-8")
