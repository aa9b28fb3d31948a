"""The named fault scenarios of issue 8 and what each must show in the closed loop.

Every scenario is the ``seed`` scenario (the document's field, SPEC §5) with a start pose
inside corridor 0 so that a run needs only the time around its fault plus recovery:
``MID_ROW`` starts at x = 2.5 m and the fault comes 1.5 s into the forward pass; ``TURN``
starts at x = 6 m so that the first turn comes after about 6 s. The injections
(``tools.reliability.fault_injection``) start on a navigation state seen on the bus, so
they hit the same phase of the run whatever the seed.

``Expectation`` says which fault bits must rise, by when the wheels must be commanded to
(0, 0) (from which input the timeout counts) and how the run recovers (``Recovery``), as
``firmware/fault_monitor.py`` and the README's fault table document it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from firmware.fault_monitor import Fault
from firmware.nav_state import NavState
from firmware.supervisor import OperatorCommand
from tools.bench.bench_runner import BENCH_COMMAND_TIMEOUT_S, WHEEL_STATUS_RATE_HZ
from tools.bench.scenario_schema import ScenarioConfig, with_seed
from tools.bench.scenarios import load_scenario
from tools.reliability.fault_injection import (
    PERCEPTION_IDS,
    PERCEPTION_STATUS_ID,
    PORT_FILTER_NONE,
    PORT_FILTER_PORT,
    WHEEL_STATUS_ID,
    CrcCorruption,
    ErrorFrames,
    FrameFlood,
    Injection,
    LoopStall,
    LostPerceptionCycle,
    MotorFaultCode,
    OperatorCommandAt,
    PeerFrameDrop,
    PerceptionRewrite,
    SendFailures,
    Trigger,
)

MID_ROW_START_X = 2.5
TURN_START_X = 6.0
MID_ROW = Trigger(NavState.FORWARD, 1.5)
FLOOD_RATE_HZ = 40_000.0  # ten times a 500 kbit/s bus (≈ 4,000 classic frames/s)
# IDs the controller does not consume, around its own (its outputs 0x200/0x300 included)
FOREIGN_IDS = (0x011, 0x0FF, 0x103, 0x1FF, 0x200, 0x201, 0x211, 0x300, 0x301, 0x7FF)
OVERCURRENT = 1
DEFAULT_SEED = 1


class Recovery(Enum):
    CONTINUES = "continues"  # no fault, no stop: the run goes on
    REENTRY = "reentry"  # no fault; INITIAL, then the interrupted motion resumes
    SELF = "self"  # clears by itself once the input is healthy; INITIAL, then resumes
    LATCHED = "latched"  # stays until RESET; START then runs again
    PAUSED = "paused"  # PAUSED until RESUME (the fault bit clears with the input)


@dataclass(slots=True)
class Expectation:
    faults: Fault = Fault.NONE  # must be raised
    allowed: Fault = Fault.NONE  # may be raised as well (a second detector of the same fault)
    recovery: Recovery = Recovery.CONTINUES
    then_state: NavState | None = None  # the motion the run must reach after recovery
    then_corridor: int | None = None  # ... with the robot in this corridor
    resume_state: NavState | None = None  # first motion after recovery (None: then_state)
    # The latest time of the first (0, 0) command: from the injections and the config.
    stop_deadline: Callable[[list[Injection], ScenarioConfig], float] | None = None
    stop_rule: str = ""  # the rule in words, for the table
    text: str = ""  # what is expected, for the table


@dataclass(slots=True)
class FaultScenario:
    name: str
    fault: str  # what is injected, in words
    build: Callable[[int], list[Injection]]  # seed -> injections (fresh objects per run)
    expect: Expectation
    max_sim_time_s: float
    start_x: float = MID_ROW_START_X
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    port_filter: str = PORT_FILTER_NONE  # how the runtime's port keeps foreign IDs out
    driver_stop: bool = False  # the controller cannot command: the driver's timeout stops


def scenario_config(scenario: FaultScenario, seed: int) -> ScenarioConfig:
    """The ``seed`` scenario with this seed, start pose, run length and overrides."""
    config = with_seed(load_scenario("seed"), seed)
    sections: dict[str, Any] = {
        "plant": {"start_x": scenario.start_x},
        "bench": {"max_sim_time_s": scenario.max_sim_time_s},
    }
    for section, values in scenario.overrides.items():
        sections.setdefault(section, {}).update(values)
    changes = {name: dataclasses.replace(getattr(config, name), **values)
               for name, values in sections.items()}
    return dataclasses.replace(config, **changes)


def _period(config: ScenarioConfig) -> float:
    return 1.0 / config.loop.rate_hz


def after_reference(timeout: Callable[[ScenarioConfig], float]
                    ) -> Callable[[list[Injection], ScenarioConfig], float]:
    """Stop within one cycle of the timeout counted from the last good input, as the
    runtime counts it: from the control cycle that consumed it (frames are stamped with
    the time of the cycle that drains them)."""
    def deadline(injections: list[Injection], config: ScenarioConfig) -> float:
        period = _period(config)
        consumed = math.ceil(injections[0].reference / period - 1e-6) * period
        return consumed + timeout(config) + period
    return deadline


def after_onset(injections: list[Injection], config: ScenarioConfig) -> float:
    """Stop in the control cycle that consumes the first faulty frame (or event)."""
    return injections[0].onset + _period(config)


def after_error_limit(injections: list[Injection], config: ScenarioConfig) -> float:
    """Bus errors: more than ``bus_error_limit`` in a tumbling window; at worst the window
    turns just before the limit is reached, so 2·limit + 1 errors after the onset."""
    injection = injections[0]
    needed = 2 * config.timeouts.bus_error_limit + 1
    if isinstance(injection, ErrorFrames):
        index = min(needed, len(injection.times)) - 1
        return injection.times[index] + _period(config)
    return injection.onset + needed * _period(config) + _period(config)


def after_stall(injections: list[Injection], config: ScenarioConfig) -> float:
    stall = injections[0]
    assert isinstance(stall, LoopStall)
    return stall.wake + _period(config)


def _then_reset_and_start(fault: Injection, delay_s: float = 1.0) -> list[Injection]:
    """RESET ``delay_s`` after the cause ended, START half a second later."""
    reset = OperatorCommandAt(OperatorCommand.RESET, after=fault, delay_s=delay_s)
    start = OperatorCommandAt(OperatorCommand.START, after=fault, delay_s=delay_s + 0.5)
    return [fault, reset, start]


def _perception_timeout(config: ScenarioConfig) -> float:
    return config.timeouts.perception_s


def _motor_timeout(config: ScenarioConfig) -> float:
    return config.timeouts.motor_status_s


def _operator_timeout(config: ScenarioConfig) -> float:
    return config.timeouts.operator_keepalive_s


def _dropout(duration: float) -> Callable[[int], list[Injection]]:
    return lambda seed: [PeerFrameDrop(PERCEPTION_IDS, duration=duration, trigger=MID_ROW)]


PERCEPTION_STOP = Expectation(
    faults=Fault.PERCEPTION_TIMEOUT, recovery=Recovery.SELF, then_state=NavState.FORWARD,
    stop_deadline=after_reference(_perception_timeout),
    stop_rule="cycle that took the last cycle + timeouts.perception_s + 1 cycle",
    text="PERCEPTION_TIMEOUT, (0, 0); clears after recovery_cycles, INITIAL → FORWARD")


def _scenarios() -> list[FaultScenario]:
    keepalive = {"operator": {"keepalive_hz": 10.0},
                 "timeouts": {"operator_keepalive_s": 0.3}}
    document_nothing_found = {"navigation": {"nothing_found_cycles": 1}}
    return [
        FaultScenario(
            "perception-dropout-0.1s", "no perception frames for 0.1 s mid-row",
            _dropout(0.1), Expectation(text="below timeouts.perception_s: no fault, no stop"),
            max_sim_time_s=5.0),
        FaultScenario("perception-dropout-0.5s", "no perception frames for 0.5 s mid-row",
                      _dropout(0.5), PERCEPTION_STOP, max_sim_time_s=7.5),
        FaultScenario("perception-dropout-3s", "no perception frames for 3 s mid-row",
                      _dropout(3.0), PERCEPTION_STOP, max_sim_time_s=10.0),
        FaultScenario(
            "perception-dropout-0.5s-mid-turn", "no perception frames for 0.5 s in Turn Begin",
            lambda seed: [PeerFrameDrop(PERCEPTION_IDS, duration=0.5,
                                        trigger=Trigger(NavState.LEFT_TURN_BEGIN, 1.0))],
            dataclasses.replace(
                PERCEPTION_STOP, then_state=NavState.BACKWARD, then_corridor=1,
                resume_state=NavState.LEFT_TURN_BEGIN,
                text="PERCEPTION_TIMEOUT, (0, 0); clears, INITIAL resumes Turn Begin, which "
                     "completes into the next corridor"),
            max_sim_time_s=27.0, start_x=TURN_START_X),
        FaultScenario(
            "frozen-perception-counter", "perception Counter stuck for 1 s (valid CRC)",
            lambda seed: [PerceptionRewrite("frozen-counter", duration=1.0, trigger=MID_ROW)],
            dataclasses.replace(
                PERCEPTION_STOP, allowed=Fault.BAD_FRAMES,
                text="repeats rejected: PERCEPTION_TIMEOUT (BAD_FRAMES may come first), "
                     "(0, 0); clears, INITIAL → FORWARD"),
            max_sim_time_s=8.0),
        FaultScenario(
            "crc-corruption-1pct", "1 % of perception frames with a wrong CRC, whole run",
            lambda seed: [CrcCorruption(0.01, seed)],
            Expectation(then_state=NavState.BACKWARD, then_corridor=1,
                        text="each rejected and counted (BAD_CRC), below bad_frame_limit: "
                             "no fault, the turn completes"),
            max_sim_time_s=26.0, start_x=TURN_START_X),
        FaultScenario(
            "sensor-state-fault", "PERCEPTION_STATUS SensorState FAULT for 1 s",
            lambda seed: [PerceptionRewrite("sensor-fault", duration=1.0, trigger=MID_ROW)],
            Expectation(faults=Fault.PERCEPTION_FAULT, recovery=Recovery.SELF,
                        then_state=NavState.FORWARD, stop_deadline=after_onset,
                        stop_rule="first FAULT cycle + 1 cycle",
                        text="PERCEPTION_FAULT, (0, 0); clears after recovery_cycles, "
                             "INITIAL → FORWARD"),
            max_sim_time_s=7.5),
        FaultScenario(
            "motor-status-silence", "no WHEEL_STATUS for 0.5 s",
            lambda seed: [PeerFrameDrop((WHEEL_STATUS_ID,), duration=0.5, trigger=MID_ROW)],
            Expectation(faults=Fault.MOTOR_TIMEOUT, recovery=Recovery.SELF,
                        then_state=NavState.FORWARD,
                        stop_deadline=after_reference(_motor_timeout),
                        stop_rule="last status + timeouts.motor_status_s + 1 cycle",
                        text="MOTOR_TIMEOUT, (0, 0); clears when fresh, INITIAL → FORWARD"),
            max_sim_time_s=6.5),
        FaultScenario(
            "motor-fault-code", "WHEEL_STATUS Fault, FaultCode 1 (overcurrent) for 0.3 s",
            lambda seed: _then_reset_and_start(
                MotorFaultCode(OVERCURRENT, duration=0.3, trigger=MID_ROW)),
            Expectation(faults=Fault.MOTOR_FAULT, recovery=Recovery.LATCHED,
                        then_state=NavState.FORWARD, stop_deadline=after_onset,
                        stop_rule="first faulty status + 1 cycle",
                        text="MOTOR_FAULT latched, (0, 0) and Enable 0; RESET + START "
                             "→ FORWARD"),
            max_sim_time_s=8.0),
        FaultScenario(
            "wheel-command-send-failures-50ms",
            "bus send raises CanOperationError for WHEEL_COMMAND, 50 ms",
            lambda seed: [SendFailures(duration=0.05, trigger=MID_ROW)],
            Expectation(text="5 failures counted (≤ bus_error_limit), within the driver's "
                             "command timeout: no fault, no stop"),
            max_sim_time_s=5.0),
        FaultScenario(
            "wheel-command-send-failures-0.3s",
            "bus send raises CanOperationError for WHEEL_COMMAND, 0.3 s",
            lambda seed: _then_reset_and_start(SendFailures(duration=0.3, trigger=MID_ROW)),
            Expectation(faults=Fault.BUS_ERROR | Fault.MOTOR_FAULT, recovery=Recovery.LATCHED,
                        then_state=NavState.FORWARD, stop_deadline=after_error_limit,
                        stop_rule="BUS_ERROR by 2·bus_error_limit + 1 failures; the driver "
                                  "stops on its own command timeout",
                        text="BUS_ERROR; the driver's command timeout (FaultCode 8) stops the "
                             "wheels → MOTOR_FAULT latched; first delivered command (0, 0); "
                             "RESET + START → FORWARD"),
            max_sim_time_s=7.5, driver_stop=True),
        FaultScenario(
            "bus-off-error-frames", "bus-off error frames at 100/s for 0.5 s",
            lambda seed: [ErrorFrames(100.0, duration=0.5, trigger=MID_ROW)],
            Expectation(faults=Fault.BUS_ERROR, recovery=Recovery.SELF,
                        then_state=NavState.FORWARD, stop_deadline=after_error_limit,
                        stop_rule="2·bus_error_limit + 1 error frames + 1 cycle",
                        text="counted by the port (bus_off_events); BUS_ERROR, (0, 0); a quiet "
                             "window clears it, INITIAL → FORWARD"),
            max_sim_time_s=8.0),
        FaultScenario(
            "loop-stall-50ms", "control process blocked 50 ms after a cycle",
            lambda seed: [LoopStall(duration=0.05, trigger=MID_ROW)],
            Expectation(text="4 deadlines skipped (overruns), the next cycle at its deadline; "
                             "the driver holds the last command: no fault, no stop"),
            max_sim_time_s=5.0),
        FaultScenario(
            "loop-stall-500ms", "control process blocked 500 ms after a cycle",
            lambda seed: _then_reset_and_start(LoopStall(duration=0.5, trigger=MID_ROW)),
            Expectation(faults=Fault.MOTOR_FAULT | Fault.MOTOR_TIMEOUT
                        | Fault.PERCEPTION_TIMEOUT,
                        recovery=Recovery.LATCHED, then_state=NavState.FORWARD,
                        stop_deadline=after_stall, stop_rule="first cycle after the stall",
                        text="the driver's command timeout stops the wheels (FaultCode 8); "
                             "the first cycle after the stall sends (0, 0), Enable 0, its "
                             "queued inputs aged from before the stall (MOTOR_TIMEOUT, "
                             "PERCEPTION_TIMEOUT): MOTOR_FAULT latched; RESET + START → "
                             "FORWARD"),
            max_sim_time_s=8.5, driver_stop=True),
        FaultScenario(
            "estop-mid-turn", "OPERATOR_COMMAND ESTOP 1.5 s into Turn Mid; START 1 s later",
            lambda seed: _estop_mid_turn(),
            Expectation(recovery=Recovery.LATCHED, then_state=NavState.BACKWARD,
                        then_corridor=0, stop_deadline=after_onset,
                        stop_rule="the cycle that receives ESTOP",
                        text="(0, 0) and Enable 0 in the same cycle; ESTOP latched (START "
                             "refused); RESET + START is a fresh start (document rule: lines "
                             "behind → BACKWARD, into the corridor it came from)"),
            max_sim_time_s=20.0, start_x=TURN_START_X),
        FaultScenario(
            "operator-keepalive-loss", "operator keep-alives (10 Hz) lost for 1 s",
            lambda seed: _keepalive_loss(),
            Expectation(faults=Fault.OPERATOR_TIMEOUT, recovery=Recovery.PAUSED,
                        then_state=NavState.FORWARD,
                        stop_deadline=after_reference(_operator_timeout),
                        stop_rule="last keep-alive + timeouts.operator_keepalive_s + 1 cycle",
                        text="OPERATOR_TIMEOUT → PAUSED, (0, 0); clears with the next "
                             "keep-alive, PAUSED until RESUME, then INITIAL → FORWARD"),
            max_sim_time_s=8.0, overrides=keepalive),
        FaultScenario(
            "frame-flood-10x", "40,000 foreign frames/s for 1 s (10× a 500 kbit/s bus)",
            lambda seed: [FrameFlood(FLOOD_RATE_HZ, FOREIGN_IDS, duration=1.0,
                                     trigger=MID_ROW)],
            Expectation(text="filtered before the drain budget (as the service's port): every "
                             "cycle at its time, ≤ max_frames_per_cycle, no backlog, no fault"),
            max_sim_time_s=5.5, port_filter=PORT_FILTER_PORT),
        FaultScenario(
            "frame-flood-10x-own-id",
            "40,000 frames/s with a wrong CRC on PERCEPTION_STATUS's ID for 1 s",
            lambda seed: [FrameFlood(FLOOD_RATE_HZ, (PERCEPTION_STATUS_ID,), duration=1.0,
                                     trigger=MID_ROW)],
            Expectation(faults=Fault.BAD_FRAMES, allowed=Fault.PERCEPTION_TIMEOUT
                        | Fault.MOTOR_TIMEOUT, recovery=Recovery.SELF,
                        then_state=NavState.FORWARD, stop_deadline=after_onset,
                        stop_rule="first flood cycle + 1 cycle",
                        text="≤ max_frames_per_cycle per cycle, the rest queued (FIFO): "
                             "BAD_FRAMES, (0, 0) until the backlog is drained and a window "
                             "is quiet; INITIAL → FORWARD"),
            max_sim_time_s=14.0, port_filter=PORT_FILTER_PORT),
        FaultScenario(
            "lost-cycle-mid-row", "one perception cycle never arrives, mid-row",
            lambda seed: [LostPerceptionCycle(trigger=MID_ROW)],
            Expectation(text="feeds only the perception timeout: no fault, no stop"),
            max_sim_time_s=5.0),
        FaultScenario(
            "lost-cycle-mid-turn", "one perception cycle never arrives in Turn Begin",
            lambda seed: [LostPerceptionCycle(trigger=Trigger(NavState.LEFT_TURN_BEGIN, 1.0))],
            Expectation(then_state=NavState.BACKWARD, then_corridor=1,
                        text="no fault, no stop; the turn completes into the next corridor"),
            max_sim_time_s=26.0, start_x=TURN_START_X),
        FaultScenario(
            "empty-cycle-mid-row", "one cycle with no valid line, nothing_found_cycles 1 "
                                   "(the document's value), mid-row",
            lambda seed: [PerceptionRewrite("empty-cycle", cycles=1, trigger=MID_ROW)],
            Expectation(recovery=Recovery.REENTRY, then_state=NavState.FORWARD,
                        text="nothing_found → INITIAL (0, 0); re-entry resumes FORWARD, "
                             "never BACKWARD"),
            max_sim_time_s=6.0, overrides=document_nothing_found),
        FaultScenario(
            # nothing_found_cycles 1 cannot pass Turn Merge (its LiDAR looks along a row for
            # 10-13 cycles): the default 20, and 20 empty cycles in Turn Mid.
            "empty-cycles-mid-turn", "nothing_found_cycles (20) cycles with no valid line "
                                     "in Turn Mid",
            lambda seed: [PerceptionRewrite("empty-cycle", cycles=20,
                                            trigger=Trigger(NavState.LEFT_TURN_MID, 1.5))],
            Expectation(recovery=Recovery.REENTRY, then_state=NavState.BACKWARD,
                        then_corridor=1, resume_state=NavState.LEFT_TURN_MID,
                        text="INITIAL (0, 0); re-entry resumes Turn Mid, the turn completes "
                             "into the next corridor (not the old one)"),
            max_sim_time_s=28.0, start_x=TURN_START_X),
    ]


def _estop_mid_turn() -> list[Injection]:
    estop = OperatorCommandAt(OperatorCommand.ESTOP, trigger=Trigger(NavState.LEFT_TURN_MID, 1.5))
    refused = OperatorCommandAt(OperatorCommand.START, after=estop, delay_s=1.0)
    reset = OperatorCommandAt(OperatorCommand.RESET, after=estop, delay_s=2.0)
    start = OperatorCommandAt(OperatorCommand.START, after=estop, delay_s=2.5)
    return [estop, refused, reset, start]


def _keepalive_loss() -> list[Injection]:
    loss = PeerFrameDrop((0x010,), duration=1.0, trigger=MID_ROW, only_keepalive=True)
    resume = OperatorCommandAt(OperatorCommand.RESUME, after=loss, delay_s=1.0)
    return [loss, resume]


SCENARIOS: tuple[FaultScenario, ...] = tuple(_scenarios())
SCENARIO_NAMES: tuple[str, ...] = tuple(scenario.name for scenario in SCENARIOS)
# The bench motor driver stops the wheels on its own this long after the last command.
DRIVER_STOP_S = BENCH_COMMAND_TIMEOUT_S + 1.0 / WHEEL_STATUS_RATE_HZ


def scenario_by_name(name: str) -> FaultScenario:
    for scenario in SCENARIOS:
        if scenario.name == name:
            return scenario
    raise KeyError(f"no fault scenario {name!r} (known: {', '.join(SCENARIO_NAMES)})")

