"""`rowpilot replay` of a bench recording of about 1,000,000 frames vs ``can.LogReader``.

The recording (seed scenario, never END, ≈ 40 min simulated) is made once by the bench and
kept in the temporary directory (``rowpilot-perf/bench-100-rows-<frames>.log``). Each run parses the
file with ``can.LogReader`` (the anchor: reading only) and then replays it through the
runtime as ``rowpilot replay`` does (``LogSource`` + ``ReplayEngine``), moments apart.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import can

from firmware.config_schema import RuntimeConfig
from tools.benchmarks.replay_speed import make_recording
from tools.perf.measurement import Goal, Measurement
from tools.replay.log_input import LogSource
from tools.replay.replay_engine import ReplayEngine

FULL_FRAMES = 1_000_000
QUICK_FRAMES = 5_000
COMMAND = "rowpilot perf --only replay"


def recording(frames: int) -> Path:
    folder = Path(tempfile.gettempdir()) / "rowpilot-perf"
    folder.mkdir(exist_ok=True)
    path = folder / f"bench-100-rows-{frames}.log"  # the field of make_recording
    if not path.exists():
        partial = path.with_suffix(".partial")
        make_recording(partial, frames)
        partial.rename(path)
    return path


def _parse_seconds(path: Path) -> tuple[float, float, int]:
    """(parse wall s, recorded s, frames)."""
    started = time.perf_counter()
    first = last = 0.0
    count = 0
    for message in can.LogReader(str(path)):
        if count == 0:
            first = message.timestamp
        last = message.timestamp
        count += 1
    return time.perf_counter() - started, last - first, count


def measure(runs: int, quick: bool) -> list[Measurement]:
    path = recording(QUICK_FRAMES if quick else FULL_FRAMES)
    realtime: list[float] = []
    ratios: list[float] = []
    replay_seconds: list[float] = []
    parse_seconds: list[float] = []
    frames = 0
    recorded = 0.0
    for _ in range(runs):
        parse, recorded, frames = _parse_seconds(path)
        started = time.perf_counter()
        result = ReplayEngine(RuntimeConfig()).run(LogSource(path).frames())
        replay = time.perf_counter() - started
        if result.input_frames == 0 or result.cycles == 0:
            raise RuntimeError(f"{path}: the replay consumed nothing")
        realtime.append(recorded / replay)
        ratios.append(replay / parse)
        replay_seconds.append(replay)
        parse_seconds.append(parse)
    details: dict[str, float | str] = {"frames": float(frames), "recorded_s": recorded,
                                       "replay_s_best": min(replay_seconds),
                                       "logreader_s_best": min(parse_seconds)}
    return [
        Measurement("replay_x_realtime", tuple(realtime), "×", Goal("at_least", 200.0),
                    f"recorded time of a {frames:,}-frame bench recording", COMMAND, details),
        Measurement("replay_ratio_vs_logreader", tuple(ratios), "ratio", Goal("at_most", 4.0),
                    "`can.LogReader` parsing the same file", COMMAND, details),
    ]
