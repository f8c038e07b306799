"""``/patients``: thin routes over :mod:`backend.patients.service`; every access audited."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response, status
from sqlalchemy.orm import Session

from backend.api.deps import AdminUser, CurrentUser, LiveSessions, SessionDep, patient_for
from backend.api.json_body import StrictJsonRoute
from backend.assessments.service import confirm_range as confirm_measured_range
from backend.audit import audit
from backend.errors import NotFoundError
from backend.patients import service
from backend.patients.schemas import (
    CalibrationOut,
    MeasuredRangeOut,
    PatientCreate,
    PatientOut,
    PatientUpdate,
    PlanCreate,
    PlanOut,
    PlanUpdate,
    RangeOfMotionIn,
    RangeOfMotionOut,
    ResistanceOut,
    TherapistAssignment,
)
from backend.storage.models import (
    CalibrationRecord,
    RangeOfMotionRecord,
    User,
)
from hardware.calibration import FlexCalibration

router = APIRouter(prefix="/patients", tags=["patients"], route_class=StrictJsonRoute)


@router.get("", summary="Patients you may see, optionally filtered by code")
def list_patients(
    db: SessionDep,
    user: CurrentUser,
    q: Annotated[str | None, Query(max_length=32, description="part of the code")] = None,
) -> list[PatientOut]:
    patients = service.list_patients(db, user, q)
    db.commit()
    return [service.out(p) for p in patients]


@router.post("", status_code=status.HTTP_201_CREATED, summary="Add a patient")
def create_patient(db: SessionDep, user: CurrentUser, body: PatientCreate) -> PatientOut:
    patient = service.create(db, user, body)
    audit(db, user, "create", "patient", patient.id)
    db.commit()
    return service.out(patient)


@router.get("/{patient_id}", summary="One patient, with the newest range of motion and calibration")
def get_patient(db: SessionDep, user: CurrentUser, patient_id: int) -> PatientOut:
    patient = patient_for(db, user, patient_id, "read")
    db.commit()
    return service.out(patient)


@router.patch("/{patient_id}", summary="Change a patient's details")
def update_patient(
    db: SessionDep, user: CurrentUser, patient_id: int, body: PatientUpdate
) -> PatientOut:
    patient = patient_for(db, user, patient_id, "update")
    changed = service.update(db, user, patient, body)
    audit(db, user, "update", "patient", patient.id, ", ".join(changed))
    db.commit()
    return service.out(patient)


@router.delete(
    "/{patient_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Delete a patient and all their data (admin); not during their session",
    responses={409: {"description": "a live session is the patient's; the body names it"}},
)
def delete_patient(
    db: SessionDep, user: AdminUser, live: LiveSessions, patient_id: int
) -> Response:
    patient = patient_for(db, user, patient_id, "delete")
    service.delete(db, live, patient)
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.put("/{patient_id}/therapists", summary="Who may see the patient (admin)")
def assign_therapists(
    db: SessionDep, user: AdminUser, patient_id: int, body: TherapistAssignment
) -> PatientOut:
    patient = patient_for(db, user, patient_id, "update", detail="therapists")
    service.assign(db, patient, body.therapist_ids)
    db.commit()
    return service.out(patient)


@router.get(
    "/{patient_id}/range-of-motion", summary="Every range-of-motion measurement, oldest first"
)
def list_ranges(db: SessionDep, user: CurrentUser, patient_id: int) -> list[MeasuredRangeOut]:
    patient = patient_for(db, user, patient_id, "read", "range_of_motion")
    db.commit()
    return [MeasuredRangeOut.model_validate(r) for r in patient.ranges]


@router.post(
    "/{patient_id}/range-of-motion",
    status_code=status.HTTP_201_CREATED,
    summary="Record a measured range of motion (rad); sessions are limited to the newest",
)
def add_range(
    db: SessionDep, user: CurrentUser, patient_id: int, body: RangeOfMotionIn
) -> RangeOfMotionOut:
    patient = patient_for(db, user, patient_id, "create", "range_of_motion")
    rec = service.add_range_of_motion(patient, body, user)
    db.commit()
    return RangeOfMotionOut.model_validate(rec)


@router.post(
    "/{patient_id}/range-of-motion/{record_id}/confirm",
    summary="Confirm a range of motion a glove assessment measured: from now on sessions may "
    "be limited to it (the newest confirmed one)",
    responses={409: {"description": "confirmed already, or a finger has no value in it"}},
)
def confirm_range(
    db: SessionDep, user: CurrentUser, patient_id: int, record_id: int
) -> RangeOfMotionOut:
    patient = patient_for(
        db, user, patient_id, "update", "range_of_motion", f"confirm range of motion {record_id}"
    )
    record = service.stored_range(db, patient, record_id)
    confirm_measured_range(record, user)
    db.commit()
    return RangeOfMotionOut.model_validate(record)


@router.get(
    "/{patient_id}/resistance",
    summary="Every resistance index a glove assessment measured, oldest first (not a "
    "Modified Ashworth score)",
)
def list_resistance(db: SessionDep, user: CurrentUser, patient_id: int) -> list[ResistanceOut]:
    patient_for(db, user, patient_id, "read", "resistance_index")
    rows = service.resistance(db, patient_id)
    db.commit()
    return [ResistanceOut.model_validate(r) for r in rows]


@router.get("/{patient_id}/plans", summary="The patient's therapy plans, oldest first")
def list_plans(db: SessionDep, user: CurrentUser, patient_id: int) -> list[PlanOut]:
    patient_for(db, user, patient_id, "read", "plan")
    db.commit()
    return [PlanOut.model_validate(p) for p in service.plans(db, patient_id)]


@router.post(
    "/{patient_id}/plans",
    status_code=status.HTTP_201_CREATED,
    summary="Prescribe a therapy plan (bookings may refer to it)",
)
def add_plan(db: SessionDep, user: CurrentUser, patient_id: int, body: PlanCreate) -> PlanOut:
    patient = patient_for(db, user, patient_id, "create", "plan", body.title)
    plan = service.add_plan(db, patient, body)
    db.commit()
    return PlanOut.model_validate(plan)


@router.patch(
    "/{patient_id}/plans/{plan_id}",
    summary="Change a therapy plan: its name, parameters or sessions per week",
    description="Audited with what changed. The parameters are checked against the "
    "patient's newest range of motion, as a booking's are; bookings made from the plan "
    "before keep theirs.",
)
def update_plan(
    db: SessionDep, user: CurrentUser, patient_id: int, plan_id: int, body: PlanUpdate
) -> PlanOut:
    changed = sorted(body.model_dump(exclude_unset=True, exclude_none=True))
    detail = f"plan {plan_id}: {', '.join(changed) or 'nothing'}"
    patient = patient_for(db, user, patient_id, "update", "plan", detail)
    plan = service.stored_plan(db, patient_id, plan_id)
    service.update_plan(patient, plan, body)
    db.commit()
    return PlanOut.model_validate(plan)


@router.get("/{patient_id}/calibrations", summary="Every flex-sensor calibration, oldest first")
def list_calibrations(db: SessionDep, user: CurrentUser, patient_id: int) -> list[CalibrationOut]:
    patient = patient_for(db, user, patient_id, "read", "calibration")
    db.commit()
    return [CalibrationOut.model_validate(c) for c in patient.calibrations]


@router.post(
    "/{patient_id}/calibrations",
    status_code=status.HTTP_201_CREATED,
    summary="Record a flex-sensor calibration",
)
def add_calibration(
    db: SessionDep, user: CurrentUser, patient_id: int, body: FlexCalibration
) -> CalibrationOut:
    patient = patient_for(db, user, patient_id, "create", "calibration")
    rec = service.add_calibration(patient, body)
    db.commit()
    return CalibrationOut.model_validate(rec)


def _retract(
    db: Session,
    user: User,
    patient_id: int,
    record: RangeOfMotionRecord | CalibrationRecord | None,
    what: str,
    record_id: int,
) -> Response:
    """Delete a record entered in error (``None``: not one of the patient's); the audit row
    keeps what it said."""
    kept = "" if record is None else f": {service.describe(record)}"
    resource = "range_of_motion" if what == "range-of-motion" else "calibration"
    patient_for(db, user, patient_id, "delete", resource, f"{what} {record_id} retracted{kept}")
    if record is None:
        raise NotFoundError(f"{what} record", record_id)
    service.retract(db, record)
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.delete(
    "/{patient_id}/range-of-motion/{record_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Retract a range of motion entered in error (audited with its values); "
    "to correct one, retract it and record the right one",
)
def retract_range(db: SessionDep, user: CurrentUser, patient_id: int, record_id: int) -> Response:
    record = service.patient_record(db, RangeOfMotionRecord, patient_id, record_id)
    return _retract(db, user, patient_id, record, "range-of-motion", record_id)


@router.delete(
    "/{patient_id}/calibrations/{record_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Retract a calibration entered in error (audited with its values)",
)
def retract_calibration(
    db: SessionDep, user: CurrentUser, patient_id: int, record_id: int
) -> Response:
    record = service.patient_record(db, CalibrationRecord, patient_id, record_id)
    return _retract(db, user, patient_id, record, "calibration", record_id)
