"""`rowpilot replay --play` onto the loopback hub drives a separately running `rowpilot run`."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import sys
import time
from pathlib import Path

import can

from drivers.can_database import load_database
from tools.bench.bench_runner import run_bench
from tools.bench.scenarios import load_scenario
from tools.loopback_hub import LoopbackHub

ROWPILOT = [sys.executable, "-m", "firmware.cli"]
CONTROLLER_STATUS_ID = 0x300


def wait_for_line(process: subprocess.Popen[str], text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    assert process.stdout is not None
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if text in line:
            return
        if not line and process.poll() is not None:
            break
    raise AssertionError(f"`rowpilot run` never printed {text!r}")


def test_played_recording_starts_and_drives_a_live_runtime(tmp_path: Path) -> None:
    recording = tmp_path / "bench.log"
    scenario = load_scenario("seed")
    scenario = dataclasses.replace(
        scenario, bench=dataclasses.replace(scenario.bench, max_sim_time_s=4.0))
    run_bench(scenario, log_path=str(recording))
    flight_log = tmp_path / "flight.log"
    with LoopbackHub(port=0) as hub:
        address = f"127.0.0.1:{hub.port}"
        runtime = subprocess.Popen(
            [*ROWPILOT, "run", "--hub", address, "--log", str(flight_log)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            wait_for_line(runtime, "ready", timeout=60.0)
            player = subprocess.run([*ROWPILOT, "replay", str(recording), "--play", "--hub",
                                     address], capture_output=True, text=True, timeout=60)
            assert player.returncode == 0, player.stderr
            assert "played" in player.stdout
            runtime.send_signal(signal.SIGTERM)
            assert runtime.wait(timeout=30) == 0
        finally:
            if runtime.poll() is None:
                runtime.kill()
                runtime.wait()
    status = load_database().get_message_by_name("CONTROLLER_STATUS")
    supervisor_states, navigation_states = set(), set()
    for message in can.LogReader(str(flight_log)):
        if message.arbitration_id == CONTROLLER_STATUS_ID:
            decoded = status.decode(message.data, decode_choices=False)
            supervisor_states.add(int(decoded["Supervisor"]))  # type: ignore[arg-type]
            navigation_states.add(int(decoded["NavState"]))  # type: ignore[arg-type]
    assert 1 in supervisor_states, "the played START never reached the runtime"
    assert 1 in navigation_states, "the played perception cycles never started a pass"
