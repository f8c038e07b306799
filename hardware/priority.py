"""Real-time scheduling for the threads that must not wait behind a busy computer: the
control loop (``hardware.loop``) and, below it, the emergency stop's line
(``backend.sessions.stop_line``)."""

from __future__ import annotations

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
