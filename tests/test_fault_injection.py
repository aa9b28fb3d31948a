"""Fault injection in the closed loop: every named scenario of tools/reliability passes.

Each case is a seeded bench run (the real runtime, the simulated robot and field, the peers
on python-can's virtual bus) with one fault injected; the checks read the WHEEL_COMMAND
frames the motor driver decoded: (0, 0) within one cycle of the configured timeout and never
slew-limited, the gate's speed and speed-up limits, no plant contact, no reversal in a pass,
the documented recovery. `python -m tools.reliability.fault_table` prints the same as a table.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterator

import can
import pytest

from firmware.fault_monitor import Fault
from firmware.nav_state import NavState
from tools.reliability.fault_checks import evaluate
from tools.reliability.fault_injection import (
    PERCEPTION_IDS,
    PORT_FILTER_PYTHON_CAN,
    CrcCorruption,
    FrameFlood,
    Trigger,
    run_with_faults,
)
from tools.reliability.fault_scenarios import (
    FLOOD_RATE_HZ,
    FOREIGN_IDS,
    SCENARIO_NAMES,
    Expectation,
    scenario_by_name,
    scenario_config,
)
from tools.reliability.fault_table import markdown_table, run_scenario


@pytest.fixture(autouse=True)
def _quiet_runtime_logs() -> Iterator[None]:
    """Every fault and failed send is logged; thousands of lines would only slow the run."""
    loggers = [logging.getLogger(name) for name in ("rowpilot", "drivers")]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.ERROR)
    yield
    for logger, level in zip(loggers, levels, strict=True):
        logger.setLevel(level)


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_fault_scenario(name: str) -> None:
    verdict = run_scenario(scenario_by_name(name))
    failed = [check for check, passed in verdict.checks.items() if not passed]
    assert verdict.passed, f"{name}: {failed}: {verdict.observed} {verdict.figures}"
    assert verdict.checks["fault injected"]
    assert verdict.figures["plant_contacts"] == 0


def test_one_percent_crc_corruption_on_the_seed_that_raised_bad_frames() -> None:
    """Seed 4 corrupts 7 frames within one second; counted four times each (with the valid
    frames of their cycles) they once raised BAD_FRAMES (tests/test_bad_frame_rate.py)."""
    verdict = run_scenario(scenario_by_name("crc-corruption-1pct"), seed=4)
    assert verdict.passed, verdict.observed
    assert verdict.figures["faults"] == "none"


def test_a_wrong_expectation_fails() -> None:
    """The checks are not vacuous: a 0.5 s dropout held to the 0.1 s expectation fails."""
    scenario = dataclasses.replace(scenario_by_name("perception-dropout-0.5s"),
                                   expect=Expectation(text="no fault, no stop"))
    verdict = run_scenario(scenario)
    assert not verdict.passed
    assert not verdict.checks["no stop"] and not verdict.checks["no other fault"]
    assert "PERCEPTION_TIMEOUT" in str(verdict.figures["faults"])


def test_python_can_filter_would_starve_the_loop_under_the_flood() -> None:
    """Why the port filters every interface but socketcan itself: with python-can's software
    filter (pcan, slcan, gs_usb, kvaser with several IDs) a zero-timeout receive returns None
    at each foreign frame, the drain ends, the valid frames queue behind the flood and the
    inputs time out."""
    scenario = dataclasses.replace(scenario_by_name("frame-flood-10x"),
                                   port_filter=PORT_FILTER_PYTHON_CAN)
    config = scenario_config(scenario, 1)
    injections = [FrameFlood(FLOOD_RATE_HZ, FOREIGN_IDS, duration=1.0,
                             trigger=Trigger(NavState.FORWARD, 1.5))]
    result, run = run_with_faults(config, injections, PORT_FILTER_PYTHON_CAN)
    verdict = evaluate(scenario, config, result, run)
    assert not verdict.passed
    assert max(run.observation.backlog) > 30_000  # nearly the whole flood still queued
    assert max(run.observation.drained) < 10  # the drain ended at every foreign frame
    assert run.observation.backlog[-1] > 0  # still not drained at the end of the run
    seen = 0
    for faults in run.observation.faults:
        seen |= faults
    assert seen & Fault.PERCEPTION_TIMEOUT  # the inputs starved: the robot stops


def _corrupted(seed: int) -> list[int]:
    corruption = CrcCorruption(0.01, seed)
    chosen = []
    for index in range(5000):
        message = can.Message(arbitration_id=PERCEPTION_IDS[index % 3], data=bytearray(8),
                              is_extended_id=False)
        if corruption.peer_frame(message, index * 0.01) is not message:
            chosen.append(index)
    return chosen


def test_injections_are_seeded() -> None:
    first = _corrupted(1)
    assert first == _corrupted(1)
    assert first != _corrupted(2)
    assert 20 <= len(first) <= 90  # ≈ 1 % of 5000


def test_table_lists_every_scenario() -> None:
    verdicts = [run_scenario(scenario_by_name("lost-cycle-mid-row"))]
    table = markdown_table(verdicts)
    assert table.splitlines()[0] == "| scenario | injected | expected | observed | pass |"
    assert "| lost-cycle-mid-row |" in table and table.rstrip().endswith("| yes |")
