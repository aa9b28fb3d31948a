"""Configuration fuzzing (issue 8): mutated files, every one refused by `rowpilot run` with
exit code 2 and the key named, none touching the bus; valid mutations connect.

CI runs 300 refused (10 of each kind, 20 of them as real subprocesses) and 9 valid ones
(subprocesses) in about 20 s. The full run (500 refused, 45 valid, 30 refused ones also as
subprocesses, about 55 s) is ``python -m tools.reliability.config_fuzz --count 500 --seed 1``;
figures in docs/reliability/config_fuzzing.md.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from firmware.config_loader import parse_config
from firmware.config_schema import RuntimeConfig
from firmware.errors import ConfigError
from tools.reliability import config_fuzz
from tools.reliability.config_fuzz import fuzz, judge, run_in_process, write_file
from tools.reliability.config_fuzzer import ConfigFuzzer, Mutation, default_document, dump

CI_COUNT = 300  # the full 500: see the module docstring
CI_VALID = 9  # one of each valid kind, each a real subprocess that must connect
CI_SUBPROCESS = 20


def test_mutations_are_refused_with_the_key_and_valid_ones_connect(tmp_path: Path) -> None:
    outcomes = fuzz(CI_COUNT, seed=1, valid=CI_VALID, subprocess_sample=CI_SUBPROCESS, jobs=2,
                    directory=tmp_path)
    failed = [f"{outcome.verdict} #{outcome.index} {outcome.kind} {outcome.description}: "
              f"exit {outcome.exit_code}, {outcome.connections} connections: {outcome.message}"
              for outcome in outcomes if outcome.verdict not in ("refused", "accepted")]
    assert not failed, "\n".join(failed[:20])
    verdicts = Counter(outcome.verdict for outcome in outcomes)
    assert verdicts == {"refused": CI_COUNT, "accepted": CI_VALID}
    # the hubs saw exactly one connection per accepted file, and its frames: the check can fail
    accepted = [outcome for outcome in outcomes if outcome.verdict == "accepted"]
    assert all(outcome.connections == 1 and outcome.frames > 0 for outcome in accepted)
    assert sum(outcome.connections for outcome in outcomes) == CI_VALID
    ways = Counter((outcome.way, outcome.verdict) for outcome in outcomes)
    assert ways[("subprocess", "refused")] == CI_SUBPROCESS
    assert ways[("subprocess", "accepted")] == CI_VALID
    kinds = {outcome.kind for outcome in outcomes if outcome.verdict == "refused"}
    assert len(kinds) == len(ConfigFuzzer(1).refusing)
    sampled = {outcome.kind for outcome in outcomes if outcome.way == "subprocess"
               and outcome.verdict == "refused"}
    assert len(sampled) == CI_SUBPROCESS  # different kinds


def test_generator_is_seeded_and_labels_every_mutation() -> None:
    kinds = len(ConfigFuzzer(7).refusing)
    first, again = ConfigFuzzer(7).generate(3 * kinds, 9), ConfigFuzzer(7).generate(3 * kinds, 9)
    assert [mutation.content for mutation in first] == [mutation.content for mutation in again]
    assert [mutation.content for mutation in first] != [
        mutation.content for mutation in ConfigFuzzer(8).generate(3 * kinds, 9)]
    refusing = [mutation for mutation in first if not mutation.expected_accepted]
    assert Counter(mutation.kind for mutation in refusing) == {
        kind: 3 for kind in {mutation.kind for mutation in refusing}}
    assert len({mutation.kind for mutation in refusing}) == kinds >= 30
    assert len({mutation.kind for mutation in first if mutation.expected_accepted}) == 9
    # what the refusal must say: a key path, else a fragment (not YAML, not text, top level)
    assert all(mutation.key or mutation.message for mutation in refusing)
    assert {mutation.kind for mutation in refusing if mutation.key is None} == {
        "top_level_wrong_type", "not_yaml", "not_text", "deep_nesting"}


def test_a_wrongly_accepted_file_is_caught_by_the_hub(tmp_path: Path) -> None:
    """The hub check is not vacuous: a valid file labelled as refused is reported as having
    opened the bus, with its connection and frames counted."""
    document = default_document()
    document["realtime"]["freeze_gc"] = False
    mislabelled = Mutation(1, "probe", "loop.rate_hz", False, "a valid file", dump(document))
    outcome = run_in_process(mislabelled, write_file(mislabelled, tmp_path))
    assert outcome.exit_code == 0
    assert outcome.verdict == "bus_opened"
    assert outcome.connections == 1


def test_a_refusal_must_name_the_labelled_key() -> None:
    path = Path("robot.yaml")
    mutation = Mutation(1, "below_range", "loop.rate_hz", False, "", b"", "out of range")
    line = f"rowpilot run: {path}: loop.rate_hz: 5.0 (float) is out of range (allowed 10 .. 1000)"
    assert judge(mutation, path, 2, line + "\n", 0, 0) == "refused"
    assert judge(mutation, path, 2, line.replace("loop.rate_hz", "loop") + "\n", 0, 0) \
        == "key_missing"
    assert judge(mutation, path, 2, line.replace("out of range", "bad") + "\n", 0, 0) \
        == "key_missing"
    assert judge(mutation, path, 1, line + "\n", 0, 0) == "wrong_exit"
    assert judge(mutation, path, 2, "Traceback (most recent call last):\n", 0, 0) == "traceback"
    assert judge(mutation, path, 2, line + "\n", 1, 0) == "bus_opened"


def test_missing_means_default_but_misspelt_means_refused() -> None:
    """The loader's real rule, which the fuzzer follows: a section or key left out keeps its
    defaults (valid); the same section or key spelt wrong is an unknown key (refused)."""
    assert parse_config("vehicle:\n  body_length: 2.0\n") == RuntimeConfig()
    assert parse_config("loop:\n") == RuntimeConfig()
    for text, key in (("Loop:\n  rate_hz: 100\n", "Loop"),
                      ("loop:\n  rate_hz_: 100\n", "loop.rate_hz_")):
        with pytest.raises(ConfigError, match=rf"^f: {key}: unknown key"):
            parse_config(text, source="f")


def test_the_command_prints_counts_per_kind_and_writes_json(tmp_path: Path, capsys) -> None:
    report = tmp_path / "fuzz.json"
    assert config_fuzz.main(["--count", "30", "--valid", "0", "--subprocess", "0", "--seed", "3",
                             "--json", str(report)]) == 0
    printed = capsys.readouterr().out
    assert "not_yaml" in printed and "bus_opened" in printed
    written = json.loads(report.read_text())
    assert sum(counts["refused"] for counts in written["summary"].values()) == 30
    assert len(written["outcomes"]) == 30
