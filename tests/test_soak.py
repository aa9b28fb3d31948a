"""Soak on the bench: counters consistent, every cycle on schedule, memory not growing.

A short soak (5 simulated minutes: 2 of warm-up; tracemalloc over the last two 30-second
windows) runs once for the module; a leaking runtime shows that the memory check catches a leak of
one small frame per cycle; the full two hours is ``-m slow``.
"""

from __future__ import annotations

import can
import pytest

from drivers.can_database import load_database
from drivers.peer_encoders import WheelStatusPeer
from firmware.config_schema import RuntimeConfig
from firmware.runtime import FramePort
from tools.reliability.soak import (
    RSS_GROWTH_LIMIT_KIB,
    TRACE_BLOCKS_LIMIT,
    TRACE_BYTES_LIMIT,
    SoakReport,
    run_soak,
    soak_report,
    soak_scenario,
)
from tools.reliability.soak_run import SoakRun, TimedRuntime

SHORT_HOURS = 5.0 / 60.0


@pytest.fixture(scope="module")
def report() -> SoakReport:
    return run_soak(SHORT_HOURS, warmup_minutes=2.0, trace_minutes=0.5)


def test_short_soak_passes_every_check(report: SoakReport) -> None:
    assert report.failures() == []
    assert report.sim_time_s == pytest.approx(300.0)


def test_the_robot_navigated_the_whole_time(report: SoakReport) -> None:
    metrics = report.metrics
    # ≈ 65 s per corridor: four or more passes and the turns between them, both ways.
    assert metrics["corridors_completed"] >= 4
    assert metrics["turns_completed"] >= 3
    assert metrics["plant_contacts"] == 0
    assert metrics["final_state"] not in ("END", "INITIAL")
    assert report.row_index == report.status_row_index >= metrics["corridors_completed"]


def test_every_frame_sent_is_received_once(report: SoakReport) -> None:
    assert report.frames_received == report.frames_sent > 60_000
    assert report.frames_left_in_queue == report.frames_ignored == 0
    assert report.rejected_frames == 0
    names = {message.name for message in report.messages}
    assert names == {"OPERATOR_COMMAND", "PERCEPTION_STATUS", "PERCEPTION_LEFT_LINE",
                     "PERCEPTION_RIGHT_LINE", "WHEEL_STATUS"}
    for message in report.messages:
        assert message.accepted == message.sent
        assert message.rejects == message.counter_jumps == 0
        # The 4-bit counters wrapped hundreds of times without a single reject.
        assert message.counter_wraps >= 150
    assert report.perception_cycles_received == report.perception_cycles_sent == 12_001


def test_one_status_and_one_command_per_control_cycle(report: SoakReport) -> None:
    cycles = report.runtime_cycles
    assert cycles == report.control_events == 30_001  # t = 0 .. 300 s at 100 Hz
    assert report.status_accepted == report.command_accepted == cycles
    assert report.status_counter_jumps == report.command_counter_jumps == 0


def test_no_deadline_missed_in_simulated_time(report: SoakReport) -> None:
    assert report.schedule_misses == 0
    assert report.lagging_cycles == 0
    assert report.fault_cycles == 0 and report.faults_seen == []
    assert report.not_running_cycles == 0


def test_memory_does_not_grow(report: SoakReport) -> None:
    assert report.rss_growth_kib <= RSS_GROWTH_LIMIT_KIB
    areas = {area.area: area for area in report.traced}
    assert set(areas) == {"firmware+drivers", "tools/bench"}
    product = areas["firmware+drivers"]
    assert product.second_blocks <= TRACE_BLOCKS_LIMIT, product.top
    assert product.second_bytes <= TRACE_BYTES_LIMIT, product.top
    # The first window did trace the hot path (its records exist), so 0 added means something.
    assert product.first_blocks > 0


class LeakyRuntime(TimedRuntime):
    """Keeps one WHEEL_STATUS frame per cycle, built by drivers/ code (a small leak)."""

    def __init__(self, config: RuntimeConfig, port: FramePort) -> None:
        super().__init__(config, port)
        self.peer = WheelStatusPeer(load_database())
        self.kept: list[can.Message] = []

    def cycle(self, now: float) -> None:
        super().cycle(now)
        self.kept.append(self.peer.message(0.0, 0.0, False, False, 0, now))


def test_a_leak_of_one_frame_per_cycle_fails_the_memory_check() -> None:
    hours = 0.5 / 60.0
    scenario = soak_scenario(hours)
    run = SoakRun(scenario, warmup_s=10.0, sample_period_s=60.0, trace_window_s=10.0,
                  runtime_class=LeakyRuntime)
    result = run.run()
    leaky = soak_report(run, result.metrics, hours, None, 10.0)
    areas = {area.area: area for area in leaky.traced}
    # 1,000 cycles in the second window: a Message and its bytearray each.
    assert areas["firmware+drivers"].second_blocks >= 2 * 1_000
    assert any("firmware+drivers" in failure for failure in leaky.failures())


@pytest.mark.slow
def test_two_hours_of_field_work() -> None:
    report = run_soak(2.0)
    assert report.failures() == []
    assert report.runtime_cycles == 720_001
    assert report.metrics["corridors_completed"] >= 100
