"""Clinical scales of a patient, without HTTP: enter one, read them back, retract one."""

from __future__ import annotations

from pydantic import TypeAdapter
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.patients.service import record_time
from backend.scales.definitions import fugl_meyer_totals
from backend.scales.schemas import (
    AratIn,
    AshworthIn,
    BoxAndBlockIn,
    FuglMeyerIn,
    ScaleOut,
)
from backend.storage.models import ClinicalScaleRecord, Patient, User

ScaleIn = FuglMeyerIn | AratIn | BoxAndBlockIn | AshworthIn
SCALE_OF: dict[type[ScaleIn], str] = {
    FuglMeyerIn: "fugl-meyer",
    AratIn: "arat",
    BoxAndBlockIn: "box-and-block",
    AshworthIn: "modified-ashworth",
}
_OUT: TypeAdapter[ScaleOut] = TypeAdapter(ScaleOut)


def enter(db: Session, user: User, patient: Patient, body: ScaleIn) -> ClinicalScaleRecord:
    """Store one assessment, all of it or (on a refusal) nothing: the body is validated
    whole before anything is added."""
    record = ClinicalScaleRecord(
        patient_id=patient.id,
        scale=SCALE_OF[type(body)],
        assessed_at=record_time(body.assessed_at, "assessed_at"),
        scores=body.model_dump(mode="json", exclude={"assessed_at", "notes"}),
        notes=body.notes,
        entered_by_id=user.id,
    )
    db.add(record)
    db.flush()
    return record


def records(db: Session, patient_id: int, scale: str | None = None) -> list[ClinicalScaleRecord]:
    """The patient's entries, oldest assessment first; of one scale if ``scale``."""
    stmt = select(ClinicalScaleRecord).where(ClinicalScaleRecord.patient_id == patient_id)
    if scale is not None:
        stmt = stmt.where(ClinicalScaleRecord.scale == scale)
    return list(db.scalars(stmt.order_by(ClinicalScaleRecord.assessed_at, ClinicalScaleRecord.id)))


def out(db: Session, recs: list[ClinicalScaleRecord]) -> list[ScaleOut]:
    """The entries as the API gives them, with who entered each (one query for all)."""
    ids = {r.entered_by_id for r in recs if r.entered_by_id is not None}
    names = dict(db.execute(select(User.id, User.full_name).where(User.id.in_(ids))).all())
    return [
        _OUT.validate_python(
            {
                **r.scores,
                **(fugl_meyer_totals(r.scores) if r.scale == "fugl-meyer" else {}),
                "scale": r.scale,
                "id": r.id,
                "patient_id": r.patient_id,
                "assessed_at": r.assessed_at,
                "notes": r.notes,
                "entered_by": names.get(r.entered_by_id or -1),
                "entered_at": r.entered_at,
            }
        )
        for r in recs
    ]


def describe(record: ClinicalScaleRecord) -> str:
    """What an entry said, for the audit row of its retraction."""
    return f"{record.scale} assessed {record.assessed_at.isoformat()}, scores {record.scores}"
