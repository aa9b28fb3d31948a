"""The runtime configuration: one frozen record per YAML section.

Every field carries its documentation and its allowed range in ``metadata`` so that the
loader can validate any file and ``rowpilot config --defaults`` can print a commented
default file from the same source. Defaults are the values of the source document
(``robot-state-machine.txt``) and of SPEC §5; SI units, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from firmware.errors import ConfigError


def setting(
    default: Any,
    doc: str,
    *,
    low: float | None = None,
    high: float | None = None,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A configuration field with its documentation and allowed values."""
    metadata = {"doc": doc, "low": low, "high": high, "choices": choices}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: _copy(default), metadata=metadata)
    return field(default=default, metadata=metadata)


def _copy(value: Any) -> Any:
    if isinstance(value, list):
        return [_copy(item) for item in value]
    if isinstance(value, dict):
        return {key: _copy(item) for key, item in value.items()}
    return value


@dataclass(slots=True, frozen=True)
class BusConfig:
    interface: str = setting(
        "socketcan",
        "python-can interface (socketcan on the vehicle, virtual or socketcand on the bench)",
        choices=("socketcan", "virtual", "socketcand", "pcan", "kvaser", "slcan", "gs_usb"),
    )
    channel: str = setting("can0", "interface channel (can0, vcan0, a virtual channel name)")
    bitrate: int = setting(500_000, "bit rate in bit/s (ignored by virtual buses)",
                           low=10_000, high=1_000_000)
    host: str = setting("127.0.0.1", "socketcand host (loopback hub); loopback only",
                        choices=("127.0.0.1", "localhost", "::1"))
    port: int = setting(29536, "socketcand TCP port", low=1, high=65535)
    reopen_backoff_initial_s: float = setting(0.1, "first delay before reopening a failed bus",
                                              low=0.01, high=10.0)
    reopen_backoff_max_s: float = setting(5.0, "longest delay between reopen attempts",
                                          low=0.1, high=60.0)

    def validate(self, prefix: str) -> None:
        """A channel no interface can open is refused here, not at the bus: an empty one or
        one with a space made the socketcand handshake wait for ever (the fuzzer found it)."""
        base = f"{prefix}." if prefix else ""
        channel = self.channel
        if not channel or len(channel) > 255 or not channel.isascii() or \
                not channel.isprintable() or any(character.isspace() for character in channel):
            raise ConfigError(f"{base}channel: {channel[:60]!r} is not a channel name "
                              f"(1 to 255 printable ASCII characters, no spaces)")


@dataclass(slots=True, frozen=True)
class LoopConfig:
    rate_hz: float = setting(100.0, "control loop rate", low=10.0, high=1000.0)
    max_frames_per_cycle: int = setting(
        64, "received frames handled per cycle; the rest wait in the receive queue",
        low=4, high=4096)
    lag_window_cycles: int = setting(100, "cycles in the moving average of lateness",
                                     low=1, high=10_000)
    lag_limit_fraction: float = setting(
        0.5, "moving-average lateness (share of the period) that raises the lag flag",
        low=0.01, high=100.0)
    lag_fault_cycles: int = setting(50, "cycles in a row with the lag flag before a loop fault",
                                    low=1, high=100_000)


@dataclass(slots=True, frozen=True)
class VehicleConfig:
    body_length: float = setting(2.0, "body length along x in m", low=0.1, high=20.0)
    body_width: float = setting(1.0, "body width along y in m", low=0.1, high=20.0)
    track_width: float = setting(1.2, "distance between the wheel contact lines in m",
                                 low=0.05, high=20.0)
    wheel_radius: float = setting(0.3, "wheel radius in m", low=0.01, high=5.0)
    max_wheel_speed: float = setting(1.0, "wheel rim speed at command fraction 1.0, m/s",
                                     low=0.01, high=10.0)


