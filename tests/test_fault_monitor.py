"""Fault detection and recovery rules of the fault monitor (pure logic)."""

from __future__ import annotations

from firmware.config_schema import LoopConfig, TimeoutsConfig
from firmware.fault_monitor import Fault, FaultInputs, FaultMonitor


def healthy(now: float = 0.0) -> FaultInputs:
    return FaultInputs(perception_age=0.01, new_perception_cycle=True, sensor_state=0,
                       latency_ms=10, motor_status_age=0.01, operator_age=0.0)


def test_healthy_inputs_raise_nothing() -> None:
    monitor = FaultMonitor(TimeoutsConfig(), LoopConfig())
    assert monitor.update(healthy(), 0.0) == Fault.NONE


def test_boot_without_inputs_reports_timeouts() -> None:
    monitor = FaultMonitor(TimeoutsConfig(), LoopConfig())
    faults = monitor.update(FaultInputs(), 0.0)
    assert faults == Fault.PERCEPTION_TIMEOUT | Fault.MOTOR_TIMEOUT
    assert monitor.raised == faults


def test_perception_timeout_needs_recovery_cycles_then_restarts_core() -> None:
    timeouts = TimeoutsConfig(recovery_cycles=3)
    monitor = FaultMonitor(timeouts, LoopConfig())
    monitor.update(healthy(), 0.0)
    lost = healthy()
    lost.perception_age = 0.3
    lost.new_perception_cycle = False
    assert monitor.update(lost, 0.3) & Fault.PERCEPTION_TIMEOUT
    assert monitor.raised == Fault.PERCEPTION_TIMEOUT
    assert monitor.update(lost, 0.31) & Fault.PERCEPTION_TIMEOUT
    assert monitor.raised == Fault.NONE  # logged once, not every cycle
    for cycle in range(2):
        assert monitor.update(healthy(), 0.4 + cycle) & Fault.PERCEPTION_TIMEOUT
        assert not monitor.restart_core
    assert monitor.update(healthy(), 0.5) == Fault.NONE
    assert monitor.cleared == Fault.PERCEPTION_TIMEOUT
    assert monitor.restart_core


def test_stale_or_faulty_cycle_is_a_perception_fault() -> None:
    monitor = FaultMonitor(TimeoutsConfig(perception_latency_max_ms=100), LoopConfig())
    stale = healthy()
    stale.latency_ms = 101
    assert monitor.update(stale, 0.0) & Fault.PERCEPTION_FAULT
    monitor = FaultMonitor(TimeoutsConfig(), LoopConfig())
    broken = healthy()
    broken.sensor_state = 2
    assert monitor.update(broken, 0.0) & Fault.PERCEPTION_FAULT


def test_degraded_sensor_only_scales_speed() -> None:
    monitor = FaultMonitor(TimeoutsConfig(), LoopConfig())
    degraded = healthy()
    degraded.sensor_state = 1
    assert monitor.update(degraded, 0.0) == Fault.NONE
    assert monitor.speed_scale_degraded


def test_motor_fault_is_latched_until_reset() -> None:
    monitor = FaultMonitor(TimeoutsConfig(), LoopConfig())
    inputs = healthy()
    inputs.motor_fault = True
    assert monitor.update(inputs, 0.0) & Fault.MOTOR_FAULT
    inputs.motor_fault = False
    assert monitor.update(inputs, 0.01) & Fault.MOTOR_FAULT
    monitor.reset()
    assert monitor.update(inputs, 0.02) == Fault.NONE


def test_sustained_lag_is_a_latched_loop_fault() -> None:
    monitor = FaultMonitor(TimeoutsConfig(), LoopConfig(lag_fault_cycles=5))
    inputs = healthy()
    inputs.loop_lagging = True
    for cycle in range(4):
        assert not monitor.update(inputs, cycle * 0.01) & Fault.LOOP_OVERRUN
    assert monitor.update(inputs, 0.05) & Fault.LOOP_OVERRUN
    inputs.loop_lagging = False
    assert monitor.update(inputs, 0.06) & Fault.LOOP_OVERRUN


def test_bad_frame_rate_trips_and_clears_after_a_quiet_window() -> None:
    monitor = FaultMonitor(TimeoutsConfig(bad_frame_limit=5, bad_frame_window_s=1.0), LoopConfig())
    inputs = healthy()
    assert monitor.update(inputs, 0.0) == Fault.NONE
    inputs.rejected_frames_total = 5
    assert monitor.update(inputs, 0.5) == Fault.NONE
    inputs.rejected_frames_total = 6
    assert monitor.update(inputs, 0.6) & Fault.BAD_FRAMES
    assert monitor.update(inputs, 1.2) & Fault.BAD_FRAMES  # the window that tripped was not quiet
    assert monitor.update(inputs, 2.3) == Fault.NONE
    assert monitor.restart_core


def test_bus_errors_use_their_own_limit() -> None:
    monitor = FaultMonitor(TimeoutsConfig(bus_error_limit=2), LoopConfig())
    inputs = healthy()
    monitor.update(inputs, 0.0)
    inputs.bus_errors_total = 3
    assert monitor.update(inputs, 0.1) & Fault.BUS_ERROR


def test_operator_keepalive_only_when_configured() -> None:
    inputs = healthy()
    inputs.operator_age = 5.0
    assert FaultMonitor(TimeoutsConfig(), LoopConfig()).update(inputs, 0.0) == Fault.NONE
    monitor = FaultMonitor(TimeoutsConfig(operator_keepalive_s=1.0), LoopConfig())
    assert monitor.update(inputs, 0.0) & Fault.OPERATOR_TIMEOUT
