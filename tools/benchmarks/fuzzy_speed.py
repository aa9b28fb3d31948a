"""Compiled fuzzy table vs scikit-fuzzy's ``ControlSystemSimulation.compute()``.

Speed over the same 1,000 random inputs, accuracy over 10,000 random inputs (goals: at
least 5,000 x faster, max |error| <= 0.01), compile and warm-start times, and the min vs
product implication difference at the SPEC §4 reference points and over the grid.
Run: ``python -m tools.benchmarks.fuzzy_speed [--write docs/perf/fuzzy.md]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_compiler import compile_table, load_or_compile_table
from firmware.fuzzy_controller import FuzzyController

REFERENCE_POINTS = [(0.0, 0.0), (-0.5, 0.0), (0.0, math.pi / 12), (0.0, math.pi / 6)]
COMMAND = "python -m tools.benchmarks.fuzzy_speed --write docs/perf/fuzzy.md"
NOTES = """## Notes

- The table nodes equal `compute()` to about 1e-14 (tests/test_fuzzy_compiler.py): the
  compiler repeats scikit-fuzzy's steps vectorised (membership functions and
  `interp_membership` from the built system, fmin / fmax, the upsampled universe with the
  cut crossings and the same piecewise-linear centroid). scikit-fuzzy 0.5's own array mode
  cannot be used: it defuzzifies node by node in Python, and crashes (`TypeError` in
  `find_memberships_nd`) on an output term no rule uses, such as `st` in the SPEC table.
- Between nodes each cell is split into two triangles along the diagonal that matches the
  cell centre better: min(mu_orientation, mu_position) bends along both diagonals of every
  peak cell. With bilinear interpolation the same 201 x 201 grid gave a max error of 0.013
  (near the centre, where the slope changes most); with the split it is the figure above.
- Time per `compute()` depends on the machine load (13-28 ms measured here); the ratio
  stayed above 20,000 x in every run.
