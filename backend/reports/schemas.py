"""What the exports API gives back as JSON (the CSV has the same columns)."""

from __future__ import annotations

from datetime import date, datetime

from pydantic import BaseModel, Field

from backend.sessions.schemas import Finger


class StatisticRow(BaseModel):
    """One finger over one session; angles rad (the names say so), times UTC."""

    session_id: int
    started_at_utc: datetime
    ended_at_utc: datetime | None
    status: str
    mode: str
    controller: str
    finger: Finger
    exercised: bool = Field(description="whether the session moved this finger")
    samples: int = Field(description="valid samples (100 Hz) the statistics are over")
    max_error_rad: float | None
    mean_error_rad: float | None
    rmse_rad: float | None
    reached_flexion_rad: float | None
    repetitions: int
    planned_repetitions: int | None
    peak_rad: float | None
    period_s: float | None
    duration_s: float | None = Field(description="wall time, start-up and pauses included, s")
    active_s: float | None = Field(description="time the glove was tracking, s")


class StatisticsExport(BaseModel):
    """A patient's per-finger statistics across the sessions of a window of days."""

    patient_id: int
    patient_code: str
    first_day: date
    last_day: date
    time_zone: str = Field(description="the zone the days are counted in")
    units: dict[str, str] = Field(description="each column's unit or meaning")
    rows: list[StatisticRow]
