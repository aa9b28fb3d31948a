"""The shipped systemd unit's exposure score, and real-time options refused or applied."""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PROJECT = Path(__file__).resolve().parents[1]
UNIT = PROJECT / "firmware" / "rowpilot.service"
MAXIMUM_EXPOSURE = 2.0


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze")
def test_unit_file_exposure_is_at_most_two() -> None:
    result = subprocess.run(["systemd-analyze", "security", "--offline=true", str(UNIT)],
                            capture_output=True, text=True, check=False, timeout=60)
    match = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", result.stdout)
    assert match, result.stdout + result.stderr
    assert float(match.group(1)) <= MAXIMUM_EXPOSURE


def test_unit_file_is_a_notify_service_with_watchdog_and_restart() -> None:
    text = UNIT.read_text()
    for setting in ("Type=notify", "WatchdogSec=", "Restart=on-failure",
                    "CPUSchedulingPolicy=fifo", "RestrictAddressFamilies=AF_CAN"):
        assert setting in text


APPLY = """
import json, logging, os, sys
logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(levelname)s %(message)s")
from firmware.config_schema import RealtimeConfig
from firmware.realtime import apply_scheduling
refused = apply_scheduling(RealtimeConfig(sched_fifo_priority=10, mlockall=True))
print(json.dumps({"refused": refused, "fifo": os.sched_getscheduler(0) == os.SCHED_FIFO,
                  "priority": os.sched_getparam(0).sched_priority}))
"""


def _apply_in_subprocess(unprivileged: bool) -> tuple[dict[str, object], str]:
    command = [sys.executable, "-c", APPLY]
    if unprivileged and os.geteuid() == 0:
        # root: exec without CAP_SYS_NICE and CAP_IPC_LOCK (out of the bounding set)
        capsh = shutil.which("capsh")
        if capsh is None:
            pytest.skip("running as root without capsh: cannot drop the capabilities")
        command = [capsh, "--drop=cap_sys_nice,cap_ipc_lock", "--", "-c",
                   shlex.join(command)]

    def limit_resources() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
        resource.setrlimit(resource.RLIMIT_MEMLOCK, (0, 0))

    result = subprocess.run(command, cwd=PROJECT, capture_output=True, text=True, check=False,
                            timeout=60, preexec_fn=limit_resources if unprivileged else None)
    assert result.returncode == 0, result.stderr  # it carries on
    return json.loads(result.stdout), result.stderr


def test_refused_real_time_options_are_reported_once_and_the_process_carries_on() -> None:
    outcome, log = _apply_in_subprocess(unprivileged=True)
    assert outcome["refused"] == ["sched_fifo_priority", "mlockall"]
    assert outcome["fifo"] is False
    warnings = [line for line in log.splitlines() if line.startswith("WARNING")]
    assert len(warnings) == 2
    assert "SCHED_FIFO priority 10 not allowed" in warnings[0]
    assert "mlockall not allowed" in warnings[1]


def test_real_time_options_as_this_user() -> None:
    """Where the process may (root, CAP_SYS_NICE, RLIMIT_RTPRIO) it is applied; else refused."""
    outcome, log = _apply_in_subprocess(unprivileged=False)
    if "sched_fifo_priority" in outcome["refused"]:  # type: ignore[operator]
        assert outcome["fifo"] is False and "not allowed" in log
    else:
        assert outcome["fifo"] is True and outcome["priority"] == 10
        assert "SCHED_FIFO priority 10" in log
