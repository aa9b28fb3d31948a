"""Soak: hours of simulated field work on the bench, memory and counters checked.

``python -m tools.reliability.soak --hours 2 [--seed N] [--json FILE] [--trace-minutes M]``

The real runtime on python-can's virtual bus against the bench's simulated robot, LiDARs,
perception board, motor driver and operator (``tools.bench``), in simulated time. The
field is the seed scenario's geometry (rows 3 m apart, plants every 0.3 m) made long
enough that the robot is still navigating when the time is up: 30 m rows, as many as the
hours need (a corridor, pass and turn, takes ≈ 65 s; the field is sized for 55 s), so
every minute is real navigation — passes, end-of-row detection, serpentine turns both
ways — and never an idle robot at END. (Restarting the seed field after END would need
the robot put back at the entry by hand: the supervisor takes START only from DISARMED,
and after END the robot stands in the headland, where the document's start rule has no
corridor to find.) The operator sends keep-alives at 10 Hz with a 0.5 s keep-alive
timeout, so OPERATOR_COMMAND and its watchdog are exercised the whole time too.

Checks (``SoakReport.failures``): resident memory (VmRSS) grows by at most 1 MiB from
the end of the warm-up to the end; every frame the peers sent was accepted exactly once
(per ID, none left unread, no reject, no counter jump — so no frame was refused at one of
the thousands of 4-bit counter wraps), every perception cycle sent was published, every
control cycle produced one CONTROLLER_STATUS and one WHEEL_COMMAND the bench accepted;
every control cycle ran at its scheduled microsecond, the lagging flag never set, no fault
(LOOP_OVERRUN or other) after START, the supervisor RUNNING throughout, no plant touched.
With ``--trace-minutes M``, tracemalloc of the product (firmware/ + drivers/) must show
no growth in the last M minutes beyond ``TRACE_BLOCKS_LIMIT`` blocks / ``TRACE_BYTES_LIMIT``
on top of what the M minutes before retained. tools/bench is traced and reported, not
checked: the simulated world replaces working sets whose size follows the pose (the robot
model's candidate stems, 0 to about 100 tuples), so a difference between two snapshots is
not growth there; VmRSS covers the whole process, the bench included.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drivers.message_state import COUNTER_MODULO
from firmware.errors import ConfigError
from firmware.fault_monitor import Fault
from tools.bench.bench_metrics import BenchMetrics
from tools.bench.scenario_schema import ScenarioConfig, with_seed
from tools.bench.scenarios import load_scenario
from tools.reliability.soak_memory import KIB, AreaGrowth
from tools.reliability.soak_run import SoakRun

ROW_LENGTH_M = 30.0
CORRIDOR_TIME_S = 55.0  # a lower bound of one corridor's pass and turn on 30 m rows
MAX_ROWS = 200  # FieldConfig.rows' upper bound
MAX_HOURS = (MAX_ROWS - 2) * CORRIDOR_TIME_S / 3600.0
KEEPALIVE_HZ = 10.0
KEEPALIVE_TIMEOUT_S = 0.5
RSS_GROWTH_LIMIT_KIB = 1024  # issue 8: at most 1 MB
# Added in the second window (6,000 cycles a minute: a leak of one object per cycle is
# thousands of blocks, of one byte per cycle in one growing buffer kilobytes).
TRACE_BLOCKS_LIMIT = 50
TRACE_BYTES_LIMIT = 4 * KIB
CHECKED_TRACE_AREAS = ("firmware+drivers",)
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def soak_scenario(hours: float, seed: int | None = None) -> ScenarioConfig:
    """The seed scenario on a field long enough for ``hours`` of navigation."""
    if not 0.0 < hours <= MAX_HOURS:
        raise ConfigError(f"hours: {hours} is out of range (allowed above 0 .. "
                          f"{MAX_HOURS:.2f}, a {MAX_ROWS}-row field)")
    scenario = load_scenario("seed")
    if seed is not None:
        scenario = with_seed(scenario, seed)
    duration = hours * 3600.0
    rows = min(MAX_ROWS, math.ceil(duration / CORRIDOR_TIME_S) + 2)
    return dataclasses.replace(
        scenario,
        field=dataclasses.replace(scenario.field, rows=rows, length=ROW_LENGTH_M),
        operator=dataclasses.replace(scenario.operator, keepalive_hz=KEEPALIVE_HZ),
        timeouts=dataclasses.replace(scenario.timeouts,
                                     operator_keepalive_s=KEEPALIVE_TIMEOUT_S),
        bench=dataclasses.replace(scenario.bench, max_sim_time_s=duration),
    )


@dataclass(slots=True)
class MessageCount:
    """One received ID: frames the peers sent and what the runtime made of them."""

    name: str
    sent: int
    accepted: int
    rejects: int
    counter_jumps: int
    counter_wraps: int


@dataclass(slots=True)
class SoakReport:
    hours: float
    seed: int | None
    rows: int
    sim_time_s: float
    wall_time_s: float
    # memory
    warmup_s: float
    rss_start_kib: int
    rss_warm_kib: int
    rss_end_kib: int
    rss_max_kib: int  # largest sample after the warm-up
    rss_growth_kib: int  # end − warm-up
    rss_slope_kib_per_hour: float  # least-squares line through the samples after warm-up
    anonymous_growth_kib: int
    gc_objects_warm: int
    gc_objects_end: int
    traced: list[AreaGrowth]
    rss_series: list[tuple[float, int, int, int]]
    # counters
    control_events: int
    runtime_cycles: int
    frames_sent: int
    frames_received: int
    frames_left_in_queue: int
    frames_ignored: int
    peer_frames_other: int
    messages: list[MessageCount]
    perception_cycles_sent: int
    perception_cycles_received: int
    perception_incomplete: int
    status_accepted: int
    status_counter_jumps: int
    status_rejects: int
    command_accepted: int
    command_counter_jumps: int
    command_rejects: int
    rejected_frames: int
    send_failures: int
    error_frames: int
    rejected_commands: int
    row_index: int
    status_row_index: int
    # deadlines
    schedule_misses: int
    lagging_cycles: int
    fault_cycles: int
    faults_seen: list[str]
    not_running_cycles: int
    most_frames_in_a_cycle: int
    max_frames_per_cycle: int
    cycle_cost_p50_us: int
    cycle_cost_p99_us: int
    cycle_cost_max_us: float
    cycles_over_period: int
    period_us: int
    metrics: dict[str, Any] = field(default_factory=dict)

    def failures(self) -> list[str]:
        """What does not hold, one sentence each (empty: the soak passed)."""
        failed: list[str] = []

        def check(holds: bool, text: str) -> None:
            if not holds:
                failed.append(text)

        check(self.rss_growth_kib <= RSS_GROWTH_LIMIT_KIB,
              f"VmRSS grew {self.rss_growth_kib} KiB (limit {RSS_GROWTH_LIMIT_KIB})")
        for area in self.traced:
            if area.area not in CHECKED_TRACE_AREAS:
                continue
            check(area.second_blocks <= TRACE_BLOCKS_LIMIT
                  and area.second_bytes <= TRACE_BYTES_LIMIT,
                  f"{area.area}: {area.second_blocks} blocks / {area.second_bytes} bytes "
                  f"added in the second window")
        expected_time = round(self.hours * 3600.0, 6)
        check(self.sim_time_s == expected_time,
              f"the run ended at {self.sim_time_s} s, not {expected_time} s")
        check(self.control_events == self.runtime_cycles,
              f"{self.control_events} control events, runtime.cycles {self.runtime_cycles}")
        check(self.frames_left_in_queue == 0, f"{self.frames_left_in_queue} frames never read")
        check(self.frames_received == self.frames_sent,
              f"received {self.frames_received} frames, the peers sent {self.frames_sent}")
        check(self.frames_ignored == 0 and self.peer_frames_other == 0,
              f"{self.frames_ignored} frames ignored, {self.peer_frames_other} foreign IDs")
        for message in self.messages:
            check(message.accepted == message.sent and message.rejects == 0
                  and message.counter_jumps == 0,
                  f"{message.name}: sent {message.sent}, accepted {message.accepted}, "
                  f"rejects {message.rejects}, counter jumps {message.counter_jumps}")
        check(self.perception_cycles_received == self.perception_cycles_sent
              and self.perception_incomplete == 0,
              f"perception cycles sent {self.perception_cycles_sent}, published "
              f"{self.perception_cycles_received}, incomplete {self.perception_incomplete}")
        for name, accepted, jumps, rejects in (
                ("CONTROLLER_STATUS", self.status_accepted, self.status_counter_jumps,
                 self.status_rejects),
                ("WHEEL_COMMAND", self.command_accepted, self.command_counter_jumps,
                 self.command_rejects)):
            check(accepted == self.runtime_cycles and jumps == 0 and rejects == 0,
                  f"{name}: {accepted} accepted by the bench for {self.runtime_cycles} cycles, "
                  f"counter jumps {jumps}, rejects {rejects}")
        check(self.rejected_frames == 0 and self.send_failures == 0 and self.error_frames == 0
              and self.rejected_commands == 0,
              f"rejected frames {self.rejected_frames}, send failures {self.send_failures}, "
              f"error frames {self.error_frames}, rejected commands {self.rejected_commands}")
        check(self.status_row_index == self.row_index,
              f"CONTROLLER_STATUS RowIndex {self.status_row_index}, core {self.row_index}")
        check(self.schedule_misses == 0, f"{self.schedule_misses} cycles off their schedule")
        check(self.lagging_cycles == 0, f"lagging flag set in {self.lagging_cycles} cycles")
        check(self.fault_cycles == 0, f"faults {self.faults_seen} in {self.fault_cycles} cycles")
        check(self.not_running_cycles == 0,
              f"{self.not_running_cycles} cycles after START not RUNNING")
        check(self.most_frames_in_a_cycle < self.max_frames_per_cycle,
              f"a cycle drained {self.most_frames_in_a_cycle} frames, the per-cycle limit")
        metrics = self.metrics
        check(metrics.get("plant_contacts") == 0, f"{metrics.get('plant_contacts')} plants hit")
        check(metrics.get("final_state") not in ("END", None) and not metrics.get("faults"),
              f"final state {metrics.get('final_state')}, faults {metrics.get('faults')}")
        return failed

    def as_dict(self) -> dict[str, Any]:
        result = {name: getattr(self, name) for name in self.__dataclass_fields__}
        result["traced"] = [dataclasses.asdict(area) for area in self.traced]
        result["messages"] = [dataclasses.asdict(message) for message in self.messages]
        result["failures"] = self.failures()
        return result


def run_soak(hours: float, seed: int | None = None, warmup_minutes: float = 10.0,
             sample_period_s: float = 60.0, trace_minutes: float = 0.0) -> SoakReport:
    """Run the soak; ``trace_minutes`` > 0: tracemalloc over the last two such windows."""
    scenario = soak_scenario(hours, seed)
    warmup_s = min(warmup_minutes * 60.0, 0.5 * scenario.bench.max_sim_time_s)
    run = SoakRun(scenario, warmup_s, sample_period_s, trace_minutes * 60.0)
    result = run.run()
    return soak_report(run, result.metrics, hours, seed, warmup_s)


def soak_report(run: SoakRun, metrics: BenchMetrics, hours: float, seed: int | None,
            warmup_s: float) -> SoakReport:
    runtime = run.runtime
    memory = run.memory
    series = memory.series()
    warm = max(run.warmup_sample, 0)
    after_warmup = [sample[1] for sample in series[warm:]]
    messages = []
    for frame_id, sent in run.sent_by_id.items():
        state = _receive_state(run, frame_id)
        messages.append(MessageCount(state.name, sent, state.accepted, sum(state.rejects),
                                     state.counter_jumps, state.accepted // COUNTER_MODULO))
    status_state = run.status.state
    command_state = run.motor.decoder.state
    period_us = round(1e6 / run.rate_hz)
    histogram = runtime.cost_histogram
    return SoakReport(
        hours=hours, seed=seed, rows=run.scenario.field.rows,
        sim_time_s=metrics.sim_time_s, wall_time_s=round(run.wall_s, 3),
        warmup_s=warmup_s,
        rss_start_kib=series[0][1], rss_warm_kib=series[warm][1], rss_end_kib=series[-1][1],
        rss_max_kib=max(after_warmup),
        rss_growth_kib=series[-1][1] - series[warm][1],
        rss_slope_kib_per_hour=_slope_per_hour(series[warm:]),
        anonymous_growth_kib=series[-1][2] - series[warm][2],
        gc_objects_warm=series[warm][3], gc_objects_end=series[-1][3],
        traced=memory.growth(), rss_series=series,
        control_events=run.control_events, runtime_cycles=runtime.cycles,
        frames_sent=sum(run.sent_by_id.values()) + run.sent_other,
        frames_received=runtime.frames_received,
        frames_left_in_queue=run.left_in_queue, frames_ignored=runtime.frames_ignored,
        peer_frames_other=run.sent_other, messages=messages,
        perception_cycles_sent=run.perception.cycles - run.perception.dropped,
        perception_cycles_received=runtime.perception.snapshot.sequence,
        perception_incomplete=runtime.perception.dropped_cycles,
        status_accepted=status_state.accepted, status_counter_jumps=status_state.counter_jumps,
        status_rejects=sum(status_state.rejects),
        command_accepted=command_state.accepted,
        command_counter_jumps=command_state.counter_jumps,
        command_rejects=sum(command_state.rejects),
        rejected_frames=runtime.rejected_frames, send_failures=runtime.port.send_failures,
        error_frames=runtime.port.error_frames,
        rejected_commands=runtime.supervisor.rejected_commands,
        row_index=runtime.navigation.output.row_index,
        status_row_index=run.status.record.row_index,
        schedule_misses=run.schedule_misses, lagging_cycles=run.lagging_cycles,
        fault_cycles=run.fault_cycles,
        faults_seen=[item.name or "?" for item in Fault if item and run.fault_bits_seen & item],
        not_running_cycles=run.not_running_cycles,
        most_frames_in_a_cycle=runtime.most_frames_in_a_cycle,
        max_frames_per_cycle=run.scenario.loop.max_frames_per_cycle,
        cycle_cost_p50_us=runtime.cost_percentile_us(0.5),
        cycle_cost_p99_us=runtime.cost_percentile_us(0.99),
        cycle_cost_max_us=round(runtime.cost_max_ns / 1000.0, 1),
        cycles_over_period=int(histogram[period_us:].sum()), period_us=period_us,
        metrics=metrics.as_dict(),
    )


def _slope_per_hour(series: list[tuple[float, int, int, int]]) -> float:
    if len(series) < 3:
        return 0.0
    times = np.array([sample[0] for sample in series]) / 3600.0
    rss = np.array([sample[1] for sample in series], dtype=np.float64)
    return round(float(np.polyfit(times, rss, 1)[0]), 1)


def _receive_state(run: SoakRun, frame_id: int) -> Any:
    runtime = run.runtime
    for owner in (runtime.perception, runtime.motor, runtime.operator):
        if frame_id in owner.states:
            return owner.states[frame_id]
    raise KeyError(frame_id)


def summary(report: SoakReport) -> str:
    megabytes = 1.0 / KIB
    lines = [
        f"soak: {report.hours:g} h simulated ({report.sim_time_s:.0f} s) on a "
        f"{report.rows}-row field, wall {report.wall_time_s:.1f} s "
        f"({report.sim_time_s / max(report.wall_time_s, 1e-9):.0f}x real time)",
        f"  corridors {report.metrics.get('corridors_completed')}, turns "
        f"{report.metrics.get('turns_completed')}, plant contacts "
        f"{report.metrics.get('plant_contacts')}, final state "
        f"{report.metrics.get('final_state')}",
        f"  VmRSS start {report.rss_start_kib * megabytes:.1f} MiB, after warm-up "
        f"({report.warmup_s / 60:g} min) {report.rss_warm_kib * megabytes:.1f} MiB, end "
        f"{report.rss_end_kib * megabytes:.1f} MiB, max after warm-up "
        f"{report.rss_max_kib * megabytes:.1f} MiB",
        f"  growth after warm-up: VmRSS {report.rss_growth_kib:+d} KiB (limit "
        f"{RSS_GROWTH_LIMIT_KIB}), trend {report.rss_slope_kib_per_hour:+.1f} KiB/h, RssAnon "
        f"{report.anonymous_growth_kib:+d} KiB, gc objects "
        f"{report.gc_objects_warm} -> {report.gc_objects_end}",
    ]
    for area in report.traced:
        lines.append(f"  tracemalloc {area.area}: window 1 retained {area.first_blocks} blocks "
                     f"/ {area.first_bytes} B, window 2 added {area.second_blocks:+d} blocks / "
                     f"{area.second_bytes:+d} B")
    lines += [
        f"  control events {report.control_events}, runtime.cycles {report.runtime_cycles}, "
        f"schedule misses {report.schedule_misses}, lagging {report.lagging_cycles}, "
        f"fault cycles {report.fault_cycles}",
        f"  frames sent by the peers {report.frames_sent}, received {report.frames_received}, "
        f"left unread {report.frames_left_in_queue}, ignored {report.frames_ignored}, "
        f"rejected {report.rejected_frames}",
    ]
    for message in report.messages:
        lines.append(f"    {message.name:<22} sent {message.sent:>8} accepted "
                     f"{message.accepted:>8} rejects {message.rejects} jumps "
                     f"{message.counter_jumps} counter wraps {message.counter_wraps}")
    lines += [
        f"  perception cycles sent {report.perception_cycles_sent}, published "
        f"{report.perception_cycles_received}, incomplete {report.perception_incomplete}",
        f"  CONTROLLER_STATUS accepted {report.status_accepted}, WHEEL_COMMAND accepted "
        f"{report.command_accepted} (jumps {report.status_counter_jumps}/"
        f"{report.command_counter_jumps}); RowIndex {report.status_row_index} "
        f"(core {report.row_index})",
        f"  runtime.cycle wall cost p50 {report.cycle_cost_p50_us} us, p99 "
        f"{report.cycle_cost_p99_us} us, max {report.cycle_cost_max_us} us, "
        f"over the {report.period_us} us period: {report.cycles_over_period}; most frames in "
        f"one cycle {report.most_frames_in_a_cycle} (limit {report.max_frames_per_cycle})",
    ]
    failures = report.failures()
    lines.append("  PASS" if not failures else "  FAIL: " + "; ".join(failures))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=2.0, help="simulated hours")
    parser.add_argument("--seed", type=int, help="seed of the noise streams (default: seed 1)")
    parser.add_argument("--warmup-minutes", type=float, default=10.0,
                        help="simulated minutes before the memory baseline")
    parser.add_argument("--trace-minutes", type=float, default=0.0,
                        help="tracemalloc over the last two windows of this many simulated "
                             "minutes (the traced part runs about 5x slower); 0 = off")
    parser.add_argument("--json", help="write the report as JSON to this file")
    options = parser.parse_args(argv)
    try:
        report = run_soak(options.hours, options.seed, options.warmup_minutes,
                          trace_minutes=options.trace_minutes)
    except ConfigError as error:
        print(f"soak: {error}", file=sys.stderr)
        return EXIT_USAGE
    print(summary(report))
    if options.json:
        with open(options.json, "w", encoding="utf-8") as output:
            json.dump(report.as_dict(), output, indent=2)
            output.write("\n")
    return EXIT_OK if not report.failures() else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
