"""Compile the scikit-fuzzy design into a lookup table over both inputs (vectorised).

``implication: min`` reproduces ``ControlSystemSimulation.compute()`` at every grid node
(to rounding): the rule activations use scikit-fuzzy's own membership functions and
``interp_membership``, AND = ``fmin``, aggregation = ``fmax``; the defuzzification repeats
scikit-fuzzy's upsampling (the universe plus the points where each term's membership
function crosses its cut) and its piecewise-linear centroid, for all grid nodes at once.
scikit-fuzzy's own array mode vectorises the rules but defuzzifies node by node in Python
(minutes for a 201 x 201 grid), hence this.

``implication: product`` (the original design) scales each output term by its activation
instead of clipping it, on the same universe and membership functions.

``load_or_compile_table`` is what a service calls: a cached table when the design did not
change (scikit-fuzzy is then never imported), else a compile and a cache write.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_cache import cache_path, design_key, read_cached_table, write_cached_table
from firmware.fuzzy_table import FuzzyTable

LOGGER = logging.getLogger(__name__)
# Grid nodes defuzzified per vectorised block: bounds the temporary arrays to a few MB.
BLOCK_NODES = 2048


def load_or_compile_table(config: FuzzyConfig) -> tuple[FuzzyTable, str]:
    """The table for ``config`` and where it came from: "cache" or "compiled"."""
    key = design_key(config)
    path = cache_path(config, key)
    cached = read_cached_table(path, key)
    if cached is not None:
        return cached, "cache"
    table = compile_table(config)
    write_cached_table(path, table)
    return table, "compiled"


def compile_table(config: FuzzyConfig) -> FuzzyTable:
    """Evaluate the design on a ``grid_points`` x ``grid_points`` grid (needs scikit-fuzzy)."""
    from firmware.fuzzy_design import build_control_system, variables

    found = variables(build_control_system(config))
    position_axis = np.linspace(config.position_peaks[0], config.position_peaks[-1],
                                config.grid_points)
    orientation_axis = np.linspace(config.orientation_peaks[0], config.orientation_peaks[-1],
                                   config.grid_points)
    positions, orientations = np.meshgrid(position_axis, orientation_axis)
    left, right = evaluate_design(config, found, positions.reshape(-1), orientations.reshape(-1))
    shape = positions.shape
    left, right = left.reshape(shape), right.reshape(shape)
    # Cell centres pick the diagonal each cell is split along: the activations min(mu_o, mu_p)
    # bend along the diagonals of every peak cell, and a split along the bend interpolates
    # it exactly where bilinear interpolation rounds it off (max error 0.013 vs 0.003).
    centre_positions, centre_orientations = np.meshgrid(
        0.5 * (position_axis[:-1] + position_axis[1:]),
        0.5 * (orientation_axis[:-1] + orientation_axis[1:]))
    centre_left, centre_right = evaluate_design(config, found, centre_positions.reshape(-1),
                                                centre_orientations.reshape(-1))
    centre_shape = centre_positions.shape
    main_diagonal = _main_diagonal_is_better(
        (left, right), (centre_left.reshape(centre_shape), centre_right.reshape(centre_shape)))
    return FuzzyTable(position_axis=position_axis, orientation_axis=orientation_axis,
                      left=left, right=right, main_diagonal=main_diagonal,
                      design_key=design_key(config))


def evaluate_design(config: FuzzyConfig, found: dict[str, Any], positions: np.ndarray,
                    orientations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) of the design at many points at once (flat arrays of equal size)."""
    import skfuzzy

    from firmware.fuzzy_design import LEFT, ORIENTATION, POSITION, RIGHT

    position, orientation = found[POSITION], found[ORIENTATION]
    position_memberships = {
        name: skfuzzy.interp_membership(position.universe, position[name].mf, positions)
        for name in config.position_terms}
    orientation_memberships = {
        name: skfuzzy.interp_membership(orientation.universe, orientation[name].mf,
                                        orientations)
        for name in config.orientation_terms}
    # Cut of every output term = max over the rules that conclude it of min(antecedents).
    cuts: dict[str, dict[str, np.ndarray]] = {LEFT: {}, RIGHT: {}}
    for row, orientation_term in zip(config.rules, config.orientation_terms, strict=True):
        for pair, position_term in zip(row, config.position_terms, strict=True):
            firing = np.fmin(orientation_memberships[orientation_term],
                             position_memberships[position_term])
            for side, term in zip((LEFT, RIGHT), pair, strict=True):
                previous = cuts[side].get(term)
                cuts[side][term] = firing if previous is None else np.fmax(firing, previous)
    outputs = []
    for side in (LEFT, RIGHT):
        wheel = found[side]
        names = [name for name in config.output_terms if name in cuts[side]]
        outputs.append(defuzzify(wheel.universe, [wheel[name].mf for name in names],
                                 [cuts[side][name] for name in names], config.implication))
    return outputs[0], outputs[1]


