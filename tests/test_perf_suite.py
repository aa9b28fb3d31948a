"""`rowpilot perf --quick` runs every figure of the suite end to end; no time is asserted.

Quick sizes prove the code runs: every figure of issue 7 is present in the JSON with as many
values as runs, finite, with its goal and the command that reproduces it, and the table is
written between the markers of the performance document without touching the text around.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from firmware.cli import main
from tools.perf.measurement import Goal
from tools.perf.report import BEGIN_MARKER, END_MARKER, update_document
from tools.perf.suite import FIGURE_ORDER, select_groups


def test_quick_suite_reports_every_figure(tmp_path: Path) -> None:
    output = tmp_path / "perf.json"
    document = tmp_path / "PERFORMANCE.md"
    document.write_text(f"# Performance\n\nbefore\n\n{BEGIN_MARKER}\nold table\n{END_MARKER}\n"
                        "\nafter: what holds a goal back\n", encoding="utf-8")
    assert main(["perf", "--quick", "--json", str(output), "--write-docs", str(document)]) == 0
    report = json.loads(output.read_text(encoding="utf-8"))
    assert report["quick"] is True and report["runs"] == 2
    figures = report["figures"]
    assert list(figures) == list(FIGURE_ORDER)
    for name, figure in figures.items():
        assert figure["runs"] == 2 == len(figure["values"]), name
        assert all(value is not None and math.isfinite(value) for value in figure["values"]), name
        assert figure["min"] <= figure["median"] <= figure["max"], name
        assert figure["command"] and figure["anchor"] and figure["goal"], name
    assert figures["allocations_per_cycle"]["goal"] == "= 0"
    assert figures["fuzzy_speedup_vs_skfuzzy"]["min"] > 1.0  # the compiled table is faster
    text = document.read_text(encoding="utf-8")
    assert "old table" not in text and "before" in text and "what holds a goal back" in text
    assert all(f"`{name}`" in text for name in FIGURE_ORDER)


def test_document_without_markers_gets_the_table_appended(tmp_path: Path) -> None:
    document = tmp_path / "PERFORMANCE.md"
    document.write_text("# Performance\n\nhand-written\n", encoding="utf-8")
    update_document(document, "| table |")
    update_document(document, "| newer table |")  # the second write replaces the first
    text = document.read_text(encoding="utf-8")
    assert text.count(BEGIN_MARKER) == 1 and "| newer table |" in text
    assert "| table |" not in text and "hand-written" in text


def test_unknown_group_is_refused_with_exit_code_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["perf", "--quick", "--only", "fuzzy,warp"]) == 2
    assert "unknown group warp" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown group"):
        select_groups(["warp"])


@pytest.mark.parametrize(("goal", "measured", "expected"), [
    (Goal("at_least", 5000.0), 5000.0, True), (Goal("at_least", 5000.0), 4999.0, False),
    (Goal("at_most", 1.5), 1.5, True), (Goal("at_most", 1.5), 1.51, False),
    (Goal("equal", 0.0), 0.0, True), (Goal("equal", 0.0), 0.0001, False),
    (Goal("report"), 12.0, None),
])
def test_goal_verdicts(goal: Goal, measured: float, expected: bool | None) -> None:
    assert goal.holds(measured) is expected
