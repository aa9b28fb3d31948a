"""The motor driver emulator: obeys WHEEL_COMMAND, reports WHEEL_STATUS, times out on its own.

Like a real driver it validates every command frame (the same codec and checks as the
controller), runs the wheels only while Enable is set, and when commands stop coming for
``command_timeout_s`` it stops the wheels and reports Fault with FaultCode 8 (command
timeout). The fault clears when a command with Enable 0 arrives (the controller re-arms it).
"""

from __future__ import annotations

import can
from cantools.database import Database

from drivers.peer_encoders import WheelCommandDecoder, WheelStatusPeer
from tools.bench.robot_model import RobotModel

FAULT_COMMAND_TIMEOUT = 8


class MotorEmulator:
    def __init__(self, database: Database, robot: RobotModel, command_timeout_s: float = 0.1
                 ) -> None:
        self.robot = robot
        self.decoder = WheelCommandDecoder(database)
        self.encoder = WheelStatusPeer(database)
        self.command_timeout_s = command_timeout_s
        self.fault_code = 0
        self.enabled = False
        self._last_command_time = float("-inf")
        self._armed_once = False

    def handle(self, message: can.Message, now: float) -> None:
        if not self.decoder.handle(message):
            return
        record = self.decoder.record
        self._last_command_time = now
        self._armed_once = True
        if self.fault_code and not record.enable:
            self.fault_code = 0  # re-armed by the controller
        self.enabled = record.enable and not self.fault_code
        if self.enabled:
            self.robot.command(record.left_speed, record.right_speed)
        else:
            self.robot.command(0.0, 0.0)

    def status_message(self, now: float) -> can.Message:
        """WHEEL_STATUS at ``now``; checks the command timeout first."""
        if self._armed_once and now - self._last_command_time > self.command_timeout_s:
            if not self.fault_code:
                self.fault_code = FAULT_COMMAND_TIMEOUT
            self.enabled = False
            self.robot.command(0.0, 0.0)
        left, right = self.robot.measured_speeds()
        return self.encoder.message(left, right, self.enabled, self.fault_code != 0,
                                    self.fault_code, now)