@dataclass(slots=True, frozen=True)
class NavigationConfig:
    turn_pattern: str = setting(
        "serpentine",
        "serpentine: alternate turn sides so every pass enters a new corridor; "
        "left-only: the document to the letter (shuttles between two corridors)",
        choices=("serpentine", "left-only"))
    turn_side: str = setting("left", "side of the first turn (after a forward pass)",
                             choices=("left", "right"))
    corridors: int = setting(0, "corridors to drive before END; 0 = never stop",
                             low=0, high=255)
    nothing_found_cycles: int = setting(
        20, "complete perception cycles in a row without any valid line before INITIAL "
        "(20 = 0.5 s at 40 Hz: a LiDAR looking along a row while rotating sees no line)",
        low=1, high=1000)
    reentry: str = setting(
        "resume",
        "after nothing_found: resume the last motion (sense, turn phase) when lines return; "
        "document: apply the document's start rule again",
        choices=("resume", "document"))
    single_line_distance: float = setting(
        1.5, "|b| assumed for the missing line when only one is valid, m", low=0.05, high=20.0)
    end_of_row_margin: float = setting(
        0.5, "end of row when a line end lies this far beyond the body end, m",
        low=0.0, high=10.0)
    pass_line_max_distance: float = setting(
        0.0, "FORWARD/BACKWARD: a valid line farther than this from the robot (perpendicular "
        "distance) is not a row of the corridor, but a farther row seen through a gap in the "
        "near one, and counts as missing; nor does Turn Mid store it on entry (the row just "
        "left is a corridor row), m; 0 = off (the document)", low=0.0, high=20.0)
    end_of_row_max_jump: float = setting(
        0.0, "FORWARD/BACKWARD: a row end that jumps more than this towards 'ended' beyond its "
        "dead-reckoned place (last trusted end moved back by the odometry since) is a stem "
        "hidden beside the body; the guard uses the dead-reckoned end for at most the jump's "
        "length of travel, m; 0 = off (the document)", low=0.0, high=20.0)
    end_of_row_cycles: int = setting(
        2, "perception cycles in a row the end-of-row guard must hold", low=1, high=100)
    end_of_row_rule: str = setting(
        "any",
        "any: the corridor ends when any valid line ends (the document); all: only when every "
        "valid line has ended, so one row cut short (plants missing at its end) does not end "
        "the corridor and turn the robot into the other, longer row",
        choices=("any", "all"))
    turn_begin_angle: float = setting(math.pi / 3.5, "Turn Begin rotates until |θ| ≥ this, rad",
                                      low=0.05, high=math.pi / 2)
    turn_begin_min_rotation: float = setting(
        0.0, "Turn Begin: θ from the lines ends the rotation only after wheel odometry has "
        "rotated at least this share of turn_begin_angle (in the headland one cycle's line "
        "joining stems of two rows seen end-on can give a steep slope and a false θ); "
        "0 = off (the document)", low=0.0, high=1.0)
    turn_merge_angle: float = setting(math.pi / 6.0, "Turn Merge rotates until |θ| ≥ this, rad",
                                      low=0.05, high=math.pi / 2)
    intercept_update_ratio: float = setting(
        1.1, "Turn Mid: stored |b| follows a new |b| at least this many times larger",
        low=1.0, high=10.0)
    intercept_update_max_jump: float = setting(
        0.0, "Turn Mid: the stored |b| does not follow a |b| more than this above it (in one "
        "cycle the turn moves centimetres: a jump of metres is another row, seen while the "
        "tracked one flickered out), m; 0 = no limit (the document)", low=0.0, high=100.0)
    intercept_switch_ratio: float = setting(
        0.6, "Turn Mid: switch when |b| ≤ this share of the stored |b|", low=0.05, high=1.0)
    intercept_switch_min: float = setting(
        0.5, "Turn Mid: switch only when |b| ≥ this, m", low=0.0, high=20.0)
    turn_mid_min_offset: float = setting(
        0.0, "Turn Mid: the intercept switch counts only once odometry says the robot has "
        "moved this far across the rows (distance × |sin θ| at entry): before the next row "
        "is reached a drop of |b| is a noisy fit of a distant row, m; 0 = off (the document)",
        low=0.0, high=20.0)
    turn_mid_max_offset: float = setting(
        0.0, "Turn Mid: switch at the latest once odometry says the robot has moved this far "
        "across the rows: the crossed row may be beyond the LiDAR's reach (plants missing at "
        "its end), m; 0 = off (the document)", low=0.0, high=20.0)
    turn_speed: float = setting(0.25, "wheel fraction during turns", low=0.01, high=1.0)
    stop_speed_threshold: float = setting(
        0.02, "stopped when both measured wheel speeds are below this, m/s",
        low=0.001, high=1.0)
    stop_dwell_s: float = setting(0.2, "time the wheels must stay below the threshold, s",
                                  low=0.0, high=10.0)
    stop_timeout_s: float = setting(2.0, "stop-timeout fault when not stopped in this time, s",
                                    low=0.1, high=60.0)
    pass_max_distance: float = setting(
        200.0, "give up a pass (FORWARD/BACKWARD) after this distance, m", low=1.0, high=10_000.0)
    turn_mid_max_distance: float = setting(
        8.0, "give up Turn Mid after this distance without an intercept switch, m",
        low=0.1, high=1000.0)
    rotation_max_angle: float = setting(
        math.pi, "give up a rotation state after turning this angle, rad", low=0.1, high=10.0)
    rotation_max_time_s: float = setting(
        30.0, "give up a rotation state after this time, s", low=1.0, high=600.0)
    lost_max_time_s: float = setting(
        30.0, "give up (fault) after waiting this long in INITIAL for lines once they were "
        "lost (nothing_found, resume); 0 = wait for ever. The first start after START waits "
        "without limit", low=0.0, high=3600.0)


