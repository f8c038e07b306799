"""``/bookings``: the schedule per day, patient or station; book, reschedule, cancel."""

from __future__ import annotations

from datetime import UTC, date, datetime, time, timedelta
from typing import Annotated, Any

from fastapi import APIRouter, Query, status
from pydantic import AwareDatetime

from backend.api.deps import CurrentUser, LiveSessions, SessionDep, patient_for
from backend.api.json_body import StrictJsonRoute
from backend.scheduling import service
from backend.scheduling.schemas import BookingCreate, BookingOut, BookingUpdate
from backend.storage.models import Booking, User
from backend.storage.rows import stored

router = APIRouter(prefix="/bookings", tags=["scheduling"], route_class=StrictJsonRoute)

CLASH: dict[int | str, dict[str, Any]] = {
    409: {"description": "clashes with another booking, which the body shows"}
}


def _booking(db: SessionDep, user: User, booking_id: int, action: str) -> Booking:
    booking = stored(db, Booking, booking_id, "booking")
    patient_for(db, user, booking.patient_id, action, "booking", f"booking {booking_id}")
    return booking


@router.get("", summary="Bookings in a time window, by day, patient or station")
def list_bookings(
    db: SessionDep,
    user: CurrentUser,
    day: Annotated[date | None, Query(description="a whole day, UTC")] = None,
    start: Annotated[AwareDatetime | None, Query(description="from (inclusive)")] = None,
    end: Annotated[AwareDatetime | None, Query(description="until (exclusive)")] = None,
    patient_id: int | None = None,
    station_id: int | None = None,
    include_cancelled: bool = False,
) -> list[BookingOut]:
    if day is not None:
        start = datetime.combine(day, time(0), UTC)
        end = start + timedelta(days=1) if day < date.max else None  # nothing after 9999-12-31
    if patient_id is not None:
        patient_for(db, user, patient_id, "read", "booking", "schedule")
    bookings = service.list_bookings(
        db, user, start, end, patient_id, station_id, include_cancelled
    )
    db.commit()
    return [BookingOut.model_validate(b) for b in bookings]


@router.post("", status_code=status.HTTP_201_CREATED, responses=CLASH, summary="Book a session")
def create_booking(db: SessionDep, user: CurrentUser, body: BookingCreate) -> BookingOut:
    patient_for(db, user, body.patient_id, "create", "booking")
    booking = service.create(db, user, body)
    db.commit()
    return BookingOut.model_validate(booking)


@router.get("/{booking_id}", summary="One booking")
def get_booking(db: SessionDep, user: CurrentUser, booking_id: int) -> BookingOut:
    booking = _booking(db, user, booking_id, "read")
    db.commit()
    return BookingOut.model_validate(booking)


@router.patch(
    "/{booking_id}", responses=CLASH, summary="Reschedule: new time, station or parameters"
)
def reschedule_booking(
    db: SessionDep, user: CurrentUser, live: LiveSessions, booking_id: int, body: BookingUpdate
) -> BookingOut:
    booking = _booking(db, user, booking_id, "update")
    live.refuse_while_live(db, "booking_id", booking_id, f"booking {booking_id}")
    service.reschedule(db, user, booking, body)
    db.commit()
    return BookingOut.model_validate(booking)


@router.post(
    "/{booking_id}/cancel",
    responses={409: {"description": "not booked any more, or its session is live"}},
    summary="Cancel a booking (it stays on record)",
)
def cancel_booking(
    db: SessionDep, user: CurrentUser, live: LiveSessions, booking_id: int
) -> BookingOut:
    booking = _booking(db, user, booking_id, "update")
    live.refuse_while_live(db, "booking_id", booking_id, f"booking {booking_id}")
    service.cancel(booking)
    db.commit()
    return BookingOut.model_validate(booking)
