"""Validated decode of a perception frame vs cantools' ``decode_message``, side by side.

One run is ``tools.benchmarks.frame_decode.run``: every case takes turns in each round and
keeps its best time per frame, so load on the machine hits them alike. The figure is
``receive_frame`` (frame type, DLC, E2E CRC, signal ranges, counter) over cantools' plain
decode of the same payloads.
"""

from __future__ import annotations

from tools.benchmarks.frame_decode import run
from tools.perf.measurement import Goal, Measurement

VALIDATED = "receive_frame (frame type, DLC, CRC, ranges, counter)"
ANCHOR = "cantools decode_message"


def measure(runs: int, quick: bool) -> list[Measurement]:
    frames, rounds = (320, 2) if quick else (20_000, 5)
    ratios: list[float] = []
    validated: list[float] = []
    anchor: list[float] = []
    for _ in range(runs):
        results = run(frames, rounds)
        validated.append(results[VALIDATED])
        anchor.append(results[ANCHOR])
        ratios.append(results[VALIDATED] / results[ANCHOR])
    return [Measurement(
        "decode_ratio_vs_cantools", tuple(ratios), "ratio", Goal("at_most", 1.5),
        "cantools `decode_message` of the same PERCEPTION_LEFT_LINE payloads",
        "rowpilot perf --only decode",
        {"validated_us_best": min(validated), "cantools_us_best": min(anchor)})]