def _main_diagonal_is_better(corners: tuple[np.ndarray, np.ndarray],
                             centres: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Per cell: True when splitting along (i, j)-(i+1, j+1) matches the centre better."""
    main_error = np.zeros(centres[0].shape)
    anti_error = np.zeros(centres[0].shape)
    for values, centre in zip(corners, centres, strict=True):
        main = 0.5 * (values[:-1, :-1] + values[1:, 1:])
        anti = 0.5 * (values[:-1, 1:] + values[1:, :-1])
        main_error = np.maximum(main_error, np.abs(main - centre))
        anti_error = np.maximum(anti_error, np.abs(anti - centre))
    return np.asarray(main_error <= anti_error)


def defuzzify(universe: np.ndarray, term_functions: Sequence[np.ndarray],
              term_cuts: Sequence[np.ndarray], implication: str) -> np.ndarray:
    """Centroid of the aggregated output for every node (cuts have shape (nodes,))."""
    count = term_cuts[0].size
    result = np.empty(count)
    for start in range(0, count, BLOCK_NODES):
        block = slice(start, min(start + BLOCK_NODES, count))
        cuts = [cut[block] for cut in term_cuts]
        if implication == "product":
            result[block] = _scaled_centroid(universe, term_functions, cuts)
        else:
            result[block] = _clipped_centroid(universe, term_functions, cuts)
    return result


def _scaled_centroid(universe: np.ndarray, term_functions: Sequence[np.ndarray],
                     cuts: Sequence[np.ndarray]) -> np.ndarray:
    aggregated = np.zeros((cuts[0].size, universe.size))
    for function, cut in zip(term_functions, cuts, strict=True):
        np.maximum(aggregated, cut[:, None] * function[None, :], out=aggregated)
    nodes = np.broadcast_to(universe, aggregated.shape)
    return _piecewise_linear_centroid(nodes, aggregated)


def _clipped_centroid(universe: np.ndarray, term_functions: Sequence[np.ndarray],
                      cuts: Sequence[np.ndarray]) -> np.ndarray:
    # scikit-fuzzy's find_memberships for many nodes: add the cut crossings to the universe.
    crossings = [_cut_crossings(universe, function, cut)
                 for function, cut in zip(term_functions, cuts, strict=True)]
    nodes = np.concatenate(
        [np.broadcast_to(universe, (cuts[0].size, universe.size)), *crossings], axis=1)
    nodes.sort(axis=1)
    aggregated = np.zeros(nodes.shape)
    for function, cut in zip(term_functions, cuts, strict=True):
        upsampled = np.interp(nodes, universe, function, left=0.0, right=0.0)
        np.maximum(aggregated, np.minimum(cut[:, None], upsampled), out=aggregated)
    return _piecewise_linear_centroid(nodes, aggregated)


def _cut_crossings(universe: np.ndarray, function: np.ndarray, cut: np.ndarray) -> np.ndarray:
    """Per node, the (at most two) points where a unimodal term function meets its cut.

    Same segments and formula as ``skfuzzy.fuzzymath.fuzzy_ops._interp_universe_fast``
    (bit-identical points); a missing crossing is returned as ``universe[0]``, which adds
    only a zero-width segment.
    """
    peak = int(np.argmax(function))
    rising = function[: peak + 1]
    falling_reversed = function[peak:][::-1]
    zero = cut == 0.0
    # scikit-fuzzy compares with > for a zero cut and with >= otherwise.
    first_at_or_above = np.where(zero, np.searchsorted(rising, cut, side="right"),
                                 np.searchsorted(rising, cut, side="left"))
    count_falling = falling_reversed.size - np.where(
        zero, np.searchsorted(falling_reversed, cut, side="right"),
        np.searchsorted(falling_reversed, cut, side="left"))
    valid = cut <= function[peak]
    rising_segment = first_at_or_above - 1
    falling_segment = peak + count_falling - 1
    has_rising = valid & (rising_segment >= 0)
    has_falling = valid & (falling_segment + 1 < universe.size) & (count_falling >= 1)
    points = np.full((cut.size, 2), universe[0])
    for column, segment, present in ((0, rising_segment, has_rising),
                                     (1, falling_segment, has_falling)):
        index = segment[present]
        points[present, column] = (
            universe[index] + (cut[present] - function[index])
            * (universe[index + 1] - universe[index])
            / (function[index + 1] - function[index]))
    return points


def _piecewise_linear_centroid(nodes: Any, values: np.ndarray) -> np.ndarray:
    """Centroid of the piecewise-linear interpolant through (nodes, values), row by row."""
    width = np.diff(nodes, axis=1)
    low, high = values[:, :-1], values[:, 1:]
    area = 0.5 * width * (low + high)
    moment = nodes[:, :-1] * area + width * width * (low / 6.0 + high / 3.0)
    total = area.sum(axis=1)
    return np.asarray(moment.sum(axis=1) / np.fmax(total, np.finfo(float).eps))
