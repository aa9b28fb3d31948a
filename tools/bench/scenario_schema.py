"""The bench scenario schema: the runtime configuration plus the simulated world.

A scenario or field file is the runtime's own schema (every section of ``RuntimeConfig``,
same names and types) plus ``field``, ``sensor``, ``plant``, ``operator`` and ``bench``
(SPEC §2b), so ``firmware.config_loader.build_config(ScenarioConfig, mapping, "")``
validates it and ``render_defaults(ScenarioConfig, SCENARIO_SECTION_DOCS)`` prints it.

Row geometry: row i is the line y = i·spacing for x in [0, length]; corridor j lies between
rows j and j + 1. The default start pose is at the entry of corridor 0 (y = spacing / 2),
the body just entering the rows, facing +x.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from firmware.config_schema import SECTION_DOCS, RuntimeConfig, setting
from firmware.errors import ConfigError


@dataclass(slots=True, frozen=True)
class FieldConfig:
    rows: int = setting(4, "number of plant rows", low=1, high=200)
    spacing: float = setting(3.0, "distance between neighbouring rows, m", low=0.1, high=50.0)
    length: float = setting(8.7, "row length along x, m", low=0.1, high=1000.0)
    plant_spacing: float = setting(0.3, "distance between plants along a row, m",
                                   low=0.01, high=50.0)
    plant_jitter: float = setting(0.0, "standard deviation of the plant position (x and y), m",
                                  low=0.0, high=1.0)
    gap_probability: float = setting(0.0, "probability that a gap (missing plants) starts "
                                          "at a plant", low=0.0, high=1.0)
    max_gap_plants: int = setting(10, "longest gap, plants", low=1, high=10_000)
    end_posts: bool = setting(
        False, "the first and last plant of every row always stand (a vineyard's trellis "
               "anchor posts): gaps never shorten a row")
    stem_radius: float = setting(0.02, "plant stem radius, m", low=0.001, high=1.0)
    headland: float = setting(6.0, "free ground around the rows (plot and bounds), m",
                              low=0.0, high=1000.0)
    seed: int = setting(1, "seed of the plant layout (jitter, gaps)", low=0, high=2**31 - 1)


@dataclass(slots=True, frozen=True)
class SensorConfig:
    range: float = setting(4.0, "LiDAR maximum range, m", low=0.2, high=200.0)
    min_range: float = setting(0.1, "LiDAR minimum range; nearer returns are dropped, m",
                               low=0.0, high=10.0)
    fov: float = setting(math.pi, "field of view of each LiDAR, rad", low=0.1, high=2 * math.pi)
    noise: float = setting(0.01, "range noise standard deviation, m", low=0.0, high=1.0)
    rate_hz: float = setting(40.0, "perception cycle rate", low=1.0, high=200.0)
    dropout: float = setting(0.0, "probability that a perception cycle is not sent",
                             low=0.0, high=1.0)
    angular_resolution: float = setting(math.radians(0.5), "angle between beams, rad",
                                        low=math.radians(0.05), high=math.radians(10.0))
    latency_ms: int = setting(10, "scan-to-frame latency reported in PERCEPTION_STATUS, ms",
                              low=0, high=65535)
    mount_offset: float = setting(
        0.0, "LiDAR distance beyond the body ends along x, m (front LiDAR at "
             "+body_length/2 + offset looking +x, rear at −body_length/2 − offset looking −x)",
        low=-10.0, high=10.0)
    line_inlier_threshold: float = setting(
        0.06, "line finder: largest point-to-line distance of an inlier, m (cover range "
              "noise, stem radius and plant jitter)", low=0.001, high=1.0)
    line_min_inliers: int = setting(4, "line finder: fewest inliers of a reported line",
                                    low=2, high=10_000)
    line_min_length: float = setting(
        0.4, "line finder: shortest reported segment, m (one stem's arc is no row)",
        low=0.0, high=100.0)
    line_min_stems: int = setting(
        3, "line finder: fewest separate stems (inlier clusters 6 cm apart) of a line",
        low=1, high=1000)
    line_max_gap: float = setting(
        1.0, "line finder: inliers farther apart than this (over ground a LiDAR sees) split "
             "a line into runs and only row-like runs count; above the plant spacing, below "
             "the row spacing (the row ends are no row), m",
        low=0.01, high=100.0)
    line_lone_stem_gap: float = setting(
        0.0, "line finder: a lone stem at most this far from a row-like run (chained) counts "
             "towards making a row, as a row seen end-on with gaps and occlusions looks; "
             "0 = lone stems only extend a row the runs already make, m",
        low=0.0, high=100.0)
    line_max_count: int = setting(8, "line finder: most lines extracted per cycle",
                                  low=1, high=64)
    line_hypotheses: int = setting(192, "line finder: RANSAC hypotheses per cycle",
                                   low=8, high=10_000)


@dataclass(slots=True, frozen=True)
class PlantConfig:
    wheel_lag_s: float = setting(0.1, "first-order lag time constant of each wheel, s",
                                 low=0.0, high=10.0)
    max_acceleration: float = setting(1.5, "largest wheel acceleration, m/s²",
                                      low=0.01, high=100.0)
    speed_noise: float = setting(0.005, "measured wheel speed noise standard deviation, m/s",
                                 low=0.0, high=1.0)
    integration_step_s: float = setting(0.001, "fixed integration sub-step, s",
                                        low=0.0001, high=0.1)
    start_x: float = setting(-0.5, "start position x (field frame), m", low=-1000.0, high=1000.0)
    start_y: float = setting(1.5, "start position y (field frame), m", low=-1000.0, high=1000.0)
    start_heading: float = setting(0.0, "start heading, rad (0 = along the rows, +x)",
                                   low=-2 * math.pi, high=2 * math.pi)


@dataclass(slots=True, frozen=True)
class OperatorConfig:
    start_delay_s: float = setting(0.5, "simulated time before the operator sends START, s",
                                   low=0.0, high=600.0)
    keepalive_hz: float = setting(0.0, "OPERATOR_COMMAND keep-alive rate; 0 = off",
                                  low=0.0, high=100.0)
    row_count: int = setting(0, "RowCount sent with START; 0 = as configured", low=0, high=255)


@dataclass(slots=True, frozen=True)
class BenchConfig:
    max_sim_time_s: float = setting(600.0, "stop the run after this simulated time, s",
                                    low=1.0, high=86_400.0)
    seed: int = setting(-1, "master seed overriding the per-section seeds; −1 = keep them",
                        low=-1, high=2**31 - 1)


@dataclass(slots=True, frozen=True)
class ScenarioConfig(RuntimeConfig):
    """Every ``RuntimeConfig`` section (inherited, same names and types) plus the world."""

    # dataclasses.field spelled out: the section named ``field`` shadows the bare name.
    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    sensor: SensorConfig = dataclasses.field(default_factory=SensorConfig)
    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    operator: OperatorConfig = dataclasses.field(default_factory=OperatorConfig)
    bench: BenchConfig = dataclasses.field(default_factory=BenchConfig)

    def validate(self, prefix: str) -> None:
        # Zero-argument super() does not work in slots dataclasses; call the base explicitly.
        base_check = getattr(RuntimeConfig, "validate", None)
        if base_check is not None:
            base_check(self, prefix)
        where = f"{prefix}." if prefix else ""
        if self.sensor.min_range >= self.sensor.range:
            raise ConfigError(f"{where}sensor.min_range: {self.sensor.min_range} must be below "
                              f"sensor.range ({self.sensor.range})")
        if self.field.plant_spacing > self.field.length and self.field.length > 0:
            raise ConfigError(f"{where}field.plant_spacing: {self.field.plant_spacing} is longer "
                              f"than field.length ({self.field.length})")


SCENARIO_SECTION_DOCS: dict[str, str] = {
    **SECTION_DOCS,
    "field": "simulated field: plant rows along x, row i at y = i·spacing",
    "sensor": "simulated front and rear LiDARs and the perception board's line finder",
    "plant": "simulated wheel dynamics and start pose",
    "operator": "simulated operator",
    "bench": "bench run limits and seed",
}

# Independent random streams derived from one master seed (np.random.default_rng([seed, id])).
STREAM_LIDAR_FRONT = 1
STREAM_LIDAR_REAR = 2
STREAM_PLANT = 3
STREAM_DROPOUT = 4
STREAM_LINE_FINDER = 5


def master_seed(config: ScenarioConfig) -> int:
    """The seed every random stream of a run derives from."""
    return config.bench.seed if config.bench.seed >= 0 else config.field.seed


def with_seed(config: ScenarioConfig, seed: int) -> ScenarioConfig:
    """The scenario with ``--seed N`` applied: field layout and noise streams follow ``seed``."""
    if not 0 <= seed < 2**31:
        raise ConfigError(f"seed: {seed} is out of range (allowed 0 .. {2**31 - 1})")
    return dataclasses.replace(
        config,
        field=dataclasses.replace(config.field, seed=seed),
        bench=dataclasses.replace(config.bench, seed=seed),
    )


def runtime_config(config: ScenarioConfig) -> RuntimeConfig:
    """The runtime's view of a scenario: only the ``RuntimeConfig`` sections."""
    sections: dict[str, Any] = {
        item.name: getattr(config, item.name) for item in dataclasses.fields(RuntimeConfig)
    }
    return RuntimeConfig(**sections)
