"""Bookings, without HTTP: creation, rescheduling and cancellation, refusing clashes.

Two bookings clash when they overlap in time (``[starts_at, ends_at)``) and share
a station or a patient; cancelled ones never clash. The check and the write
happen in one transaction with the station's and patient's rows locked
(``SELECT … FOR UPDATE`` on PostgreSQL; SQLite serialises writers anyway), so
two clerks booking the same slot at once cannot both succeed. A booking's peak must be
within the patient's newest range of motion when it is made (and again at start).
"""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import or_, select
from sqlalchemy.orm import Session

from backend.api.access import may_see, only_visible
from backend.audit import audit
from backend.errors import ConflictError, InvalidFieldError, NotFoundError
from backend.scheduling.schemas import BookingCreate, BookingOut, BookingUpdate, check_slot
from backend.sessions.schemas import ModeParameters
from backend.sessions.service import refuse_beyond_range
from backend.storage.models import Booking, Patient, Station, User
from backend.storage.rows import stored


def list_bookings(
    db: Session,
    user: User,
    start: datetime | None,
    end: datetime | None,
    patient_id: int | None,
    station_id: int | None,
    include_cancelled: bool,
) -> list[Booking]:
    """The bookings ``user`` may see overlapping ``[start, end)`` (open where ``None``), by
    start time, at most 1000; each listing audited."""
    stmt = select(Booking).order_by(Booking.starts_at)
    if start is not None:
        stmt = stmt.where(Booking.ends_at > start)
    if end is not None:
        stmt = stmt.where(Booking.starts_at < end)
    if patient_id is not None:
        stmt = stmt.where(Booking.patient_id == patient_id)
    if station_id is not None:
        stmt = stmt.where(Booking.station_id == station_id)
    if not include_cancelled:
        stmt = stmt.where(Booking.status != "cancelled")
    stmt = only_visible(stmt, Booking.patient_id, user)
    bookings = list(db.scalars(stmt.limit(1000)))
    for b in bookings:
        audit(db, user, "read", "booking", b.patient_id, f"booking {b.id}")
    return bookings


def _lock(db: Session, patient_id: int, station_id: int) -> None:
    if db.scalar(select(Station.id).where(Station.id == station_id).with_for_update()) is None:
        raise NotFoundError("station", station_id)
    db.scalar(select(Patient.id).where(Patient.id == patient_id).with_for_update())


def find_clash(
    db: Session,
    patient_id: int,
    station_id: int,
    starts_at: datetime,
    ends_at: datetime,
    ignore_id: int | None = None,
) -> Booking | None:
    """The first live booking overlapping the slot on the station or for the patient."""
    stmt = (
        select(Booking)
        .where(Booking.status != "cancelled")
        .where(Booking.starts_at < ends_at, Booking.ends_at > starts_at)
        .where(or_(Booking.station_id == station_id, Booking.patient_id == patient_id))
        .order_by(Booking.starts_at)
    )
    if ignore_id is not None:
        stmt = stmt.where(Booking.id != ignore_id)
    return db.scalars(stmt).first()


def _refuse_clash(
    db: Session,
    user: User,
    patient_id: int,
    station_id: int,
    starts_at: datetime,
    ends_at: datetime,
    ignore_id: int | None = None,
) -> None:
    clash = find_clash(db, patient_id, station_id, starts_at, ends_at, ignore_id)
    if clash is not None:
        what = "station" if clash.station_id == station_id else "patient"
        if not may_see(
            db, user, clash.patient_id
        ):  # another therapist's: only that a booking exists
            raise ConflictError(
                f"the {what} is already booked at that time, by another therapist",
                clashing_booking=None,
            )
        raise ConflictError(
            f"the {what} is already booked at that time",
            clashing_booking=BookingOut.model_validate(clash).model_dump(mode="json"),
        )


def _refuse_beyond_range(db: Session, patient_id: int, params: ModeParameters) -> None:
    refuse_beyond_range(stored(db, Patient, patient_id, "patient"), params)


def create(db: Session, user: User, body: BookingCreate) -> Booking:
    _lock(db, body.patient_id, body.station_id)
    _refuse_beyond_range(db, body.patient_id, body.parameters)
    _refuse_clash(db, user, body.patient_id, body.station_id, body.starts_at, body.ends_at)
    booking = Booking(
        patient_id=body.patient_id,
        station_id=body.station_id,
        starts_at=body.starts_at,
        ends_at=body.ends_at,
        mode=body.parameters.mode,
        parameters=body.parameters.model_dump(mode="json"),
        created_by_id=user.id,
    )
    db.add(booking)
    db.flush()
    return booking


def reschedule(db: Session, user: User, booking: Booking, body: BookingUpdate) -> None:
    if booking.status != "booked":
        raise ConflictError(
            f"booking {booking.id} is {booking.status}; only a booked one can change",
            status=booking.status,
        )
    starts = body.starts_at or booking.starts_at
    ends = body.ends_at or booking.ends_at
    if body.ends_at is None and body.starts_at is not None:
        ends = starts + (booking.ends_at - booking.starts_at)  # keep the length
    try:
        check_slot(starts, ends)
    except ValueError as exc:  # the slot as it would be after the change: 422, as on create
        raise InvalidFieldError("ends_at", str(exc)) from None
    station = body.station_id or booking.station_id
    _lock(db, booking.patient_id, station)
    _refuse_clash(db, user, booking.patient_id, station, starts, ends, booking.id)
    booking.starts_at, booking.ends_at, booking.station_id = starts, ends, station
    if body.parameters is not None:
        _refuse_beyond_range(db, booking.patient_id, body.parameters)
        booking.mode = body.parameters.mode
        booking.parameters = body.parameters.model_dump(mode="json")


def cancel(booking: Booking) -> None:
    if booking.status != "booked":
        raise ConflictError(
            f"booking {booking.id} is {booking.status}; only a booked one can be cancelled",
            status=booking.status,
        )
    booking.status = "cancelled"