DEFAULT_RULES: list[list[list[str]]] = [
    # rows: orientation very_left..very_right; columns: position very_left..very_right
    [["mf", "mb"], ["mf", "mb"], ["sf", "sb"], ["nf", "sf"], ["nf", "mf"]],
    [["sf", "sb"], ["sf", "sb"], ["mf", "sf"], ["sf", "sf"], ["mf", "mf"]],
    [["nf", "sf"], ["nf", "mf"], ["nf", "nf"], ["mf", "nf"], ["sf", "nf"]],
    [["mf", "mf"], ["sf", "sf"], ["sf", "mf"], ["sb", "sf"], ["sb", "sf"]],
    [["mf", "nf"], ["sf", "nf"], ["sb", "sf"], ["mb", "mf"], ["mb", "mf"]],
]


@dataclass(slots=True, frozen=True)
class FuzzyConfig:
    position_terms: list[str] = setting(
        ["very_left", "left", "center", "right", "very_right"], "position term names")
    position_peaks: list[float] = setting(
        [-1.0, -0.5, 0.0, 0.5, 1.0], "position term peaks (triangles, outer shoulders)")
    orientation_terms: list[str] = setting(
        ["very_left", "left", "center", "right", "very_right"], "orientation term names")
    orientation_peaks: list[float] = setting(
        [-math.pi / 6, -math.pi / 12, 0.0, math.pi / 12, math.pi / 6],
        "orientation term peaks in rad (triangles, outer shoulders)")
    output_terms: list[str] = setting(
        ["nb", "mb", "sb", "st", "sf", "mf", "nf"], "wheel output term names")
    output_peaks: list[float] = setting(
        [-1.0, -2 / 3, -1 / 3, 0.0, 1 / 3, 2 / 3, 1.0], "wheel output term peaks (triangles)")
    rules: list[list[list[str]]] = setting(
        DEFAULT_RULES,
        "rule table [orientation][position] -> [left term, right term]")
    implication: str = setting("min", "implication operator of the compiled controller",
                               choices=("min", "product"))
    grid_points: int = setting(201, "lookup-table points per input", low=11, high=4001)
    universe_points: int = setting(401, "output universe resolution for the centroid",
                                   low=51, high=10_001)
    cache_dir: str = setting("", "compiled table cache; empty = $CACHE_DIRECTORY or ~/.cache")

    def validate(self, prefix: str) -> None:
        """Cross-field checks: term/peak lists agree and the rule table is complete."""
        base = f"{prefix}." if prefix else ""
        for name, low, high in (("position", None, None), ("orientation", None, None),
                                ("output", -1.0, 1.0)):
            terms: list[str] = getattr(self, f"{name}_terms")
            peaks: list[float] = getattr(self, f"{name}_peaks")
            if len(terms) < 2:
                raise ConfigError(f"{base}{name}_terms: at least two terms are needed, "
                                  f"got {len(terms)}")
            if len(set(terms)) != len(terms):
                raise ConfigError(f"{base}{name}_terms: term names must be unique, got {terms}")
            if len(peaks) != len(terms):
                raise ConfigError(f"{base}{name}_peaks: {len(peaks)} peaks for "
                                  f"{len(terms)} terms in {name}_terms")
            for index in range(1, len(peaks)):
                if not peaks[index] > peaks[index - 1]:
                    raise ConfigError(f"{base}{name}_peaks[{index}]: peaks must be strictly "
                                      f"increasing, got {peaks[index - 1]} then {peaks[index]}")
            if low is not None and high is not None and (peaks[0] < low or peaks[-1] > high):
                raise ConfigError(f"{base}{name}_peaks: wheel output peaks must lie in "
                                  f"[{low}, {high}], got {peaks[0]} .. {peaks[-1]}")
        rows, columns = len(self.orientation_terms), len(self.position_terms)
        outputs = set(self.output_terms)
        if len(self.rules) != rows:
            raise ConfigError(f"{base}rules: expected {rows} rows (one per orientation term), "
                              f"got {len(self.rules)}")
        for row_index, row in enumerate(self.rules):
            if len(row) != columns:
                raise ConfigError(f"{base}rules[{row_index}]: expected {columns} entries "
                                  f"(one per position term), got {len(row)}")
            for column_index, pair in enumerate(row):
                where = f"{base}rules[{row_index}][{column_index}]"
                if len(pair) != 2:
                    raise ConfigError(f"{where}: expected [left term, right term], got {pair}")
                for side, term in zip(("left", "right"), pair, strict=True):
                    if term not in outputs:
                        raise ConfigError(f"{where}: unknown {side} output term {term!r} "
                                          f"(one of: {', '.join(self.output_terms)})")


