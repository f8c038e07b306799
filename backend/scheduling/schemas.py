"""What the scheduling API takes and gives."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import AwareDatetime, BaseModel, ConfigDict, Field, model_validator

from backend.sessions.schemas import ModeParameters

_IN = ConfigDict(extra="forbid", allow_inf_nan=False)

MAX_SLOT_S = 4 * 3600


def check_slot(starts_at: datetime | None, ends_at: datetime | None) -> None:
    """Raises ValueError if the slot ends before it starts or lasts more than 4 hours."""
    if starts_at is not None and ends_at is not None:
        length = (ends_at - starts_at).total_seconds()
        if length <= 0:
            raise ValueError("ends_at must be after starts_at")
        if length > MAX_SLOT_S:
            raise ValueError("a booking lasts at most 4 hours")


class BookingCreate(BaseModel):
    model_config = _IN

    patient_id: int
    station_id: int
    starts_at: Annotated[AwareDatetime, Field(examples=["2026-12-15T09:00:00+01:00"])]
    ends_at: Annotated[AwareDatetime, Field(examples=["2026-12-15T09:30:00+01:00"])]
    parameters: ModeParameters

    @model_validator(mode="after")
    def _slot(self) -> BookingCreate:
        check_slot(self.starts_at, self.ends_at)
        return self


class BookingUpdate(BaseModel):
    """Reschedule: a new time and/or station; the parameters may change too."""

    model_config = _IN

    starts_at: AwareDatetime | None = None
    ends_at: AwareDatetime | None = None
    station_id: int | None = None
    parameters: ModeParameters | None = None

    @model_validator(mode="after")
    def _slot(self) -> BookingUpdate:
        check_slot(self.starts_at, self.ends_at)
        return self


BookingStatus = Literal["booked", "cancelled", "started"]


class BookingOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    patient_id: int
    station_id: int
    starts_at: datetime
    ends_at: datetime
    mode: str
    parameters: dict[str, object]
    status: BookingStatus
