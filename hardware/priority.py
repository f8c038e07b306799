"""Real-time habits for the processes that must not wait behind a busy computer: the
control loop (``hardware.loop``) and, below it, the emergency stop's line
(``backend.sessions.stop_line``). Real-time scheduling keeps other programs from
delaying them; a settled heap keeps their own garbage collector from doing so."""

from __future__ import annotations

import gc
import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

log = logging.getLogger(__name__)

REALTIME_PRIORITY = 50
"""SCHED_FIFO priority of the control loop's process."""


@contextmanager
def realtime_priority(priority: int = REALTIME_PRIORITY) -> Iterator[bool]:
    """SCHED_FIFO at ``priority`` for the calling thread while inside, if permitted (root
    or CAP_SYS_NICE); the previous policy is restored on exit, so nothing started
    afterwards from this thread inherits it. Threads started inside inherit it."""
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, PermissionError, OSError):
        log.info("real-time scheduling not permitted; running at normal priority")
        yield False
        return
    try:
        yield True
    finally:
        os.sched_setscheduler(0, before[0], before[1])


def settle_heap() -> None:
    """Collect what start-up left behind, then put every object that survived out of the
    cyclic garbage collector's reach (``gc.freeze``), once a process has built what it
    keeps for its life.

    A full collection walks every live object while holding the GIL: in a loop process
    (numpy, numba, scipy imported: ~110,000 objects) it took 45 ms on an idle machine of
    this project's CI, and 125 ms in a first session after numba's compile, against the
    watchdog's 50 ms (``loop_stalled``); with the server's imports (~180,000 objects)
    170 ms, during which no telemetry stream is served. Frozen, a collection walks only
    what was made since."""
    gc.collect()
    gc.freeze()
