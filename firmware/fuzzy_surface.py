"""Draw both output surfaces of the compiled fuzzy controller (matplotlib, extra ``[plot]``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from firmware.config_schema import FuzzyConfig


def plot_fuzzy_surface(config: FuzzyConfig, out_path: str | Path) -> Path:
    """Write a PNG with the left- and right-wheel surfaces over position and orientation."""
    import matplotlib

    matplotlib.use("Agg")  # headless: no display on the robot or in CI
    from matplotlib import pyplot

    from firmware.fuzzy_compiler import load_or_compile_table

    table, _ = load_or_compile_table(config)
    positions, orientations = np.meshgrid(table.position_axis,
                                          np.degrees(table.orientation_axis))
    figure = pyplot.figure(figsize=(12, 5.5))
    try:
        for index, (name, values) in enumerate((("left wheel", table.left),
                                                ("right wheel", table.right))):
            axes = figure.add_subplot(1, 2, index + 1, projection="3d")
            axes.plot_surface(positions, orientations, values, cmap="viridis",
                              vmin=-1.0, vmax=1.0, linewidth=0, antialiased=True)
            axes.set_xlabel("position (−1 left line, +1 right line)")
            axes.set_ylabel("orientation (deg)")
            axes.set_zlabel("command fraction")
            axes.set_zlim(-1.0, 1.0)
            axes.set_title(name)
        degrees = math.degrees(table.orientation_axis[-1])
        figure.suptitle(f"fuzzy steering, implication {config.implication}, "
                        f"{table.orientation_axis.size} x {table.position_axis.size} grid, "
                        f"orientation ±{degrees:.0f}°")
        path = Path(out_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=100)
    finally:
        pyplot.close(figure)
    return path
