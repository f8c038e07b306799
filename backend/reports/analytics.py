"""The numbers the reports show beside their words: trends per finger (early sessions
against late ones), sessions per week, and the paper's Table 3 pooled over many sessions.
Plain computations over the records of :mod:`backend.reports.history`, no drawing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import date, datetime, timedelta

from backend.reports.history import SessionRecord, TherapyHistory, mean_known
from backend.sessions.schemas import FingerStatisticOut
from pamcore.parameters import FINGERS

TREND_SESSIONS = 3
"""Trends compare the mean of the first sessions with the mean of the last ones (at most
this many each), so that one unusual session does not make a trend."""


@dataclass(frozen=True)
class FingerTrend:
    """One finger's reached flexion and RMSE, early sessions against late ones, rad."""

    finger: str
    early_reached_rad: float | None
    late_reached_rad: float | None
    early_rmse_rad: float | None
    late_rmse_rad: float | None

    @property
    def reached_change_rad(self) -> float | None:
        if self.early_reached_rad is None or self.late_reached_rad is None:
            return None
        return self.late_reached_rad - self.early_reached_rad

    @property
    def rmse_change_rad(self) -> float | None:
        if self.early_rmse_rad is None or self.late_rmse_rad is None:
            return None
        return self.late_rmse_rad - self.early_rmse_rad


def trend_sessions(n: int) -> int:
    """How many sessions at each end a trend averages over (0: no trend)."""
    return 0 if n < 2 else min(TREND_SESSIONS, n // 2)


def finger_trends(sessions: Sequence[SessionRecord]) -> list[FingerTrend]:
    """Per finger, the mean over the first and over the last :func:`trend_sessions`
    sessions that moved it."""
    trends = []
    for finger in FINGERS:
        moved = [s for s in sessions if finger in s.fingers and s.result(finger) is not None]
        k = trend_sessions(len(moved))
        early, late = moved[:k], moved[len(moved) - k :] if k else []

        def mean_of(group: list[SessionRecord], attr: str, finger: str = finger) -> float | None:
            return mean_known([getattr(s.result(finger), attr) for s in group])

        trends.append(
            FingerTrend(
                finger,
                mean_of(early, "reached_flexion_rad"),
                mean_of(late, "reached_flexion_rad"),
                mean_of(early, "rmse_rad"),
                mean_of(late, "rmse_rad"),
            )
        )
    return trends


def _weeks(first: date, last: date) -> list[date]:
    monday = first - timedelta(days=first.weekday())
    weeks = []
    while monday <= last:
        weeks.append(monday)
        monday += timedelta(days=7)
    return weeks


def weekly_sessions(history: TherapyHistory) -> tuple[list[date], list[int], list[int], list[int]]:
    """The weeks of ``history.window`` (each by its Monday, in the window's time zone) and,
    per week, the bookings that start in it, the sessions started in it, and how many of
    those completed."""
    tz = history.window.tz
    weeks = _weeks(history.window.first_day, history.window.last_day)
    index = {w: i for i, w in enumerate(weeks)}

    def week_of(at: datetime) -> int | None:
        day = at.astimezone(tz).date()
        return index.get(day - timedelta(days=day.weekday()))

    scheduled, held, completed = [0] * len(weeks), [0] * len(weeks), [0] * len(weeks)
    for b in history.scheduled:
        if (i := week_of(b.starts_at)) is not None:
            scheduled[i] += 1
    for s in history.sessions:
        if (i := week_of(s.started_at)) is not None:
            held[i] += 1
            completed[i] += s.status == "completed"
    return weeks, scheduled, held, completed


def pooled_statistics(sessions: Sequence[SessionRecord]) -> list[FingerStatisticOut]:
    """Table 3 over many sessions, per finger: the largest max error, and the mean and RMS
    error over all their samples (each session weighted by its samples)."""
    pooled = []
    for finger in FINGERS:
        rs = [
            r
            for s in sessions
            if finger in s.fingers
            and (r := s.result(finger)) is not None
            and r.samples > 0
            and r.rmse_rad is not None
            and r.mean_error_rad is not None
        ]
        n = sum(r.samples for r in rs)
        if not n:
            pooled.append(
                FingerStatisticOut(
                    finger=finger,
                    samples=0,
                    max_error_rad=None,
                    mean_error_rad=None,
                    rmse_rad=None,
                    reached_flexion_rad=None,
                    repetitions=0,
                )
            )
            continue
        pooled.append(
            FingerStatisticOut(
                finger=finger,
                samples=n,
                max_error_rad=max(r.max_error_rad or 0.0 for r in rs),
                mean_error_rad=sum((r.mean_error_rad or 0.0) * r.samples for r in rs) / n,
                rmse_rad=math.sqrt(sum((r.rmse_rad or 0.0) ** 2 * r.samples for r in rs) / n),
                reached_flexion_rad=max(
                    (r.reached_flexion_rad for r in rs if r.reached_flexion_rad is not None),
                    default=None,
                ),
                repetitions=sum(r.repetitions for r in rs),
            )
        )
    return pooled
