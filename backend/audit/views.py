"""``/audit``: the audit log for admins, newest first, filtered by who, which patient,
what and when; paged as JSON, or every match as CSV. Reading it is itself audited."""

from __future__ import annotations

import csv
import io
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response
from pydantic import AwareDatetime

from backend.api.deps import AdminUser, SessionDep
from backend.api.json_body import StrictJsonRoute
from backend.audit import audit, service
from backend.audit.schemas import AuditAction, AuditEntryOut, AuditPage
from backend.errors import InvalidFieldError

router = APIRouter(prefix="/audit", tags=["audit"], route_class=StrictJsonRoute)

CSV_MAX_ROWS = 100_000
"""A CSV export holds at most this many entries (the newest): narrow the filter for more."""
CSV_COLUMNS = tuple(AuditEntryOut.model_fields)


FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
"""A text cell starting so is a formula to a spreadsheet (OWASP's CSV injection): a name
someone typed (a plan's title, an account's) must not run when an admin opens the file."""


def _cell(value: object) -> object:
    if value is None:
        return ""
    if isinstance(value, str) and value.startswith(FORMULA_STARTS):
        return "'" + value
    return value


def _csv(entries: list[AuditEntryOut]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for e in entries:
        row = e.model_dump(mode="json")
        writer.writerow([_cell(row[c]) for c in CSV_COLUMNS])
    return out.getvalue()


@router.get(
    "",
    response_model=AuditPage,
    responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}}},
    summary="The audit log (admin): who read or changed what, newest first",
    description="Filters combine; `since` is inclusive and `until` exclusive. `format=csv` "
    f"gives every matching entry (at most {CSV_MAX_ROWS:,}, the newest) as a download, "
    "ignoring `before_id` and `limit`.",
)
def list_audit(
    db: SessionDep,
    admin: AdminUser,
    username: Annotated[
        str | None, Query(max_length=64, description="who (the account's name, exact)")
    ] = None,
    patient_id: Annotated[int | None, Query(description="whose data")] = None,
    action: AuditAction | None = None,
    since: Annotated[AwareDatetime | None, Query(description="from (inclusive)")] = None,
    until: Annotated[AwareDatetime | None, Query(description="until (exclusive)")] = None,
    before_id: Annotated[
        int | None,
        Query(
            ge=1,
            description="only entries older than this one: the previous page's "
            "`next_before_id` (pages stay put while new entries come in)",
        ),
    ] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
    format_: Annotated[Literal["json", "csv"], Query(alias="format")] = "json",
) -> AuditPage | Response:
    if since is not None and until is not None and until <= since:
        raise InvalidFieldError("until", "must be after since", location="query")
    filters: service.Filters = (username, patient_id, action, since, until)
    total = service.count(db, filters)
    if format_ == "csv":
        entries = service.entries(db, filters, CSV_MAX_ROWS)
    else:  # one more: is there a next page?
        entries = service.entries(db, filters, limit + 1, before_id)
    more = format_ == "json" and len(entries) > limit
    entries = entries[: limit if format_ == "json" else None]
    shown = ", ".join(
        f"{k}={v}"
        for k, v in zip(
            ("username", "patient_id", "action", "since", "until"), filters, strict=True
        )
        if v is not None
    )
    audit(db, admin, "read", "audit_log", patient_id, f"{format_}: {shown or 'everything'}")
    db.commit()
    if format_ == "csv":
        return Response(
            _csv(entries),
            media_type="text/csv",
            headers={"Content-Disposition": 'attachment; filename="pamdash-audit-log.csv"'},
        )
    return AuditPage(
        total=total, limit=limit, entries=entries, next_before_id=entries[-1].id if more else None
    )
