"""The perception board emulator: two LiDAR scans, line finding, PERCEPTION_* frames.

Each perception cycle scans the field from the robot's true pose, fits lines on the
returns (gaps and row ends appear as they would on a real field) and sends the nearest
positive- and negative-intercept lines as one cycle of three frames with the same Counter.
A cycle is not sent with probability ``sensor.dropout`` (a lost cycle on the bus).
"""

from __future__ import annotations

import can
import numpy as np
from cantools.database import Database

from drivers.peer_encoders import PerceptionPeer
from drivers.perception_board import LineModel
from tools.bench.field import Field
from tools.bench.lidar import LidarRig
from tools.bench.line_finder import LineFinder, LineSegment
from tools.bench.robot_model import RobotModel
from tools.bench.scenario_schema import STREAM_DROPOUT, ScenarioConfig

SENSOR_OK = 0


def _fill(model: LineModel, segment: LineSegment | None) -> LineModel | None:
    if segment is None:
        return None
    model.valid = True
    model.first_x = segment.first_x
    model.first_y = segment.first_y
    model.last_x = segment.last_x
    model.last_y = segment.last_y
    model.slope = segment.slope
    model.intercept = segment.intercept
    return model


class PerceptionEmulator:
    def __init__(self, database: Database, scenario: ScenarioConfig, field: Field,
                 robot: RobotModel, seed: int) -> None:
        self.field = field
        self.robot = robot
        self.sensor = scenario.sensor
        self.lidar = LidarRig(scenario.sensor, scenario.vehicle, seed)
        self.finder = LineFinder(scenario.sensor, seed, scenario.vehicle)
        self.encoder = PerceptionPeer(database)
        self._dropout = np.random.default_rng([seed, STREAM_DROPOUT])
        self._left = LineModel()
        self._right = LineModel()
        self.cycles = 0
        self.dropped = 0
        self.last_points = np.empty((0, 2))

    def cycle_messages(self, now: float) -> tuple[can.Message, ...]:
        """The frames of one perception cycle at ``now`` (empty when it drops out)."""
        self.cycles += 1
        state = self.robot.state
        points = self.lidar.scan(self.field, state.x, state.y, state.heading)
        self.last_points = points
        lost = self.sensor.dropout > 0.0 and self._dropout.random() < self.sensor.dropout
        if lost:
            self.dropped += 1
            return ()
        result = self.finder.find(points)
        left = _fill(self._left, result.left)
        right = _fill(self._right, result.right)
        return self.encoder.cycle_messages(left, right, SENSOR_OK, min(result.line_count, 255),
                                           self.sensor.latency_ms, now)
