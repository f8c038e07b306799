"""Who may see which patient: one rule, used by every list, read, command and stream.

Admins see every patient; a therapist sees the patients assigned to them
(``patient_assignment``). A list filters by :func:`only_visible`, one record is checked
by :func:`may_see` (a live session's patient by :func:`may_see_live`), and a long-lived
stream (live telemetry, the 3D hand) by :func:`stream_access`, which also audits; all go
through :func:`visible_patients`.
"""

from __future__ import annotations

from typing import Any, Literal, TypeVar

from sqlalchemy import ColumnElement, Select, exists, select
from sqlalchemy.orm import Session

from backend.audit import audit
from backend.storage.models import Patient, PatientAssignment, User

S = TypeVar("S", bound=Select[Any])


def visible_patients(user: User) -> Select[int] | None:
    """The ids of the patients ``user`` may see, as a subquery; ``None``: all of them."""
    if user.role == "admin":
        return None
    return select(PatientAssignment.patient_id).where(PatientAssignment.user_id == user.id)


def only_visible(stmt: S, patient_id: ColumnElement[Any] | Any, user: User) -> S:
    """``stmt`` restricted to rows whose ``patient_id`` column is a patient ``user`` may see."""
    ids = visible_patients(user)
    return stmt if ids is None else stmt.where(patient_id.in_(ids))


def may_see(db: Session, user: User, patient_id: int | None) -> bool:
    """Whether ``user`` may see patient ``patient_id`` (``None``, a patient gone from the
    database: admins only)."""
    ids = visible_patients(user)
    if ids is None:
        return True
    if patient_id is None:
        return False
    return bool(db.scalar(select(exists(ids.where(PatientAssignment.patient_id == patient_id)))))


def may_see_live(db: Session, user: User, patient_id: int) -> bool:
    """Whether ``user`` may see the patient of a live session, who may have gone from the
    database since it started (then admins only)."""
    present = db.get(Patient, patient_id) is not None
    return may_see(db, user, patient_id if present else None)


StreamAccess = Literal["allowed", "logged_out", "no_patient", "forbidden"]


def stream_access(
    db: Session,
    user: User | None,
    patient_id: int | None,
    resource: str,
    detail: str,
    audit_allowed: bool = True,
) -> StreamAccess:
    """May the logged-in ``user`` (``None``: nobody) open a stream about ``patient_id``
    (``None``: no such patient)? A refusal is audited as ``denied``, an access as ``read``
    when ``audit_allowed``."""
    if user is None:
        return "logged_out"
    if patient_id is None:
        return "no_patient"
    allowed = may_see(db, user, patient_id)
    if not allowed or audit_allowed:
        audit(db, user, "read" if allowed else "denied", resource, patient_id, detail)
        db.commit()
    return "allowed" if allowed else "forbidden"