@dataclass(slots=True, frozen=True)
class GateConfig:
    max_acceleration: float = setting(
        1.0, "largest rise of |wheel speed| per second away from zero, m/s²",
        low=0.01, high=100.0)
    degraded_speed_scale: float = setting(
        0.5, "speed scale while the perception board reports DEGRADED", low=0.0, high=1.0)


@dataclass(slots=True, frozen=True)
class TimeoutsConfig:
    perception_s: float = setting(0.25, "no complete perception cycle for this long: fault, s",
                                  low=0.01, high=10.0)
    perception_latency_max_ms: int = setting(
        150, "a cycle whose LatencyMs is above this is stale", low=1, high=65535)
    motor_status_s: float = setting(0.1, "no WHEEL_STATUS for this long: fault, s",
                                    low=0.01, high=10.0)
    operator_keepalive_s: float = setting(
        0.0, "pause when no OPERATOR_COMMAND for this long; 0 = off", low=0.0, high=60.0)
    recovery_cycles: int = setting(
        10, "healthy perception cycles in a row that clear a perception fault",
        low=1, high=10_000)
    bad_frame_limit: int = setting(
        20, "rejected frames within the window that raise the bad-frames fault",
        low=1, high=100_000)
    bad_frame_window_s: float = setting(1.0, "window of the bad-frame rate, s",
                                        low=0.01, high=60.0)
    bus_error_limit: int = setting(
        10, "bus errors (error frames, failed sends) within the window for a fault",
        low=1, high=100_000)


@dataclass(slots=True, frozen=True)
class SupervisorConfig:
    autostart: bool = setting(False, "start RUNNING at boot without an operator START (bench)")


@dataclass(slots=True, frozen=True)
class RealtimeConfig:
    sched_fifo_priority: int = setting(0, "SCHED_FIFO priority; 0 = leave the scheduler alone",
                                       low=0, high=99)
    mlockall: bool = setting(False, "lock all memory to avoid page faults")
    freeze_gc: bool = setting(True, "freeze and disable the garbage collector after start-up")


@dataclass(slots=True, frozen=True)
class RecorderConfig:
    path: str = setting("", "flight-recorder candump log; empty = off")
    max_bytes: int = setting(50_000_000, "rotate the log at this size, bytes",
                             low=10_000, high=100_000_000_000)
    backups: int = setting(5, "rotated logs kept", low=0, high=1000)


@dataclass(slots=True, frozen=True)
class RuntimeConfig:
    bus: BusConfig = field(default_factory=BusConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    fuzzy: FuzzyConfig = field(default_factory=FuzzyConfig)
    gate: GateConfig = field(default_factory=GateConfig)
    timeouts: TimeoutsConfig = field(default_factory=TimeoutsConfig)
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    realtime: RealtimeConfig = field(default_factory=RealtimeConfig)
    recorder: RecorderConfig = field(default_factory=RecorderConfig)


SECTION_DOCS: dict[str, str] = {
    "bus": "CAN bus the runtime opens",
    "loop": "fixed-rate control loop",
    "vehicle": "body and wheel geometry",
    "navigation": "state machine thresholds, turn pattern and corridors",
    "fuzzy": "fuzzy steering design (compiled into a lookup table)",
    "gate": "safety gate limits",
    "timeouts": "input timeouts and fault thresholds",
    "supervisor": "operator supervisor",
    "realtime": "real-time process options",
    "recorder": "flight recorder",
}
