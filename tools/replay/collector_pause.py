"""The cyclic garbage collector held off for the length of a batch replay.

A replay keeps one record per controller frame, sent and recorded (about 950,000 for a
million-frame log). They are named tuples, and the collector only untracks exact tuples,
so every record stays tracked and each full collection walks all of them again: 0.43 s of
a 12.3 s replay in 8 full collections, 0.5 s with the young ones. The replay makes no
reference cycles of its own (the runtime allocates nothing per cycle; frames and records
are acyclic), so nothing waits for the collector; whatever a run leaves is collected once
the collector is back on. Reference counting frees everything as usual meanwhile.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def collector_paused() -> Iterator[None]:
    """Disable the cyclic collector inside the block; restore it as it was after."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
