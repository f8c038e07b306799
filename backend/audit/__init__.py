"""The audit log: who read or changed which patient's data, and when (IEC 62304 habit,
GDPR Art. 30). Entries are added to the caller's transaction and commit with it."""

from __future__ import annotations

from sqlalchemy.orm import Session

from backend.storage.models import AuditEntry, User


def audit_entry(
    user: User | None,
    action: str,
    resource: str,
    patient_id: int | None = None,
    detail: str = "",
) -> AuditEntry:
    """The row of an access: ``action`` is read, create, update, delete, denied or login."""
    return AuditEntry(
        user_id=None if user is None else user.id,
        username="-" if user is None else user.username,
        action=action,
        resource=resource,
        patient_id=patient_id,
        detail=detail,
    )


def audit(
    db: Session,
    user: User | None,
    action: str,
    resource: str,
    patient_id: int | None = None,
    detail: str = "",
) -> None:
    """Note an access in ``db``'s transaction (:func:`audit_entry`)."""
    db.add(audit_entry(user, action, resource, patient_id, detail))
