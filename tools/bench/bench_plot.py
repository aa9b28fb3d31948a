"""The bench plot: field, plants, trajectory coloured by state, and a state timeline."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from firmware.nav_state import NavState
from tools.bench.bench_runner import BenchResult

STATE_COLOURS = {
    NavState.INITIAL: "#7f7f7f",
    NavState.FORWARD: "#d62728",
    NavState.BACKWARD: "#ff7f0e",
    NavState.LINEAR_STOP: "#8c564b",
    NavState.ANGULAR_STOP: "#e377c2",
    NavState.LEFT_TURN_BEGIN: "#1f77b4",
    NavState.LEFT_TURN_MID: "#9467bd",
    NavState.LEFT_TURN_MERGE: "#17becf",
    NavState.RIGHT_TURN_BEGIN: "#2ca02c",
    NavState.RIGHT_TURN_MID: "#bcbd22",
    NavState.RIGHT_TURN_MERGE: "#393b79",
    NavState.END: "#000000",
}


def plot_bench(result: BenchResult, path: str | Path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    trajectory = result.trajectory
    x = np.asarray(trajectory.x)
    y = np.asarray(trajectory.y)
    states = np.asarray(trajectory.state, dtype=int)
    times = np.asarray(trajectory.time)
    figure, (field_axes, timeline) = plt.subplots(
        2, 1, figsize=(11, 9), gridspec_kw={"height_ratios": [4, 1]})
    field = result.field
    field_axes.scatter(field.stem_x, field.stem_y, s=4, c="#2e7d32", label="plants")
    if x.size > 1:
        points = np.column_stack([x, y]).reshape(-1, 1, 2)
        segments = np.concatenate([points[:-1], points[1:]], axis=1)
        colours = [STATE_COLOURS.get(NavState(state), "#000000") for state in states[:-1]]
        field_axes.add_collection(LineCollection(
            segments, colors=colours, linewidths=2.0))  # type: ignore[arg-type]
    field_axes.plot(x[:1], y[:1], "k^", label="start")
    field_axes.set_aspect("equal")
    field_axes.set_xlabel("x (m)")
    field_axes.set_ylabel("y (m)")
    metrics = result.metrics
    field_axes.set_title(title or (
        f"corridors {metrics.corridors_completed}/{metrics.corridors_expected}, "
        f"contacts {metrics.plant_contacts}, cross-track RMS {metrics.cross_track_rms_m * 100:.1f} cm"))
    seen = sorted(set(states.tolist()))
    handles = [plt.Line2D([0], [0], color=STATE_COLOURS[NavState(state)], lw=3,
                          label=NavState(state).name) for state in seen]
    field_axes.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    timeline.step(times, states, where="post", color="#333333")
    timeline.set_yticks([int(state) for state in NavState])
    timeline.set_yticklabels([state.name for state in NavState], fontsize=6)
    timeline.set_xlabel("simulated time (s)")
    timeline.grid(True, alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
