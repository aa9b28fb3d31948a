"""The sample logs in tests/data replay to their checked-in references (golden outputs).

After an intended change of behaviour: `python -m tools.replay.sample_logs --references`.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware.config_schema import RuntimeConfig
from tools.replay.log_input import LogSource
from tools.replay.reference_check import first_divergence, read_reference
from tools.replay.replay_engine import ReplayEngine
from tools.replay.sample_logs import SAMPLES, reference_path


@pytest.mark.parametrize("sample", SAMPLES, ids=lambda path: Path(path).name)
def test_sample_replays_to_its_reference(sample: Path) -> None:
    result = ReplayEngine(RuntimeConfig()).run(LogSource(sample).frames())
    expected = read_reference(reference_path(sample))
    divergence = first_divergence(expected, result.outputs)
    assert divergence is None, (
        f"{sample.name}: {divergence.describe() if divergence else ''} — if the change is "
        "intended, renew with `python -m tools.replay.sample_logs --references`")
    assert len(expected) > 2000


def test_both_formats_hold_the_same_traffic() -> None:
    frames = [[(round(m.timestamp, 6), m.arbitration_id, bytes(m.data))
               for m in LogSource(sample).frames()] for sample in SAMPLES]
    assert frames[0] == frames[1]
