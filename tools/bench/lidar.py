"""Simulated 2D LiDARs: beams cast against the stem circles, nearest hit per beam.

Instead of testing every beam against every stem, each stem in range is mapped to the
few beams its angular width covers (asin(r/d) either side of its bearing); the exact
ray-circle distance is computed for those (stem, beam) pairs only and the nearest per beam
wins, which is how a nearer stem occludes a farther one. Returns are points in the robot
frame (SPEC §1: origin at the body centre, x forward, y left).
"""

from __future__ import annotations

import math

import numpy as np

from firmware.config_schema import VehicleConfig
from tools.bench.field import Field
from tools.bench.scenario_schema import STREAM_LIDAR_FRONT, SensorConfig

FACINGS = ("front", "rear")


class LidarRig:
    """The robot's LiDARs at the body ends: "front" looks along +x, "rear" along −x.

    All sensors are cast in one vectorised pass (the cost is mostly per numpy call, not
    per element). Beam k of sensor s has the global index s·beam_count + k.
    """

    def __init__(self, sensor: SensorConfig, vehicle: VehicleConfig, seed: int,
                 facings: tuple[str, ...] = FACINGS) -> None:
        for facing in facings:
            if facing not in FACINGS:
                raise ValueError(f"facing must be one of {FACINGS}, got {facing!r}")
        if not facings:
            raise ValueError("a LiDAR rig needs at least one sensor")
        self.sensor = sensor
        self.facings = facings
        mount = 0.5 * vehicle.body_length + sensor.mount_offset
        self.mount_x = np.array([mount if facing == "front" else -mount for facing in facings])
        self._reach = sensor.range + float(np.abs(self.mount_x).max())
        self._rng = np.random.default_rng([seed, STREAM_LIDAR_FRONT])
        resolution = sensor.angular_resolution
        if sensor.fov >= math.tau - 1e-9:
            beam_count = round(math.tau / resolution)  # full circle: no duplicate beam at ±π
        else:
            beam_count = math.floor(sensor.fov / resolution + 1e-9) + 1
        self.beam_count = beam_count
        self._first_angle = -0.5 * sensor.fov
        self.beam_angles = self._first_angle + resolution * np.arange(beam_count)
        yaw = np.array([0.0 if facing == "front" else math.pi for facing in facings])
        directions = self.beam_angles[None, :] + yaw[:, None]
        self._beam_cos = np.cos(directions).ravel()  # beam directions in the robot frame
        self._beam_sin = np.sin(directions).ravel()
        self._beam_origin = np.repeat(self.mount_x, beam_count)
        self._all_angles = np.tile(self.beam_angles, len(facings))
        self._front = np.array([facing == "front" for facing in facings])
        # Per-call constants of _cast, made once: (sensors, 1) columns.
        self._sign = np.where(self._front, 1.0, -1.0)[:, None]
        self._mount_distance = np.abs(self.mount_x)[:, None]
        self._beam_base = (np.arange(len(facings)) * beam_count).astype(np.float64)
        # Noiseless range per beam of the last scan, (sensors, beams); inf = no hit.
        self.ranges = np.full((len(facings), beam_count), np.inf)
        self._flat_ranges = self.ranges.reshape(-1)

    def scan(self, field: Field, x: float, y: float, heading: float) -> np.ndarray:
        """One scan of every sensor from the robot pose (field frame).

        Returns the hit points in the robot frame, (K, 2), sensor by sensor in beam order.
        """
        sensor = self.sensor
        ranges = self._flat_ranges
        ranges.fill(np.inf)
        radius = field.stem_radius
        window = field.window(x - self._reach - radius, x + self._reach + radius)
        if window.stop > window.start:
            self._cast(field.stem_x[window] - x, field.stem_y[window] - y, heading, radius)
        hit = np.flatnonzero((ranges >= sensor.min_range) & (ranges <= sensor.range))
        measured = ranges[hit]
        if sensor.noise > 0.0:
            measured = measured + self._rng.standard_normal(hit.size) * sensor.noise
        points = np.empty((hit.size, 2))
        points[:, 0] = self._beam_origin[hit] + measured * self._beam_cos[hit]
        points[:, 1] = measured * self._beam_sin[hit]
        return points

    def _cast(self, dx: np.ndarray, dy: np.ndarray, heading: float, radius: float) -> None:
        """Nearest ray-circle hit per beam for stems at (dx, dy) from the body centre."""
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        forward = cos_h * dx + sin_h * dy  # stem centres in the robot frame
        left = cos_h * dy - sin_h * dx
        # Stem centres in every sensor's frame, (sensors, stems); a rear sensor is turned by π.
        sign = self._sign
        along = sign * forward[None, :] - self._mount_distance
        across = sign * left[None, :]
        distance = np.hypot(along, across)
        bearing = np.arctan2(across, along)
        half_width = np.arcsin(radius / np.maximum(distance, radius))
        resolution = self.sensor.angular_resolution
        low = np.ceil((bearing - half_width - self._first_angle) / resolution)
        high = np.floor((bearing + half_width - self._first_angle) / resolution)
        np.maximum(low, 0, out=low)
        np.minimum(high, self.beam_count - 1, out=high)
        counts = (high - low + 1).astype(np.intp)
        # No hit: out of range, or the sensor inside the stem.
        counts[(distance > self.sensor.range + radius) | (distance <= radius)] = 0
        counts = counts.ravel()
        np.maximum(counts, 0, out=counts)
        total = int(counts.sum())
        if total == 0:
            return
        owner = np.repeat(np.arange(counts.size), counts)
        starts = np.cumsum(counts) - counts
        first_beam = (low + self._beam_base[:, None]).ravel()
        beams = first_beam.astype(np.intp)[owner] + (np.arange(total) - starts[owner])
        offset = self._all_angles[beams] - bearing.ravel()[owner]
        stem_distance = distance.ravel()[owner]
        perpendicular = stem_distance * np.sin(offset)
        discriminant = radius * radius - perpendicular * perpendicular
        np.maximum(discriminant, 0.0, out=discriminant)  # grazing beams at the rounding edge
        entry = stem_distance * np.cos(offset) - np.sqrt(discriminant)
        np.minimum.at(self._flat_ranges, beams, entry)
