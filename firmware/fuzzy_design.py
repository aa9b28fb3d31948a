"""The fuzzy steering design of SPEC §4 as a scikit-fuzzy ``ControlSystem``.

The design is data (``FuzzyConfig``); this module turns it into scikit-fuzzy objects. It is
the reference the compiled lookup table is checked against, and the only module that
imports scikit-fuzzy (lazily, so a service starting from a cached table never loads it).

Membership functions are triangles on neighbouring peaks. Each universe contains every
peak, so the discretised triangles are exact (piecewise linear with breakpoints on nodes).
Input universes span the outer peaks; the outer input terms are shoulders (full membership
at the edge, and scikit-fuzzy clips inputs to the universe, so they saturate beyond it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from firmware.config_schema import FuzzyConfig

if TYPE_CHECKING:
    from skfuzzy.control import ControlSystem

POSITION = "position"
ORIENTATION = "orientation"
LEFT = "left"
RIGHT = "right"
# Nodes of the input universes besides the peaks: only for plots of the terms, the
# memberships are exact with the peaks alone.
INPUT_UNIVERSE_POINTS = 101


def triangle_feet(peaks: Sequence[float]) -> list[tuple[float, float, float]]:
    """(left foot, peak, right foot) of each term; the outer terms are half triangles."""
    count = len(peaks)
    return [(float(peaks[max(index - 1, 0)]), float(peaks[index]),
             float(peaks[min(index + 1, count - 1)])) for index in range(count)]


def universe_with_peaks(low: float, high: float, points: int,
                        peaks: Sequence[float]) -> np.ndarray:
    """A uniform universe from low to high with every peak added as a node."""
    return np.union1d(np.linspace(low, high, points), np.asarray(peaks, dtype=np.float64))


def input_universe(peaks: Sequence[float]) -> np.ndarray:
    return universe_with_peaks(peaks[0], peaks[-1], INPUT_UNIVERSE_POINTS, peaks)


def output_universe(config: FuzzyConfig) -> np.ndarray:
    return universe_with_peaks(-1.0, 1.0, config.universe_points, config.output_peaks)


def build_control_system(config: FuzzyConfig) -> ControlSystem:
    """The Mamdani system: AND = min, max aggregation, centroid, min (clip) implication."""
    import skfuzzy
    from skfuzzy import control

    def add_terms(variable: Any, names: Sequence[str], peaks: Sequence[float]) -> None:
        for name, feet in zip(names, triangle_feet(peaks), strict=True):
            variable[name] = skfuzzy.trimf(variable.universe, list(feet))

    position = control.Antecedent(input_universe(config.position_peaks), POSITION)
    orientation = control.Antecedent(input_universe(config.orientation_peaks), ORIENTATION)
    add_terms(position, config.position_terms, config.position_peaks)
    add_terms(orientation, config.orientation_terms, config.orientation_peaks)
    outputs = []
    for label in (LEFT, RIGHT):
        wheel = control.Consequent(output_universe(config), label, defuzzify_method="centroid")
        add_terms(wheel, config.output_terms, config.output_peaks)
        outputs.append(wheel)
    left, right = outputs
    rules = []
    for row, orientation_term in zip(config.rules, config.orientation_terms, strict=True):
        for (left_term, right_term), position_term in zip(row, config.position_terms,
                                                          strict=True):
            rules.append(control.Rule(
                orientation[orientation_term] & position[position_term],
                (left[left_term], right[right_term]),
                label=f"{orientation_term}/{position_term}",
                and_func=np.fmin))
    return control.ControlSystem(rules)


def variables(system: ControlSystem) -> dict[str, Any]:
    """The system's antecedents and consequents by label."""
    found: dict[str, Any] = {item.label: item for item in system.antecedents}
    found.update({item.label: item for item in system.consequents})
    return found


def simulate_points(config: FuzzyConfig, points: np.ndarray) -> np.ndarray:
    """scikit-fuzzy's own outputs (left, right) point by point: the reference the compiled
    table is checked and benchmarked against (its array mode fails on unused terms)."""
    from skfuzzy import control

    simulation = control.ControlSystemSimulation(build_control_system(config))
    result = np.empty((len(points), 2))
    for index, (position, orientation) in enumerate(points):
        simulation.input["position"] = position
        simulation.input["orientation"] = orientation
        simulation.compute()
        result[index] = simulation.output["left"], simulation.output["right"]
    return result
