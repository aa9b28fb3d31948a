"""Real-time process options: SCHED_FIFO, mlockall, a frozen garbage collector.

Each option that the process is not allowed (no CAP_SYS_NICE, RLIMIT_MEMLOCK, not Linux)
is reported once as a warning and the runtime carries on without it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import os

from firmware.config_schema import RealtimeConfig

log = logging.getLogger("rowpilot.realtime")

MCL_CURRENT = 1
MCL_FUTURE = 2


def apply_scheduling(config: RealtimeConfig) -> list[str]:
    """Apply SCHED_FIFO and mlockall; return the options that could not be applied."""
    refused: list[str] = []
    if config.sched_fifo_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(config.sched_fifo_priority))
            log.info("SCHED_FIFO priority %d", config.sched_fifo_priority)
        except (OSError, AttributeError) as error:
            refused.append("sched_fifo_priority")
            log.warning("SCHED_FIFO priority %d not allowed (%s); running with the default "
                        "scheduler", config.sched_fifo_priority, error)
    if config.mlockall:
        library = ctypes.util.find_library("c")
        result = -1
        errno = 0
        if library:
            libc = ctypes.CDLL(library, use_errno=True)
            result = libc.mlockall(MCL_CURRENT | MCL_FUTURE)
            errno = ctypes.get_errno()
        if result != 0:
            refused.append("mlockall")
            log.warning("mlockall not allowed (%s); memory may be paged out",
                        os.strerror(errno) if errno else "no libc")
        else:
            log.info("memory locked (mlockall)")
    return refused


def freeze_garbage_collector(config: RealtimeConfig) -> bool:
    """After start-up: move every object to the permanent generation and stop collecting.

    The hot path allocates nothing that survives a cycle, so reference counting frees all
    of it; a collector pass would only add unpredictable pauses.

    Only the young generations are collected first (the start-up's recent garbage, 1-4 ms).
    A full collection found about 50 more objects (8 KB) of import-time garbage in the old
    generation and cost 12-50 ms of start-up before READY on the 2-core machine; that
    garbage stays frozen instead.
    """
    if not config.freeze_gc:
        return False
    gc.collect(1)
    gc.freeze()
    gc.disable()
    log.info("garbage collector frozen (%d objects) and disabled", gc.get_freeze_count())
    return True
