"""The CAN interface contract of SPEC §2 as plain Python data.

This table is written from the specification, not from the DBC, so that
``tests/test_dbc_contract.py`` can compare the two and fail on any difference.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(slots=True, frozen=True)
class SignalContract:
    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float
    unit: str
    choices: dict[int, str] = field(default_factory=dict)


@dataclass(slots=True, frozen=True)
class MessageContract:
    frame_id: int
    name: str
    sender: str
    receivers: tuple[str, ...]
    data_id: int
    signals: tuple[SignalContract, ...]


NODES: tuple[str, ...] = ("OPERATOR", "PERCEPTION", "CONTROLLER", "MOTOR_DRIVER")


def _crc() -> SignalContract:
    return SignalContract("Crc", 0, 8, False, 1, 0, 0, 255, "")


def _counter() -> SignalContract:
    return SignalContract("Counter", 8, 4, False, 1, 0, 0, 15, "")


def _flag(name: str, start: int, false_name: str, true_name: str) -> SignalContract:
    return SignalContract(name, start, 1, False, 1, 0, 0, 1, "", {0: false_name, 1: true_name})


def _line_coordinate(name: str, start: int) -> SignalContract:
    return SignalContract(name, start, 13, True, 0.005, 0, -20.48, 20.475, "m")


def _speed(name: str, start: int) -> SignalContract:
    return SignalContract(name, start, 16, True, 0.001, 0, -32.768, 32.767, "m/s")


COMMAND_CHOICES = {0: "NONE", 1: "START", 2: "PAUSE", 3: "RESUME", 4: "STOP", 5: "ESTOP",
                   6: "RESET"}
SENSOR_STATE_CHOICES = {0: "OK", 1: "DEGRADED", 2: "FAULT", 3: "NOT_READY"}
NAV_STATE_CHOICES = {0: "INITIAL", 1: "FORWARD", 2: "BACKWARD", 3: "LINEAR_STOP",
                     4: "ANGULAR_STOP", 5: "LEFT_TURN_BEGIN", 6: "LEFT_TURN_MID",
                     7: "LEFT_TURN_MERGE", 8: "RIGHT_TURN_BEGIN", 9: "RIGHT_TURN_MID",
                     10: "RIGHT_TURN_MERGE", 11: "END"}
SUPERVISOR_CHOICES = {0: "DISARMED", 1: "RUNNING", 2: "PAUSED", 3: "FAULT", 4: "ESTOP"}
SENSE_CHOICES = {0: "FORWARD", 1: "BACKWARD"}
# Bit fields: the VAL_ table names each single bit so a monitor shows one-fault values.
FAULT_CODE_CHOICES = {0: "NONE", 1: "OVERCURRENT", 2: "OVERTEMPERATURE", 4: "UNDERVOLTAGE",
                      8: "COMMAND_TIMEOUT", 16: "ENCODER", 32: "OTHER"}
CONTROLLER_FAULT_CHOICES = {0: "NONE", 1: "PERCEPTION_TIMEOUT", 2: "PERCEPTION_FAULT",
                            4: "MOTOR_TIMEOUT", 8: "MOTOR_FAULT", 16: "STOP_TIMEOUT",
                            32: "LOOP_OVERRUN", 64: "BUS_ERROR", 128: "BAD_FRAMES",
                            256: "OPERATOR_TIMEOUT",
                            # rowpilot's use of a spare bit of the 12-bit field (SPEC lists 1..256)
                            512: "NAVIGATION_GIVE_UP"}


MESSAGES: tuple[MessageContract, ...] = (
    MessageContract(0x010, "OPERATOR_COMMAND", "OPERATOR", ("CONTROLLER",), 0x10, (
        _crc(), _counter(),
        SignalContract("Command", 12, 4, False, 1, 0, 0, 6, "", COMMAND_CHOICES),
        SignalContract("RowCount", 16, 8, False, 1, 0, 0, 255, ""),
    )),
    MessageContract(0x100, "PERCEPTION_STATUS", "PERCEPTION", ("CONTROLLER",), 0x20, (
        _crc(), _counter(),
        _flag("LeftValid", 12, "NOT_VALID", "VALID"),
        _flag("RightValid", 13, "NOT_VALID", "VALID"),
        SignalContract("SensorState", 14, 2, False, 1, 0, 0, 3, "", SENSOR_STATE_CHOICES),
        SignalContract("LineCount", 16, 8, False, 1, 0, 0, 255, ""),
        SignalContract("LatencyMs", 24, 16, False, 1, 0, 0, 65535, "ms"),
    )),
    MessageContract(0x101, "PERCEPTION_LEFT_LINE", "PERCEPTION", ("CONTROLLER",), 0x21, (
        _crc(), _counter(),
        _line_coordinate("FirstX", 12), _line_coordinate("FirstY", 25),
        _line_coordinate("LastX", 38), _line_coordinate("LastY", 51),
    )),
    MessageContract(0x102, "PERCEPTION_RIGHT_LINE", "PERCEPTION", ("CONTROLLER",), 0x22, (
        _crc(), _counter(),
        _line_coordinate("FirstX", 12), _line_coordinate("FirstY", 25),
        _line_coordinate("LastX", 38), _line_coordinate("LastY", 51),
    )),
    MessageContract(0x200, "WHEEL_COMMAND", "CONTROLLER", ("MOTOR_DRIVER",), 0x30, (
        _crc(), _counter(),
        _flag("Enable", 12, "DISABLE", "ENABLE"),
        _speed("LeftSpeed", 16), _speed("RightSpeed", 32),
    )),
    MessageContract(0x210, "WHEEL_STATUS", "MOTOR_DRIVER", ("CONTROLLER",), 0x31, (
        _crc(), _counter(),
        _flag("Enabled", 12, "DISABLED", "ENABLED"),
        _flag("Fault", 13, "NO_FAULT", "FAULT"),
        SignalContract("FaultCode", 16, 8, False, 1, 0, 0, 63, "", FAULT_CODE_CHOICES),
        _speed("LeftSpeed", 24), _speed("RightSpeed", 40),
    )),
    MessageContract(0x300, "CONTROLLER_STATUS", "CONTROLLER",
                    ("OPERATOR", "PERCEPTION", "MOTOR_DRIVER"), 0x40, (
        _crc(), _counter(),
        SignalContract("NavState", 12, 4, False, 1, 0, 0, 11, "", NAV_STATE_CHOICES),
        SignalContract("Supervisor", 16, 3, False, 1, 0, 0, 4, "", SUPERVISOR_CHOICES),
        SignalContract("Sense", 19, 1, False, 1, 0, 0, 1, "", SENSE_CHOICES),
        SignalContract("Faults", 20, 12, False, 1, 0, 0, 1023, "", CONTROLLER_FAULT_CHOICES),
        SignalContract("RowIndex", 32, 8, False, 1, 0, 0, 255, ""),
        SignalContract("CycleLoad", 40, 8, False, 0.5, 0, 0, 127.5, "%"),
    )),
)

MESSAGES_BY_NAME: dict[str, MessageContract] = {message.name: message for message in MESSAGES}
