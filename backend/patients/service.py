"""Patient records, without HTTP."""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta
from typing import TypeVar

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.access import may_see
from backend.assessments.service import confirmed_range, patient_range
from backend.errors import ConflictError, InvalidFieldError
from backend.patients.schemas import (
    CalibrationOut,
    MeasuredRangeOut,
    PatientCreate,
    PatientOut,
    PatientUpdate,
    RangeOfMotionIn,
    RangeOfMotionOut,
)
from backend.storage.models import (
    CalibrationRecord,
    Patient,
    RangeOfMotionRecord,
    User,
    utcnow,
)
from hardware.calibration import FlexCalibration


def out(patient: Patient) -> PatientOut:
    rom = confirmed_range(patient)
    cal = patient.calibrations[-1] if patient.calibrations else None
    return PatientOut(
        id=patient.id,
        code=patient.code,
        affected_side=patient.affected_side,
        finger_lengths_mm=patient.finger_lengths_mm,
        notes=patient.notes,
        therapist_ids=sorted(t.id for t in patient.therapists),
        range_of_motion=None if rom is None else rom_out(rom),
        flexion_limit_rad=[float(x) for x in patient_range(patient)[0]],
        calibration=None if cal is None else calibration_out(cal),
        created_at=patient.created_at,
    )


_RangeOut = TypeVar("_RangeOut", RangeOfMotionOut, MeasuredRangeOut)


def rom_out(rec: RangeOfMotionRecord, as_: type[_RangeOut] = RangeOfMotionOut) -> _RangeOut:  # type: ignore[assignment]
    """The record as ``as_``: :class:`RangeOfMotionOut` for one with every finger's value (one
    entered or confirmed), :class:`MeasuredRangeOut` for any."""
    return as_(
        id=rec.id,
        measured_at=rec.measured_at,
        flexion_rad=rec.flexion_rad,
        extension_rad=rec.extension_rad,
        source=rec.source,
        confirmed_at=rec.confirmed_at,
        confirmed_by=None if rec.confirmed_by is None else rec.confirmed_by.full_name,
        run_id=rec.run_id,
    )


def calibration_out(rec: CalibrationRecord) -> CalibrationOut:
    return CalibrationOut(
        id=rec.id,
        recorded_at=rec.recorded_at,
        calibration=FlexCalibration.model_validate(rec.calibration),
    )


def _therapists(db: Session, ids: list[int]) -> list[User]:
    users = list(db.scalars(select(User).where(User.id.in_(ids))))
    found = {u.id for u in users}
    for i in ids:
        if i not in found:
            raise InvalidFieldError("therapist_ids", f"user {i} does not exist")
    for u in users:
        if u.role != "therapist":
            raise InvalidFieldError(
                "therapist_ids", f"user {u.id} ({u.username}) is not a therapist"
            )
    return users


def _unique_code(db: Session, user: User, code: str, patient_id: int | None = None) -> None:
    """409 if another patient has the code; naming that patient only to whom may see them."""
    other = db.scalar(select(Patient).where(Patient.code == code))
    if other is not None and other.id != patient_id:
        raise ConflictError(
            f"patient code {code!r} is taken",
            patient_id=other.id if may_see(db, user, other.id) else None,
        )


def create(db: Session, user: User, body: PatientCreate) -> Patient:
    _unique_code(db, user, body.code)
    ids = list(body.therapist_ids or [])
    if user.role == "therapist" and user.id not in ids:
        ids.append(user.id)  # a therapist never creates a patient they cannot see
    patient = Patient(
        code=body.code,
        affected_side=body.affected_side,
        finger_lengths_mm=body.finger_lengths_mm,
        notes=body.notes,
        therapists=_therapists(db, ids),
    )
    db.add(patient)
    db.flush()
    return patient


def update(db: Session, user: User, patient: Patient, body: PatientUpdate) -> list[str]:
    """Apply the fields given; their names."""
    changed = body.model_dump(exclude_none=True)
    if "code" in changed:
        _unique_code(db, user, changed["code"], patient.id)
    for name, value in changed.items():
        setattr(patient, name, value)
    return sorted(changed)


def assign(db: Session, patient: Patient, therapist_ids: list[int]) -> None:
    patient.therapists = _therapists(db, therapist_ids)


ROM_CLOCK_SLACK = timedelta(minutes=5)
"""How far in the future a measurement's time may be: the clocks of a tablet and the server."""


def record_time(at: datetime | None, field: str) -> datetime:
    """When a measurement was taken, in UTC: ``at``, or now when it is ``None``.

    Raises:
        InvalidFieldError: naming ``field``: a time in the future (beyond the clocks' slack), or
            one that has no UTC equivalent the databases can store.
    """
    now = utcnow()
    try:
        when = now if at is None else at.astimezone(UTC)
    except OverflowError:  # year 1 at UTC+14, year 9999 at UTC-12: no such time in UTC
        raise InvalidFieldError(field, "is outside the years a time can be stored for") from None
    if when > now + ROM_CLOCK_SLACK:
        raise InvalidFieldError(field, "is in the future")
    return when


def add_range_of_motion(patient: Patient, body: RangeOfMotionIn) -> RangeOfMotionRecord:
    """Append a measurement; ``body.measured_at`` defaults to now.

    Raises:
        InvalidFieldError: a time in the future, or before the newest stored measurement (the
            newest is the one sessions are limited to, so it must be the latest taken).
    """
    measured_at = record_time(body.measured_at, "measured_at")
    if patient.ranges and measured_at < patient.ranges[-1].measured_at:
        newest = patient.ranges[-1].measured_at.isoformat(timespec="minutes")
        raise InvalidFieldError(
            "measured_at",
            f"is before the newest stored measurement ({newest} UTC); sessions are limited "
            "to the newest, so an older one cannot be added after it",
        )
    rec = RangeOfMotionRecord(
        flexion_rad=body.flexion_rad,
        extension_rad=body.extension_rad,
        source=body.source,
        measured_at=measured_at,
    )
    patient.ranges.append(rec)
    return rec


def add_calibration(patient: Patient, body: FlexCalibration) -> CalibrationRecord:
    rec = CalibrationRecord(calibration=body.model_dump(mode="json"))
    patient.calibrations.append(rec)
    return rec


def describe(record: RangeOfMotionRecord | CalibrationRecord) -> str:
    """What a record says, for the audit row of its retraction."""
    if isinstance(record, RangeOfMotionRecord):
        return (
            f"measured {record.measured_at.isoformat()} by {record.source!r}, "
            f"flexion_rad {record.flexion_rad}, extension_rad {record.extension_rad}"
        )
    return f"recorded {record.recorded_at.isoformat()}, {json.dumps(record.calibration)}"
