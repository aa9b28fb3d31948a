"""The runtime's hot path keeps nothing per cycle: zero net blocks retained in firmware/ and
drivers/ over 10,000 control cycles after warm-up (tracemalloc filtered on those paths).

The runtime runs on python-can's virtual bus (the bench's CopyingVirtualBus) against
recorded-like traffic of a pass in a corridor: every cycle drains frames, decodes, checks
faults, steps the state machine with the fuzzy controller, passes the gate and sends two
frames. See ``tools.benchmarks.runtime_cycle.retained_blocks`` for why the input is exactly
periodic and the warm-up as long as the checked window (float free-list reuse).
"""

from __future__ import annotations

from firmware.nav_state import NavState
from firmware.supervisor import SupervisorState
from tools.benchmarks.runtime_cycle import retained_blocks

CHECKED_CYCLES = 10_000


def test_no_block_retained_per_cycle_in_firmware_and_drivers() -> None:
    blocks, size, top, traffic = retained_blocks(CHECKED_CYCLES)
    try:
        runtime = traffic.runtime
        # The cycles did the work of a pass: running, FORWARD, frames decoded and sent.
        assert runtime.supervisor.state is SupervisorState.RUNNING
        assert runtime.navigation.output.state == NavState.FORWARD
        assert runtime.cycles > 2 * CHECKED_CYCLES
        assert runtime.perception.snapshot.sequence > 0.8 * CHECKED_CYCLES
        assert runtime.rejected_frames == 0
        assert traffic.commands.record.enable and traffic.commands.record.left_speed > 0.1
    finally:
        traffic.close()
    assert blocks == 0, f"{blocks} blocks ({size} bytes) retained:\n" + "\n".join(top)
