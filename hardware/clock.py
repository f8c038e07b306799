"""Clocks for the control loop: the machine's monotonic clock; a virtual one for tests and
benchmarks; a paced one for a simulated glove run faster than real time."""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod

SPIN_S = 0.0002
"""Sleep until this long before a deadline, then spin: sleep() alone overshoots by ~0.1 ms."""


class Clock(ABC):
    """Seconds on a monotonic time line."""

    @abstractmethod
    def now(self) -> float:
        """The current time, s."""

    @abstractmethod
    def sleep_until(self, deadline_s: float) -> None:
        """Return at ``deadline_s`` (or at once if it has passed)."""


class MonotonicClock(Clock):
    """``time.perf_counter``: real time, for the glove and the server."""

    def now(self) -> float:
        return time.perf_counter()

    def sleep_until(self, deadline_s: float) -> None:
        remaining = deadline_s - time.perf_counter()
        if remaining > SPIN_S:
            time.sleep(remaining - SPIN_S)
        while time.perf_counter() < deadline_s:
            pass


class VirtualClock(Clock):
    """A clock that jumps to each deadline: a control loop runs as fast as the CPU goes."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._now = start_s
        self._lock = threading.Lock()

    def now(self) -> float:
        with self._lock:
            return self._now

    def sleep_until(self, deadline_s: float) -> None:
        with self._lock:
            self._now = max(self._now, deadline_s)

    def advance(self, seconds: float) -> None:
        """Move time forward by ``seconds``."""
        with self._lock:
            self._now += seconds


class PacedClock(VirtualClock):
    """A simulated glove's own time, at most ``speed`` times as fast as the wall clock.

    Like :class:`VirtualClock` it jumps to each deadline, so a loop on it is never late
    and the twin advances by whole periods whatever the computer does; like
    :class:`MonotonicClock` it waits, while it would otherwise run ahead of ``speed``
    times the wall clock's pace, so a server can stream and record every sample. On a
    busy computer it falls behind that pace instead of missing deadlines."""

    def __init__(self, speed: float, start_s: float = 0.0) -> None:
        if not speed >= 1.0:
            raise ValueError(f"speed must be at least 1 (real time), not {speed}")
        super().__init__(start_s)
        self.speed = speed
        self._wall_origin = time.perf_counter()
        self._origin = start_s

    def sleep_until(self, deadline_s: float) -> None:
        wall = self._wall_origin + (deadline_s - self._origin) / self.speed
        remaining = wall - time.perf_counter()
        if remaining > 0.0:
            time.sleep(remaining)
        elif remaining < 0.0:
            # Behind the pace (a busy computer): it starts again from here rather than
            # rushing the periods through to catch up.
            self._wall_origin, self._origin = time.perf_counter(), deadline_s
        super().sleep_until(deadline_s)