"""


def random_inputs(config: FuzzyConfig, count: int, seed: int) -> np.ndarray:
    generator = np.random.default_rng(seed)
    return np.column_stack([
        generator.uniform(config.position_peaks[0], config.position_peaks[-1], count),
        generator.uniform(config.orientation_peaks[0], config.orientation_peaks[-1], count)])


def simulate(config: FuzzyConfig, points: np.ndarray) -> np.ndarray:
    from firmware.fuzzy_design import simulate_points

    warnings.simplefilter("ignore", DeprecationWarning)  # skfuzzy's np.maximum(a, b, out)
    return simulate_points(config, points)


def simulate_parallel(config: FuzzyConfig, points: np.ndarray, workers: int) -> np.ndarray:
    if workers <= 1:
        return simulate(config, points)
    chunks = np.array_split(points, workers)
    with ProcessPoolExecutor(workers) as pool:
        return np.concatenate(list(pool.map(simulate, [config] * workers, chunks)))


def time_scikit_fuzzy(config: FuzzyConfig, points: np.ndarray) -> float:
    started = time.perf_counter()
    simulate(config, points)
    return time.perf_counter() - started


def time_controller(controller: FuzzyController, points: np.ndarray, repeats: int) -> float:
    inputs = [(float(position), float(orientation)) for position, orientation in points]
    best = math.inf
    for _ in range(repeats):
        started = time.perf_counter()
        for position, orientation in inputs:
            controller(position, orientation)
        best = min(best, time.perf_counter() - started)
    return best


def warm_start_seconds(config: FuzzyConfig) -> tuple[float, bool]:
    """A fresh interpreter loading the controller from the warm cache; skfuzzy imported?"""
    script = ("import sys, time; started = time.perf_counter()\n"
              "from firmware.config_schema import FuzzyConfig\n"
              "from firmware.fuzzy_controller import load_fuzzy_controller\n"
              f"load_fuzzy_controller(FuzzyConfig(cache_dir={config.cache_dir!r}))\n"
              "print(time.perf_counter() - started, 'skfuzzy' in sys.modules)\n")
    output = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            check=True).stdout.split()
    return float(output[0]), output[1] == "True"


def run(accuracy_points: int, speed_points: int, workers: int) -> str:
    with tempfile.TemporaryDirectory() as cache:
        config = FuzzyConfig(cache_dir=cache)
        started = time.perf_counter()
        table, _ = load_or_compile_table(config)
        compile_seconds = time.perf_counter() - started
        started = time.perf_counter()
        product = compile_table(dataclasses.replace(config, implication="product"))
        product_seconds = time.perf_counter() - started
        warm_seconds, warm_imports_skfuzzy = warm_start_seconds(config)

    controller = FuzzyController(table)
    scaled = FuzzyController(product)
    speed_inputs = random_inputs(config, speed_points, seed=1)
    reference_seconds = time_scikit_fuzzy(config, speed_inputs)
    table_seconds = time_controller(controller, speed_inputs, repeats=50)
    ratio = reference_seconds / table_seconds

    accuracy_inputs = random_inputs(config, accuracy_points, seed=2)
    expected = simulate_parallel(config, accuracy_inputs, workers)
    actual = np.array([controller(float(p), float(o)) for p, o in accuracy_inputs])
    error = np.abs(actual - expected)
    worst = int(np.argmax(error.max(axis=1)))

    grid_difference = np.maximum(np.abs(table.left - product.left),
                                 np.abs(table.right - product.right))
    row, column = np.unravel_index(int(np.argmax(grid_difference)), grid_difference.shape)

    lines = [
        "# Fuzzy controller: compiled table vs scikit-fuzzy",
        "",
        f"Command: `{COMMAND}` (Python {platform.python_version()}, "
        f"{platform.machine()}, {platform.processor() or 'cpu'}).",
        f"Design: SPEC §4 defaults, {table.orientation_axis.size} x "
        f"{table.position_axis.size} grid (`fuzzy.grid_points`), output universe "
        f"{config.universe_points} points; the runtime uses min implication (scikit-fuzzy).",
        "",
        "| figure | value | goal |",
        "|---|---|---|",
        f"| compile, min (start-up on a cache miss) | {compile_seconds:.2f} s | < 10 s |",
        f"| compile, product | {product_seconds:.2f} s | |",
        f"| warm start in a fresh process (imports + cache read) | {warm_seconds:.2f} s, "
        f"skfuzzy imported: {warm_imports_skfuzzy} | skfuzzy not imported |",
        f"| scikit-fuzzy `compute()`, {speed_points} inputs | {reference_seconds:.3f} s "
        f"({reference_seconds / speed_points * 1e3:.2f} ms each) | |",
        f"| compiled table, same {speed_points} inputs (best of 50) | "
        f"{table_seconds * 1e3:.3f} ms ({table_seconds / speed_points * 1e9:.0f} ns each) | |",
        f"| speed ratio | {ratio:,.0f} x | >= 5,000 x |",
        f"| max abs error, {accuracy_points} random inputs (left, right) | "
        f"{error[:, 0].max():.4f}, {error[:, 1].max():.4f} | <= 0.01 |",
        f"| mean / 99th percentile abs error | {error.mean():.5f} / "
        f"{np.percentile(error, 99):.5f} | |",
        f"| worst input (position, orientation rad) | ({accuracy_inputs[worst, 0]:.4f}, "
        f"{accuracy_inputs[worst, 1]:.4f}) | |",
        "",
        "## Min (runtime, scikit-fuzzy) vs product (original) implication",
        "",
        "| (position, orientation) | min (left, right) | product (left, right) | max diff |",
        "|---|---|---|---|",
    ]
    for position, orientation in REFERENCE_POINTS:
        clipped_pair, scaled_pair = controller(position, orientation), scaled(position,
                                                                              orientation)
        difference = max(abs(a - b) for a, b in zip(clipped_pair, scaled_pair, strict=True))
        lines.append(f"| ({position:g}, {orientation:.4f}) | {clipped_pair[0]:.3f}, "
                     f"{clipped_pair[1]:.3f} | {scaled_pair[0]:.3f}, {scaled_pair[1]:.3f} | "
                     f"{difference:.1e} |")
    lines += [
        "",
        f"Max over the grid: {grid_difference.max():.4f} at position "
        f"{table.position_axis[column]:.3f}, orientation {table.orientation_axis[row]:.4f} rad "
        f"(mean {grid_difference.mean():.4f}). At the reference points a single rule fires "
        "fully, so clipping and scaling give the same triangle and the same centroid; the "
        "two differ between term peaks where several rules fire at partial strength.",
        "",
        NOTES,
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--accuracy-points", type=int, default=10_000)
    parser.add_argument("--speed-points", type=int, default=1_000)
    parser.add_argument("--workers", type=int, default=2,
                        help="processes for the scikit-fuzzy accuracy reference")
    parser.add_argument("--write", type=Path, help="also write the report to this file")
    arguments = parser.parse_args()
    report = run(arguments.accuracy_points, arguments.speed_points, arguments.workers)
    print(report)
    if arguments.write:
        arguments.write.parent.mkdir(parents=True, exist_ok=True)
        arguments.write.write_text(report, encoding="utf-8")


if __name__ == "__main__":
    main()
