"""Patient records, without HTTP: the patients a user may see, their details and
therapists, ranges of motion, calibrations, resistance indices and therapy plans."""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta
from typing import TypeVar

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.access import may_see, only_visible
from backend.assessments.service import confirmed_range, patient_range
from backend.audit import audit
from backend.errors import ConflictError, InvalidFieldError, NotFoundError
from backend.patients.schemas import (
    CalibrationOut,
    PatientCreate,
    PatientOut,
    PatientUpdate,
    PlanCreate,
    PlanUpdate,
    RangeOfMotionIn,
    RangeOfMotionOut,
)
from backend.sessions.service import SessionRegistry, refuse_beyond_range
from backend.storage.models import (
    CalibrationRecord,
    ClinicalScaleRecord,
    Patient,
    RangeOfMotionRecord,
    ResistanceRecord,
    TherapyPlan,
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
        range_of_motion=None if rom is None else RangeOfMotionOut.model_validate(rom),
        flexion_limit_rad=[float(x) for x in patient_range(patient)[0]],
        calibration=None if cal is None else CalibrationOut.model_validate(cal),
        created_at=patient.created_at,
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


def list_patients(db: Session, user: User, code_part: str | None) -> list[Patient]:
    """The patients ``user`` may see, by code, those whose code contains ``code_part``
    only (when given); each listing audited."""
    stmt = only_visible(select(Patient).order_by(Patient.code), Patient.id, user)
    if code_part:
        stmt = stmt.where(Patient.code.contains(code_part, autoescape=True))
    patients = list(db.scalars(stmt))
    for p in patients:
        audit(db, user, "read", "patient", p.id, "listed")
    return patients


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


def delete(db: Session, live: SessionRegistry, patient: Patient) -> None:
    """Delete the patient and all their data.

    Raises:
        ConflictError: a live session is the patient's.
    """
    live.refuse_while_live(db, "patient_id", patient.id, f"patient {patient.id}")
    db.delete(patient)


Retractable = RangeOfMotionRecord | CalibrationRecord | ClinicalScaleRecord
"""A patient's record that may be retracted, if entered in error."""
_Record = TypeVar(
    "_Record", RangeOfMotionRecord, CalibrationRecord, ClinicalScaleRecord, TherapyPlan
)


def patient_record(
    db: Session, kind: type[_Record], patient_id: int, record_id: int
) -> _Record | None:
    """The patient's record ``record_id`` of ``kind``; ``None`` if there is none (or it is
    another patient's)."""
    record = db.get(kind, record_id)
    return record if record is not None and record.patient_id == patient_id else None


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


def add_range_of_motion(patient: Patient, body: RangeOfMotionIn, user: User) -> RangeOfMotionRecord:
    """Append a measurement ``user`` entered, and so confirmed; ``body.measured_at``
    defaults to now.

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
        confirmed_by_id=user.id,  # entered by a person: confirmed by them
    )
    patient.ranges.append(rec)
    return rec


def stored_range(db: Session, patient: Patient, record_id: int) -> RangeOfMotionRecord:
    """The patient's range-of-motion record ``record_id``.

    Raises:
        NotFoundError: no such record of this patient.
    """
    record = patient_record(db, RangeOfMotionRecord, patient.id, record_id)
    if record is None:
        raise NotFoundError("range of motion", record_id)
    return record


def resistance(db: Session, patient_id: int) -> list[ResistanceRecord]:
    """Every resistance index a glove assessment measured of the patient, oldest first."""
    stmt = select(ResistanceRecord).where(ResistanceRecord.patient_id == patient_id)
    return list(db.scalars(stmt.order_by(ResistanceRecord.measured_at, ResistanceRecord.id)))


def plans(db: Session, patient_id: int) -> list[TherapyPlan]:
    """The patient's therapy plans, oldest first."""
    stmt = select(TherapyPlan).where(TherapyPlan.patient_id == patient_id)
    return list(db.scalars(stmt.order_by(TherapyPlan.id)))


def stored_plan(db: Session, patient_id: int, plan_id: int) -> TherapyPlan:
    """The patient's plan ``plan_id``.

    Raises:
        NotFoundError: no such plan of this patient.
    """
    plan = patient_record(db, TherapyPlan, patient_id, plan_id)
    if plan is None:
        raise NotFoundError("plan", plan_id)
    return plan


def add_plan(db: Session, patient: Patient, body: PlanCreate) -> TherapyPlan:
    """A new therapy plan of the patient.

    Raises:
        InvalidFieldError: a peak beyond the patient's newest range.
    """
    refuse_beyond_range(patient, body.parameters)
    plan = TherapyPlan(
        patient_id=patient.id,
        title=body.title,
        mode=body.parameters.mode,
        parameters=body.parameters.model_dump(mode="json"),
        sessions_per_week=body.sessions_per_week,
    )
    db.add(plan)
    return plan


def update_plan(patient: Patient, plan: TherapyPlan, body: PlanUpdate) -> None:
    """Apply the plan's changes given.

    Raises:
        InvalidFieldError: a peak beyond the patient's newest range.
    """
    if body.title is not None:
        plan.title = body.title
    if body.sessions_per_week is not None:
        plan.sessions_per_week = body.sessions_per_week
    if body.parameters is not None:
        refuse_beyond_range(patient, body.parameters)
        plan.mode = body.parameters.mode
        plan.parameters = body.parameters.model_dump(mode="json")


def add_calibration(patient: Patient, body: FlexCalibration) -> CalibrationRecord:
    rec = CalibrationRecord(calibration=body.model_dump(mode="json"))
    patient.calibrations.append(rec)
    return rec


def retract(db: Session, record: Retractable) -> None:
    """Delete a record entered in error; the caller's audit row keeps what it said."""
    db.delete(record)


def describe(record: RangeOfMotionRecord | CalibrationRecord) -> str:
    """What a record says, for the audit row of its retraction."""
    if isinstance(record, RangeOfMotionRecord):
        return (
            f"measured {record.measured_at.isoformat()} by {record.source!r}, "
            f"flexion_rad {record.flexion_rad}, extension_rad {record.extension_rad}"
        )
    return f"recorded {record.recorded_at.isoformat()}, {json.dumps(record.calibration)}"
