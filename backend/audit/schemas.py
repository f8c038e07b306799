"""What the audit log's API gives."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field

AuditAction = Literal["read", "create", "update", "delete", "denied", "login"]
"""The actions :func:`backend.audit.audit` is called with."""


class AuditEntryOut(BaseModel):
    id: int
    at: datetime
    user_id: int | None = Field(description="None once the account is deleted")
    username: str = Field(description="who, as the account was named then; '-' for nobody")
    action: AuditAction
    resource: str = Field(examples=["patient", "session", "report"])
    patient_id: int | None
    patient_code: str | None = Field(description="None for no patient, or a deleted one")
    detail: str


class AuditPage(BaseModel):
    """One page of the entries that match, newest first."""

    total: int = Field(description="how many entries match now, older pages included")
    limit: int
    entries: list[AuditEntryOut]
    next_before_id: int | None = Field(
        description="the `before_id` of the next (older) page; None on the last page"
    )
