"""Figures as text, for the modules run alone (``python -m tools.perf.<module>``)."""

from __future__ import annotations

from tools.perf.measurement import Measurement


def print_measurements(measurements: list[Measurement]) -> None:
    for measurement in measurements:
        verdict = {True: "met", False: "MISSED", None: "report"}[measurement.holds()]
        print(f"{measurement.name}: median {measurement.median:.4g} {measurement.unit} "
              f"(min {measurement.minimum:.4g}, max {measurement.maximum:.4g}, "
              f"{len(measurement.values)} runs), goal {measurement.goal.text()}: {verdict}")
        for key, value in measurement.details.items():
            print(f"    {key}: {value:.4g}" if isinstance(value, float) else
                  f"    {key}: {value}")
