"""The simulated world of a bench run: field, robot and the peers that talk CAN for it.

Built the same way for the in-process bench (simulated time) and for the peers on the
loopback hub (real time); only the motor driver's command timeout differs.
"""

from __future__ import annotations

from typing import NamedTuple

from cantools.database import Database

from drivers.peer_encoders import ControllerStatusDecoder
from tools.bench.bench_metrics import MetricsRecorder
from tools.bench.field import Field
from tools.bench.motor_emulator import MotorEmulator
from tools.bench.operator_emulator import OperatorEmulator
from tools.bench.perception_emulator import PerceptionEmulator
from tools.bench.robot_model import RobotModel
from tools.bench.scenario_schema import ScenarioConfig, master_seed


class SimulatedWorld(NamedTuple):
    field: Field
    robot: RobotModel
    motor: MotorEmulator
    perception: PerceptionEmulator
    operator: OperatorEmulator
    status: ControllerStatusDecoder
    metrics: MetricsRecorder


def corridors_expected(scenario: ScenarioConfig) -> int:
    if scenario.operator.row_count:
        return scenario.operator.row_count
    if scenario.navigation.corridors:
        return scenario.navigation.corridors
    return scenario.field.rows - 1


def build_world(scenario: ScenarioConfig, database: Database, command_timeout_s: float
                ) -> SimulatedWorld:
    seed = master_seed(scenario)
    field = Field.generate(scenario.field)
    robot = RobotModel(scenario.vehicle, scenario.plant, seed)
    expected = corridors_expected(scenario)
    # The operator asks for the expected corridors unless the configuration sets them.
    row_count = scenario.operator.row_count or (0 if scenario.navigation.corridors else expected)
    return SimulatedWorld(
        field=field,
        robot=robot,
        motor=MotorEmulator(database, robot, command_timeout_s),
        perception=PerceptionEmulator(database, scenario, field, robot, seed),
        operator=OperatorEmulator(database, scenario.operator, row_count),
        status=ControllerStatusDecoder(database),
        metrics=MetricsRecorder(scenario, field, expected),
    )
