"""FuzzyConfig.validate refuses inconsistent designs with the key path in the message."""

from __future__ import annotations

import pytest

from firmware.config_loader import parse_config
from firmware.config_schema import FuzzyConfig, RuntimeConfig
from firmware.errors import ConfigError


def test_default_design_is_valid() -> None:
    FuzzyConfig().validate("fuzzy")
    assert parse_config("fuzzy: {grid_points: 101}").fuzzy.grid_points == 101


@pytest.mark.parametrize(("text", "expected"), [
    ("fuzzy: {position_peaks: [-1, -0.5, -0.5, 0.5, 1]}",
     "fuzzy.position_peaks[2]: peaks must be strictly increasing"),
    ("fuzzy: {orientation_peaks: [0.4, 0.2, 0.0, 0.2, 0.4]}",
     "fuzzy.orientation_peaks[1]: peaks must be strictly increasing"),
    ("fuzzy: {orientation_peaks: [-0.5, 0.0, 0.5]}",
     "fuzzy.orientation_peaks: 3 peaks for 5 terms"),
    ("fuzzy: {output_peaks: [-2, -1, -0.5, 0, 0.5, 1, 2]}",
     "fuzzy.output_peaks: wheel output peaks must lie in [-1.0, 1.0]"),
    ("fuzzy: {output_terms: [a, a, b, c, d, e, f]}", "fuzzy.output_terms: term names must be unique"),
    ("fuzzy: {rules: [[[nf, nf]]]}", "fuzzy.rules: expected 5 rows"),
    ("fuzzy: {rules: [[[nf, nf]], [], [], [], []]}", "fuzzy.rules[0]: expected 5 entries"),
])
def test_inconsistent_design_is_refused(text: str, expected: str) -> None:
    with pytest.raises(ConfigError, match=expected.replace("[", r"\[").replace("]", r"\]")):
        parse_config(text, RuntimeConfig)


def _rules_with(row: int, column: int, pair: list[str]) -> list[list[list[str]]]:
    rules = [[list(item) for item in line] for line in FuzzyConfig().rules]
    rules[row][column] = pair
    return rules


def test_rule_entry_must_be_a_pair() -> None:
    config = FuzzyConfig(rules=_rules_with(3, 1, ["nf"]))
    with pytest.raises(ConfigError, match=r"fuzzy\.rules\[3\]\[1\]: expected \[left term"):
        config.validate("fuzzy")


def test_unknown_output_term_is_named() -> None:
    config = FuzzyConfig(rules=_rules_with(2, 4, ["nf", "warp"]))
    with pytest.raises(ConfigError, match=r"fuzzy\.rules\[2\]\[4\]: unknown right output term "
                                          r"'warp'"):
        config.validate("fuzzy")


def test_rule_table_follows_the_term_counts() -> None:
    config = FuzzyConfig(position_terms=["l", "c", "r"], position_peaks=[-1.0, 0.0, 1.0],
                         orientation_terms=["l", "r"], orientation_peaks=[-0.5, 0.5],
                         rules=[[["sf", "sf"]] * 3, [["sb", "sb"]] * 3])
    config.validate("fuzzy")
    with pytest.raises(ConfigError, match=r"fuzzy\.rules\[1\]: expected 3 entries"):
        FuzzyConfig(position_terms=["l", "c", "r"], position_peaks=[-1.0, 0.0, 1.0],
                    orientation_terms=["l", "r"], orientation_peaks=[-0.5, 0.5],
                    rules=[[["sf", "sf"]] * 3, [["sb", "sb"]] * 2]).validate("fuzzy")
