"""The bench's pure simulation models: scenario schema, field, robot, LiDAR, line finder."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from firmware.config_loader import build_config, render_defaults
from firmware.config_schema import RuntimeConfig, VehicleConfig
from firmware.errors import ConfigError
from tools.bench.field import Field
from tools.bench.lidar import LidarRig
from tools.bench.line_finder import LineFinder
from tools.bench.robot_model import RobotModel
from tools.bench.scenario_schema import (
    SCENARIO_SECTION_DOCS,
    FieldConfig,
    PlantConfig,
    ScenarioConfig,
    SensorConfig,
    master_seed,
    runtime_config,
    with_seed,
)

QUIET_SENSOR = SensorConfig(noise=0.0)
STILL_PLANT = PlantConfig(speed_noise=0.0, start_x=0.0, start_y=0.0)


# --- scenario schema -------------------------------------------------------------------

def test_scenario_has_every_runtime_section_and_the_world() -> None:
    names = [item.name for item in dataclasses.fields(ScenarioConfig)]
    runtime_names = [item.name for item in dataclasses.fields(RuntimeConfig)]
    assert names[:len(runtime_names)] == runtime_names
    assert names[len(runtime_names):] == ["field", "sensor", "plant", "operator", "bench"]


def test_scenario_mapping_is_validated_and_defaults_fill_the_rest() -> None:
    config = build_config(ScenarioConfig, {
        "vehicle": {"body_length": 0.6},
        "field": {"rows": 12, "spacing": 0.75, "gap_probability": 0.05},
        "sensor": {"fov": 3.0},
    }, "")
    assert config.vehicle.body_length == 0.6
    assert config.vehicle.body_width == VehicleConfig().body_width
    assert config.field.rows == 12 and config.field.length == 8.7
    assert config.sensor.fov == 3.0 and config.sensor.range == 4.0
    runtime = runtime_config(config)
    assert type(runtime) is RuntimeConfig and runtime.vehicle == config.vehicle


@pytest.mark.parametrize("mapping, fragment", [
    ({"field": {"rowz": 3}}, "field.rowz: unknown key"),
    ({"sensor": {"dropout": 1.5}}, "sensor.dropout: 1.5 (float) is out of range"),
    ({"plant": {"wheel_lag_s": "slow"}}, "plant.wheel_lag_s: expected a number"),
    ({"sensor": {"min_range": 5.0}}, "sensor.min_range: 5.0 must be below sensor.range"),
])
def test_bad_scenario_values_name_the_key(mapping: dict, fragment: str) -> None:
    with pytest.raises(ConfigError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        build_config(ScenarioConfig, mapping, "")


def test_scenario_defaults_render_and_read_back() -> None:
    import yaml
    text = render_defaults(ScenarioConfig, SCENARIO_SECTION_DOCS)
    for section in ("field:", "sensor:", "plant:", "operator:", "bench:", "vehicle:"):
        assert f"\n{section}\n" in text
    assert build_config(ScenarioConfig, yaml.safe_load(text), "") == ScenarioConfig()


def test_default_start_is_at_the_entry_of_corridor_zero() -> None:
    config = ScenarioConfig()
    assert config.plant.start_y == pytest.approx(0.5 * config.field.spacing)
    assert config.plant.start_x < 0.0 < config.plant.start_x + config.vehicle.body_length / 2
    assert config.plant.start_heading == 0.0


def test_seed_override() -> None:
    config = ScenarioConfig()
    assert master_seed(config) == config.field.seed
    seeded = with_seed(config, 7)
    assert master_seed(seeded) == 7 and seeded.field.seed == 7
    with pytest.raises(ConfigError):
        with_seed(config, -3)


# --- field ----------------------------------------------------------------------------

def test_seed_field_has_every_plant_of_every_row() -> None:
    field = Field.generate(FieldConfig())
    assert field.planted_per_row == 30  # 0, 0.3, ..., 8.7
    assert field.count == 4 * 30 and field.missing == 0
    assert np.all(np.diff(field.stem_x) >= 0.0)
    for row in range(4):
        stems = field.row_stems(row)
        assert stems.size == 30
        assert np.allclose(field.stem_y[stems], 3.0 * row)
        assert field.stem_x[stems].min() == 0.0
        assert field.stem_x[stems].max() == pytest.approx(8.7)


def test_gaps_remove_runs_of_at_most_max_gap_plants() -> None:
    config = FieldConfig(rows=6, length=30.0, gap_probability=0.08, max_gap_plants=4,
                         plant_jitter=0.02, seed=3)
    field = Field.generate(config)
    assert field.missing > 0
    assert field.count == 6 * field.planted_per_row - field.missing
    for row in range(6):
        stems = field.row_stems(row)
        slots = np.round(field.stem_x[stems] / config.plant_spacing).astype(int)
        assert np.all(np.diff(slots) >= 1)
        assert np.diff(slots).max() - 1 <= 4  # longest missing run
        assert np.abs(field.stem_y[stems] - row * config.spacing).max() < 0.15


def test_field_is_a_pure_function_of_its_seed() -> None:
    config = FieldConfig(gap_probability=0.1, plant_jitter=0.02, seed=11)
    first, second = Field.generate(config), Field.generate(config)
    assert np.array_equal(first.stem_x, second.stem_x)
    assert np.array_equal(first.stem_y, second.stem_y)
    other = Field.generate(dataclasses.replace(config, seed=12))
    assert other.count != first.count or not np.array_equal(other.stem_x, first.stem_x)


def test_near_matches_a_brute_force_search() -> None:
    field = Field.generate(FieldConfig(plant_jitter=0.05, seed=5))
    found = set(field.near(4.0, 2.0, 2.5).tolist())
    expected = {index for index in range(field.count)
                if math.hypot(field.stem_x[index] - 4.0, field.stem_y[index] - 2.0) <= 2.5}
    assert found == expected and found


# --- robot model ----------------------------------------------------------------------

def test_straight_line_reaches_the_commanded_speed() -> None:
    robot = RobotModel(VehicleConfig(), STILL_PLANT, seed=1)
    robot.command(0.5, 0.5)
    robot.advance(10.0)
    state = robot.state
    assert state.left_speed == pytest.approx(0.5, abs=1e-6)
    assert state.y == 0.0 and state.heading == 0.0
    # Lag and ramp cost a little distance: between 9.5·0.5 and 10·0.5 m.
    assert 4.75 < state.x < 5.0
    assert state.distance == pytest.approx(state.x)


def test_rotation_on_the_spot_keeps_the_centre() -> None:
    vehicle = VehicleConfig()
    robot = RobotModel(vehicle, STILL_PLANT, seed=1)
    robot.command(-0.25, 0.25)
    robot.advance(4.0)
    state = robot.state
    assert math.hypot(state.x, state.y) < 1e-9
    assert state.heading > 0.0  # anticlockwise
    settled = RobotModel(vehicle, STILL_PLANT, seed=1)
    settled.command(-0.25, 0.25)
    settled.advance(2.0)
    before = settled.state.heading
    settled.advance(3.0)
    assert settled.state.heading - before == pytest.approx(0.5 / vehicle.track_width, rel=1e-3)


def test_acceleration_limit_and_lag() -> None:
    ramp_only = PlantConfig(wheel_lag_s=0.0, max_acceleration=1.5, speed_noise=0.0)
    robot = RobotModel(VehicleConfig(), ramp_only, seed=1)
    robot.command(1.0, 1.0)
    robot.advance(0.2)
    assert robot.state.left_speed == pytest.approx(0.3, abs=1e-9)
    lag_only = PlantConfig(wheel_lag_s=0.1, max_acceleration=100.0, speed_noise=0.0)
    robot = RobotModel(VehicleConfig(), lag_only, seed=1)
    robot.command(1.0, 1.0)
    robot.advance(0.1)
    assert robot.state.left_speed == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)


def test_stepping_is_independent_of_how_time_is_handed_in() -> None:
    plant = PlantConfig(speed_noise=0.0)
    once, often = (RobotModel(VehicleConfig(), plant, seed=1) for _ in range(2))
    for robot in (once, often):
        robot.command(0.8, 0.3)
    once.advance(1.0)
    for step in range(1, 101):
        often.advance(step * 0.01)
    assert dataclasses.astuple(once.state) == dataclasses.astuple(often.state)


def test_measured_speeds_are_seeded_noise() -> None:
    plant = PlantConfig(speed_noise=0.01)
    first, second = (RobotModel(VehicleConfig(), plant, seed=4) for _ in range(2))
    readings = [first.measured_speeds() for _ in range(200)]
    assert readings == [second.measured_speeds() for _ in range(200)]
    assert 0.005 < float(np.std(np.array(readings))) < 0.02


def test_contacts_and_clearance_on_hand_made_stems() -> None:
    # Body 2 × 1 at the origin facing +x: corners at x = ±1, y = ±0.5.
    field = Field.from_stems(np.array([1.01, 1.05, 0.0, -3.0]),
                             np.array([0.0, 0.3, 0.6, 0.0]), stem_radius=0.02)
    robot = RobotModel(VehicleConfig(), STILL_PLANT, seed=1)
    touched = robot.contacts(field)
    assert {(float(field.stem_x[i]), float(field.stem_y[i])) for i in touched} == {(1.01, 0.0)}
    assert robot.clearance(field) == pytest.approx(-0.01)
    clear = Field.from_stems(np.array([1.05, 0.0]), np.array([0.3, 0.6]), stem_radius=0.02)
    assert robot.contacts(clear) == set()
    assert robot.clearance(clear) == pytest.approx(0.03)
    # Turned by 90° the body spans x = ±0.5, y = ±1: the stem at (0, 0.6) is inside now.
    turned = RobotModel(VehicleConfig(), dataclasses.replace(STILL_PLANT,
                                                            start_heading=math.pi / 2), seed=1)
    assert len(turned.contacts(clear)) == 1
    assert robot.clearance(Field.from_stems(np.array([20.0]), np.array([0.0]), 0.02)) == math.inf


# --- LiDAR ----------------------------------------------------------------------------

def single_stem_scan(x: float, y: float, sensor: SensorConfig = QUIET_SENSOR) -> np.ndarray:
    field = Field.from_stems(np.array([x]), np.array([y]), stem_radius=0.02)
    rig = LidarRig(sensor, VehicleConfig(), seed=1)
    return rig.scan(field, 0.0, 0.0, 0.0)


def test_front_lidar_hits_a_single_stem_at_its_distance() -> None:
    points = single_stem_scan(3.0, 0.0)  # front LiDAR at x = 1: stem surface 1.98 m away
    assert 1 <= len(points) <= 3
    central = points[np.argmin(np.abs(points[:, 1]))]
    assert central[0] == pytest.approx(2.98, abs=1e-6) and central[1] == pytest.approx(0.0)
    assert np.all(np.hypot(points[:, 0] - 3.0, points[:, 1]) == pytest.approx(0.02, abs=1e-6))


def test_rear_lidar_sees_behind_and_pose_is_applied() -> None:
    points = single_stem_scan(-3.0, 0.0)
    assert points[:, 0].max() == pytest.approx(-2.98, abs=1e-6)
    field = Field.from_stems(np.array([5.0]), np.array([5.0]), stem_radius=0.02)
    rig = LidarRig(QUIET_SENSOR, VehicleConfig(), seed=1)
    # Robot at (5, 2) facing +y: the stem is 3 m straight ahead in the robot frame.
    points = rig.scan(field, 5.0, 2.0, math.pi / 2)
    assert np.abs(points[:, 1]).min() < 0.02 and points[:, 0].min() == pytest.approx(2.98, abs=1e-3)


def test_range_limits() -> None:
    assert len(single_stem_scan(5.5, 0.0)) == 0  # 4.5 m from the sensor
    assert len(single_stem_scan(1.08, 0.0)) == 0  # 0.06 m: below min_range
    assert len(single_stem_scan(4.9, 0.0)) > 0  # 3.88 m


def test_nearer_stem_occludes_the_one_behind() -> None:
    field = Field.from_stems(np.array([3.0, 4.0]), np.array([0.0, 0.0]), stem_radius=0.02)
    rig = LidarRig(QUIET_SENSOR, VehicleConfig(), seed=1)
    points = rig.scan(field, 0.0, 0.0, 0.0)
    assert np.all(points[:, 0] < 3.0)
    alone = Field.from_stems(np.array([4.0]), np.array([0.0]), stem_radius=0.02)
    assert np.all(rig.scan(alone, 0.0, 0.0, 0.0)[:, 0] > 3.9)


def test_range_noise_is_seeded_gaussian() -> None:
    noisy = SensorConfig(noise=0.01)
    field = Field.generate(FieldConfig())
    first, second = LidarRig(noisy, VehicleConfig(), 3), LidarRig(noisy, VehicleConfig(), 3)
    scan = first.scan(field, 4.0, 1.5, 0.0)
    assert np.array_equal(scan, second.scan(field, 4.0, 1.5, 0.0))
    quiet = LidarRig(QUIET_SENSOR, VehicleConfig(), 3).scan(field, 4.0, 1.5, 0.0)
    assert scan.shape == quiet.shape
    error = np.hypot(*(scan - quiet).T)
    assert 0.004 < float(error.std()) < 0.02 or 0.005 < float(np.sqrt(np.mean(error**2))) < 0.02


# --- line finder ----------------------------------------------------------------------

def perception(x: float, y: float, heading: float, seed: int = 1,
               field_config: FieldConfig | None = None):
    field = Field.generate(field_config or FieldConfig())
    sensor = SensorConfig()
    points = LidarRig(sensor, VehicleConfig(), seed).scan(field, x, y, heading)
    return LineFinder(sensor, seed).find(points)


def test_centred_in_corridor_zero_sees_both_rows() -> None:
    result = perception(4.0, 1.5, 0.0)
    assert result.left is not None and result.right is not None
    assert result.left.intercept == pytest.approx(1.5, abs=0.05)
    assert result.right.intercept == pytest.approx(-1.5, abs=0.05)
    assert abs(result.left.slope) < 0.01 and abs(result.right.slope) < 0.01
    for line in (result.left, result.right):
        assert line.first_x < line.last_x
        assert line.first_x < -2.5 and line.last_x > 2.5  # rear and front returns in one line


def test_rotated_robot_sees_the_rows_turned_the_other_way() -> None:
    result = perception(4.0, 1.5, math.radians(30))
    assert result.left is not None and result.right is not None
    for line in (result.left, result.right):
        assert line.slope == pytest.approx(math.tan(math.radians(-30)), abs=0.02)
    # Perpendicular distance to each row stays 1.5 m: |b| = 1.5 / cos 30°.
    assert result.left.intercept == pytest.approx(1.5 / math.cos(math.radians(30)), abs=0.06)


def test_line_ends_where_the_row_ends() -> None:
    result = perception(7.5, 1.5, 0.0)  # rows end at x = 8.7: 1.2 m ahead
    assert result.left is not None and result.right is not None
    for line in (result.left, result.right):
        assert line.last_x == pytest.approx(1.2, abs=0.05)
    past = perception(10.3, 1.5, 0.0)  # body past the row ends: only the rear sees stems
    for line in (past.left, past.right):
        assert line is not None and line.last_x < -(1.0 + 0.5)


def test_near_vertical_rows_are_reported_faithfully() -> None:
    # In the headland facing +y the rows run across the robot frame's x axis.
    result = perception(10.0, 1.5, math.pi / 2)
    assert result.line_count >= 1
    for line in result.lines:
        assert abs(line.slope) > 20.0
        for value in (line.first_x, line.first_y, line.last_x, line.last_y):
            assert -20.48 <= value <= 20.475


def test_gap_in_a_row_keeps_both_lines() -> None:
    # Row 1 (the left one) loses plants between x = 3 and 6 (10 plants).
    field = Field.generate(FieldConfig())
    keep = ~((field.row_index == 1) & (field.stem_x > 2.9) & (field.stem_x < 6.1))
    holed = Field.from_stems(field.stem_x[keep], field.stem_y[keep], 0.02, field.row_index[keep])
    rig, finder = LidarRig(SensorConfig(), VehicleConfig(), 1), LineFinder(SensorConfig(), 1)
    # At x = 0.5 the plants beyond the gap are out of range: the left line ends at the gap.
    result = finder.find(rig.scan(holed, 0.5, 1.5, 0.0))
    assert result.left is not None and result.right is not None
    assert result.left.intercept == pytest.approx(1.5, abs=0.05)
    assert result.left.last_x == pytest.approx(2.7 - 0.5, abs=0.05)
    assert result.right.last_x > 4.0
    # At x = 2 the front LiDAR sees two stems beyond the gap: a run of the row, so one
    # line spans the gap (5.4 m here with the body's blind zone), as on a real field.
    result = finder.find(rig.scan(holed, 2.0, 1.5, 0.0))
    assert result.left is not None and result.left.last_x > 4.0
    # At x = 3.5 both sides of the gap hold rows of stems: one line spans it, as on a
    # real field.
    result = finder.find(rig.scan(holed, 3.5, 1.5, 0.0))
    assert result.left is not None
    assert result.left.first_x < -1.0 and result.left.last_x > 2.7
    assert result.left.intercept == pytest.approx(1.5, abs=0.05)


def _across_rows(line, heading: float) -> bool:
    """The line runs across the rows (field frame) rather than along them."""
    return abs(math.remainder(math.atan(line.slope) + heading, math.pi)) > math.radians(20)


def test_row_ends_form_no_line() -> None:
    # In the headland, turning into the next corridor: the first stems of the rows are
    # collinear, 3 m apart, and a plain RANSAC fits them as a "row" across the rows.
    sensor = SensorConfig()
    field = Field.generate(FieldConfig())
    without_gap_rule = LineFinder(dataclasses.replace(sensor, line_max_gap=100.0), 1)
    finder = LineFinder(sensor, 1)
    for x, y, heading in ((11.69, 3.25, math.radians(19)), (-3.0, 6.24, math.radians(-18))):
        points = LidarRig(sensor, VehicleConfig(), 1).scan(field, x, y, heading)
        assert any(_across_rows(line, heading) for line in without_gap_rule.find(points).lines)
        result = finder.find(points)
        assert not any(_across_rows(line, heading) for line in result.lines)


def test_maize_gaps_keep_the_row_line() -> None:
    # Maize-like: rows 0.75 m apart, plants every 0.15 m, a small robot; row 1 misses ten
    # plants (a 1.65 m gap). The line spans the gap from the rows of stems on both sides.
    vehicle = VehicleConfig(body_length=0.6, body_width=0.4, track_width=0.34)
    sensor = SensorConfig(range=2.0, line_max_gap=0.5)
    config = FieldConfig(rows=4, spacing=0.75, length=10.0, plant_spacing=0.15,
                         stem_radius=0.01)
    field = Field.generate(config)
    keep = ~((field.row_index == 1) & (field.stem_x > 4.0) & (field.stem_x < 5.6))
    holed = Field.from_stems(field.stem_x[keep], field.stem_y[keep], 0.01, field.row_index[keep])
    rig, finder = LidarRig(sensor, vehicle, 1), LineFinder(sensor, 1, vehicle)
    for x in (3.0, 4.0, 4.8, 5.6, 6.5):
        result = finder.find(rig.scan(holed, x, 0.375, 0.0))
        assert result.left is not None and result.right is not None
        assert result.left.intercept == pytest.approx(0.375, abs=0.03)
        assert result.right.intercept == pytest.approx(-0.375, abs=0.03)
        # Never a false end of row: each line reaches beyond the body at both ends.
        for line in (result.left, result.right):
            assert line.first_x < -0.6 and line.last_x > 0.6
    # The row ends 0.75 m apart are no row either.
    points = rig.scan(field, -0.8, 1.125, math.pi / 2)
    for line in finder.find(points).lines:
        assert abs(math.remainder(math.atan(line.slope) + math.pi / 2, math.pi)) < math.radians(5)


def test_perception_is_deterministic_for_a_seed() -> None:
    config = FieldConfig(plant_jitter=0.02, gap_probability=0.05, seed=9)
    assert perception(3.0, 1.4, 0.1, 5, config) == perception(3.0, 1.4, 0.1, 5, config)
    points = LidarRig(SensorConfig(), VehicleConfig(), 2).scan(Field.generate(config), 3, 1.5, 0)
    finder = LineFinder(SensorConfig(), 2)
    assert finder.find(points) == finder.find(points)  # no hidden state between cycles


def test_too_few_points_give_no_lines() -> None:
    result = LineFinder(SensorConfig(), 1).find(np.zeros((3, 2)))
    assert result.left is None and result.right is None and result.line_count == 0
