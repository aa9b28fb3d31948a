"""A bench run for the soak: the bench's own event loop, without its per-cycle recording.

``SoakRun`` is a ``tools.bench.bench_runner.BenchRun`` (same buses, world, schedules and
runtime) that

- keeps no trajectory: ``BenchRun._sample`` appends five values per control cycle for the
  plot, which grows by design (≈ 100 MB over two hours); here only the metrics are updated;
- counts what the peers send, per ID, and what is left unread in the runtime's receive
  queue at the end, so received = sent can be checked frame for frame;
- checks each control cycle against its schedule (cycle k at ``schedule_time_us(k)``), the
  runtime's lagging flag and its active faults;
- times ``Runtime.cycle`` on the wall clock (a histogram in whole microseconds, allocated
  once): not a deadline of simulated time, but what the same cycle costs on this machine;
- samples memory (``tools.reliability.soak_memory``) at every sample point, and opens and
  reads the tracemalloc windows.
"""

from __future__ import annotations

import time

import can
import numpy as np

from firmware.config_schema import RuntimeConfig
from firmware.runtime import FramePort, Runtime
from firmware.supervisor import SupervisorState
from tools.bench.bench_runner import MICROSECONDS, BenchRun, schedule_time_us
from tools.bench.scenario_schema import ScenarioConfig, runtime_config
from tools.reliability.soak_memory import MemoryTrack

HISTOGRAM_US = 20_000  # cycle costs at or above this land in the last bucket


class TimedRuntime(Runtime):
    """The real runtime; each ``cycle`` timed on the wall clock and its frames counted."""

    def __init__(self, config: RuntimeConfig, port: FramePort) -> None:
        super().__init__(config, port)
        self.cost_histogram = np.zeros(HISTOGRAM_US + 1, dtype=np.int64)
        self.cost_max_ns = 0
        self.most_frames_in_a_cycle = 0

    def cycle(self, now: float) -> None:
        received = self.frames_received
        start = time.perf_counter_ns()
        Runtime.cycle(self, now)
        elapsed = time.perf_counter_ns() - start
        self.cost_histogram[min(elapsed // 1000, HISTOGRAM_US)] += 1
        if elapsed > self.cost_max_ns:
            self.cost_max_ns = elapsed
        drained = self.frames_received - received
        if drained > self.most_frames_in_a_cycle:
            self.most_frames_in_a_cycle = drained

    def cost_percentile_us(self, share: float) -> int:
        """The cycle cost (µs, bucket floor) below which ``share`` of the cycles fall."""
        cumulative = np.cumsum(self.cost_histogram)
        if not cumulative[-1]:
            return 0
        return int(np.searchsorted(cumulative, share * cumulative[-1]))


class SoakRun(BenchRun):
    runtime: TimedRuntime

    def __init__(self, scenario: ScenarioConfig, warmup_s: float, sample_period_s: float,
                 trace_window_s: float = 0.0,
                 runtime_class: type[TimedRuntime] = TimedRuntime) -> None:
        super().__init__(scenario)
        # The same runtime, timed (BenchRun's plain one is dropped before any cycle).
        self.runtime = runtime_class(runtime_config(scenario), self.port)
        self.rate_hz = scenario.loop.rate_hz
        total_cycles = round(scenario.bench.max_sim_time_s * self.rate_hz) + 1  # t = 0 too
        self.cycles_per_sample = max(1, round(sample_period_s * self.rate_hz))
        self.warmup_cycle = min(round(warmup_s * self.rate_hz), total_cycles - 1)
        # Tracemalloc (window > 0): on two windows before the end (not before the warm-up's
        # end), read one window before the end and at the end.
        last_cycle = total_cycles - 1
        window_cycles = round(trace_window_s * self.rate_hz)
        self.trace_mid_cycle = max(last_cycle - window_cycles, self.warmup_cycle + 1)
        self.trace_start_cycle = max(self.trace_mid_cycle - window_cycles, self.warmup_cycle)
        self.memory = MemoryTrack(total_cycles // self.cycles_per_sample + 3,
                                  trace_window_s > 0.0)
        self.warmup_sample = -1  # index of the RSS sample taken at the warm-up's end
        self.control_events = 0
        self.schedule_misses = 0
        self.lagging_cycles = 0
        self.fault_cycles = 0  # control cycles after START with any fault active
        self.fault_bits_seen = 0
        self.not_running_cycles = 0  # control cycles after START not RUNNING
        self.sent_by_id: dict[int, int] = dict.fromkeys(Runtime.receive_ids(), 0)
        self.sent_other = 0  # peer frames with an ID the controller does not consume
        self.left_in_queue = 0
        self.wall_s = 0.0
        self._wall_start = time.perf_counter()

    def _send(self, message: can.Message) -> None:
        frame_id = message.arbitration_id
        if frame_id in self.sent_by_id:
            self.sent_by_id[frame_id] += 1
        else:
            self.sent_other += 1
        BenchRun._send(self, message)

    def _sample(self, now: float) -> None:
        """After each control cycle: the checks, the metrics, the memory sample points."""
        event = self.control_events
        if round(now * MICROSECONDS) != schedule_time_us(event, self.rate_hz):
            self.schedule_misses += 1
        self.control_events = event + 1
        runtime = self.runtime
        if runtime.timing.lagging:
            self.lagging_cycles += 1
        record = self.status.record
        started = runtime.supervisor.state is not SupervisorState.DISARMED
        if started:
            active = int(runtime.faults.active)
            if active:
                self.fault_cycles += 1
                self.fault_bits_seen |= active
            if not runtime.supervisor.running:
                self.not_running_cycles += 1
        # As BenchRun._sample, without the trajectory: input timeouts before START are no
        # run faults.
        faults = record.faults if record.supervisor != SupervisorState.DISARMED else 0
        self.metrics.update(self.robot, record.nav_state, faults)
        memory = self.memory
        if event % self.cycles_per_sample == 0 or event == self.warmup_cycle:
            memory.sample(now)
        if event == self.warmup_cycle:
            self.warmup_sample = memory.count - 1
        if event == self.trace_start_cycle:
            memory.start_tracing()
        elif event == self.trace_mid_cycle:
            memory.snapshot()

    def close(self) -> None:
        # The end of the run: the last memory figures before anything is torn down.
        self.wall_s = time.perf_counter() - self._wall_start
        memory = self.memory
        memory.sample(self.now)
        memory.snapshot()
        memory.stop_tracing()
        while self.port.receive(0.0) is not None:  # sent but never consumed
            self.left_in_queue += 1
        BenchRun.close(self)
