"""Reading the audit log, without HTTP: entries newest first, filtered by who, which
patient, what and when."""

from __future__ import annotations

from typing import Any, TypeVar, cast

from pydantic import AwareDatetime
from sqlalchemy import Select, func, select
from sqlalchemy.orm import Session

from backend.audit.schemas import AuditAction, AuditEntryOut
from backend.storage.models import AuditEntry, Patient

Filters = tuple[
    str | None, int | None, AuditAction | None, AwareDatetime | None, AwareDatetime | None
]
"""username, patient_id, action, since (inclusive), until (exclusive); ``None``: any."""

Query_ = TypeVar("Query_", bound=Select[*tuple[Any, ...]])


def _filtered(
    stmt: Query_,
    username: str | None,
    patient_id: int | None,
    action: AuditAction | None,
    since: AwareDatetime | None,
    until: AwareDatetime | None,
) -> Query_:
    if username is not None:
        stmt = stmt.where(AuditEntry.username == username)
    if patient_id is not None:
        stmt = stmt.where(AuditEntry.patient_id == patient_id)
    if action is not None:
        stmt = stmt.where(AuditEntry.action == action)
    if since is not None:
        stmt = stmt.where(AuditEntry.at >= since)
    if until is not None:
        stmt = stmt.where(AuditEntry.at < until)
    return stmt


def _out(entry: AuditEntry, code: str | None) -> AuditEntryOut:
    return AuditEntryOut(
        id=entry.id,
        at=entry.at,
        user_id=entry.user_id,
        username=entry.username,
        action=cast(AuditAction, entry.action),  # written only by audit()'s callers
        resource=entry.resource,
        patient_id=entry.patient_id,
        patient_code=code,
        detail=entry.detail,
    )


def count(db: Session, filters: Filters) -> int:
    """How many entries match."""
    return db.scalar(_filtered(select(func.count(AuditEntry.id)), *filters)) or 0


def entries(
    db: Session, filters: Filters, limit: int, before_id: int | None = None
) -> list[AuditEntryOut]:
    """At most ``limit`` matching entries, newest first, older than ``before_id`` if given."""
    stmt = _filtered(
        select(AuditEntry, Patient.code).outerjoin(Patient, Patient.id == AuditEntry.patient_id),
        *filters,
    ).order_by(AuditEntry.id.desc())
    if before_id is not None:
        stmt = stmt.where(AuditEntry.id < before_id)
    return [_out(entry, code) for entry, code in db.execute(stmt.limit(limit)).all()]
