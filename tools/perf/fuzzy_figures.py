"""Compiled fuzzy controller vs scikit-fuzzy, side by side.

``fuzzy_speedup_vs_skfuzzy``: each run draws its own 1,000 random inputs (seed = run) and
times ``ControlSystemSimulation.compute()`` on them, then the compiled controller on the
same inputs (best of 20 passes: its time is well under a millisecond, so one pass is at the
mercy of a single preemption). ``fuzzy_max_abs_error``: each run compares the controller
with ``compute()`` on 2,000 random inputs of its own, the 1,000 timed ones among them, so
five runs cover 10,000 inputs; the figure of record is the maximum over all of them.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_compiler import load_or_compile_table
from firmware.fuzzy_controller import FuzzyController
from tools.perf.measurement import Goal, Measurement

SPEED_INPUTS = 1_000
ACCURACY_INPUTS = 2_000  # per run: five runs make the 10,000 of the figure
CONTROLLER_PASSES = 20
COMMAND = "rowpilot perf --only fuzzy"


def random_inputs(config: FuzzyConfig, count: int, seed: int) -> np.ndarray:
    generator = np.random.default_rng([seed, 7])
    return np.column_stack([
        generator.uniform(config.position_peaks[0], config.position_peaks[-1], count),
        generator.uniform(config.orientation_peaks[0], config.orientation_peaks[-1], count)])


def _reference(config: FuzzyConfig, points: np.ndarray) -> np.ndarray:
    from firmware.fuzzy_design import simulate_points

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # skfuzzy's np.maximum(a, b, out)
        return simulate_points(config, points)


def _controller_seconds(controller: FuzzyController, inputs: list[tuple[float, float]]) -> float:
    best = float("inf")
    for _ in range(CONTROLLER_PASSES):
        started = time.perf_counter()
        for position, orientation in inputs:
            controller(position, orientation)
        best = min(best, time.perf_counter() - started)
    return best


def measure(runs: int, quick: bool) -> list[Measurement]:
    speed_count = 20 if quick else SPEED_INPUTS
    accuracy_count = 40 if quick else ACCURACY_INPUTS
    config = FuzzyConfig()  # the runtime's design and table cache (compiled on a miss)
    table, _ = load_or_compile_table(config)
    controller = FuzzyController(table)
    ratios: list[float] = []
    errors: list[float] = []
    reference_ms: list[float] = []
    controller_ns: list[float] = []
    for run in range(runs):
        points = random_inputs(config, accuracy_count, seed=run)
        timed = points[:speed_count]
        started = time.perf_counter()
        expected_timed = _reference(config, timed)
        reference_seconds = time.perf_counter() - started
        inputs = [(float(position), float(orientation)) for position, orientation in timed]
        table_seconds = _controller_seconds(controller, inputs)
        ratios.append(reference_seconds / table_seconds)
        reference_ms.append(reference_seconds / speed_count * 1e3)
        controller_ns.append(table_seconds / speed_count * 1e9)
        expected = np.concatenate([expected_timed, _reference(config, points[speed_count:])])
        actual = np.array([controller(float(p), float(o)) for p, o in points])
        errors.append(float(np.abs(actual - expected).max()))
    return [
        Measurement(
            "fuzzy_speedup_vs_skfuzzy", tuple(ratios), "×", Goal("at_least", 5000.0),
            f"`ControlSystemSimulation.compute()` on the same {speed_count} inputs",
            COMMAND,
            {"compute_ms_median": _median(reference_ms),
             "controller_ns_median": _median(controller_ns)}),
        Measurement(
            "fuzzy_max_abs_error", tuple(errors), "output units", Goal("at_most", 0.01),
            f"`compute()` on {accuracy_count} random inputs per run "
            f"({accuracy_count * runs} in all)", COMMAND,
            {"inputs": float(accuracy_count * runs), "max_over_all": max(errors)}),
    ]


def _median(values: list[float]) -> float:
    return float(np.median(values))
