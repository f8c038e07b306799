"""Reports and exports: a session's PDF; a patient's progress PDF, statistics (CSV or
JSON) and FHIR Bundle over a window of days. Thin routes over the services; each goes
through :func:`~backend.api.deps.patient_for`, so access is checked and audited like any
other read of patient data. Downloads are attachments with a file name that says whose,
what and when. A session's samples are exported by ``GET /sessions/{id}/samples``.
"""

from __future__ import annotations

import re
from datetime import UTC, date, tzinfo
from typing import Annotated, Any, Literal
from zoneinfo import ZoneInfo

from fastapi import APIRouter, Query, Response
from sqlalchemy.orm import Session

from backend.api.deps import CurrentUser, EngineDep, SessionDep, SettingsDep, patient_for, run_for
from backend.api.json_body import StrictJsonRoute
from backend.errors import InvalidFieldError
from backend.reports import exports, fhir, pdf
from backend.reports.history import (
    Window,
    WindowError,
    load_angles,
    patient_record,
    report_window,
    session_record,
    therapy_history,
)
from backend.reports.schemas import StatisticRow, StatisticsExport
from backend.storage.models import Patient, User

router = APIRouter(tags=["reports"], route_class=StrictJsonRoute)


class PdfResponse(Response):
    media_type = "application/pdf"


class FhirResponse(Response):
    media_type = fhir.MEDIA_TYPE


Day = Annotated[
    date | None,
    Query(description="a calendar day in `tz`, included (ISO 8601: 2026-12-14)"),
]
Zone = Annotated[
    str,
    Query(
        max_length=64,
        examples=["Europe/Berlin"],
        description="IANA time zone the days are counted and times shown in",
    ),
]
_WINDOW_DOC = (
    " `start` and `end` are calendar days in `tz`, both included; by default from the "
    "patient's first session to today."
)


def _zone(name: str) -> tzinfo:
    if name == "UTC":
        return UTC
    try:
        return ZoneInfo(name)
    except (KeyError, ValueError, OSError):
        raise InvalidFieldError(
            "tz", f"unknown time zone {name!r}; use an IANA name", location="query"
        ) from None


def _attachment(name: str) -> dict[str, str]:
    return {"Content-Disposition": f'attachment; filename="{name}"'}


def _code(patient: Patient) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", patient.code)


def _patient_in_window(
    db: Session,
    user: User,
    patient_id: int,
    start: date | None,
    end: date | None,
    zone: tzinfo,
    what: str,
) -> tuple[Patient, Window]:
    """The patient, if the user may see them (audited, naming the window), and the window.
    A window that makes no sense is refused only after the access check."""
    window: Window | None = None
    problem = ""
    try:
        window = report_window(db, patient_id, start, end, zone)
    except WindowError as exc:
        problem = str(exc)
    days = "" if window is None else f", {window.first_day}..{window.last_day}"
    patient = patient_for(db, user, patient_id, "read", "report", f"{what}{days}")
    if window is None:
        raise InvalidFieldError("start", problem, location="query")
    return patient, window


def _span(window: Window) -> str:
    return f"{window.first_day:%Y-%m-%d}-to-{window.last_day:%Y-%m-%d}"


PDF_RESPONSE: dict[int | str, dict[str, Any]] = {
    200: {"content": {"application/pdf": {}}, "description": "the report, as a PDF download"}
}


@router.get(
    "/sessions/{run_id}/report.pdf",
    response_class=PdfResponse,
    responses=PDF_RESPONSE,
    summary="A session's report (PDF): settings, Table 3 statistics, plots, safety events",
)
def session_report(
    engine: EngineDep, db: SessionDep, user: CurrentUser, run_id: int, tz: Zone = "UTC"
) -> PdfResponse:
    zone = _zone(tz)
    run, patient = run_for(db, user, run_id, "read", "report", f"session {run_id}: report.pdf")
    record, who = session_record(db, run), patient_record(patient)
    db.commit()
    body = pdf.session_report(record, who, load_angles(engine, run_id), zone)
    day = record.started_at.astimezone(zone).date()
    name = f"pamdash-{_code(patient)}-session-{run_id}-{day:%Y-%m-%d}.pdf"
    return PdfResponse(body, headers=_attachment(name))


@router.get(
    "/patients/{patient_id}/report.pdf",
    response_class=PdfResponse,
    responses=PDF_RESPONSE,
    summary="A patient's progress report (PDF) over a window of days",
    description="Adherence, reached flexion and tracking error per finger over time, Table 3 "
    "over the window, the latest session's plot, assessments, the clinical scales entered "
    "(a trend and a row per assessment), safety events and a plain-language summary. A "
    "window without sessions gives a report that says so." + _WINDOW_DOC,
)
def progress_report(
    engine: EngineDep,
    db: SessionDep,
    user: CurrentUser,
    patient_id: int,
    start: Day = None,
    end: Day = None,
    tz: Zone = "UTC",
) -> PdfResponse:
    zone = _zone(tz)
    patient, window = _patient_in_window(
        db, user, patient_id, start, end, zone, "progress report.pdf"
    )
    history = therapy_history(db, patient, window)
    db.commit()
    ended = history.ended_sessions
    latest = load_angles(engine, ended[-1].id) if ended else None
    body = pdf.progress_report(history, latest)
    name = f"pamdash-{_code(patient)}-progress-{_span(window)}.pdf"
    return PdfResponse(body, headers=_attachment(name))


@router.get(
    "/patients/{patient_id}/statistics",
    response_model=StatisticsExport,
    responses={200: {"content": {"text/csv": {}}}},
    summary="Per-finger statistics of each session (JSON, or CSV with units), rad",
    description="One row per session and finger, oldest first; sessions still running have "
    "no rows yet." + _WINDOW_DOC,
)
def statistics(
    response: Response,
    db: SessionDep,
    user: CurrentUser,
    patient_id: int,
    format_: Annotated[Literal["json", "csv"], Query(alias="format")] = "json",
    start: Day = None,
    end: Day = None,
    tz: Zone = "UTC",
) -> StatisticsExport | Response:
    zone = _zone(tz)
    patient, window = _patient_in_window(
        db, user, patient_id, start, end, zone, f"statistics ({format_})"
    )
    history = therapy_history(db, patient, window)
    db.commit()
    rows = exports.statistic_rows(history)
    name = f"pamdash-{_code(patient)}-statistics-{_span(window)}.{format_}"
    if format_ == "csv":
        return Response(
            exports.statistics_csv(rows), media_type="text/csv", headers=_attachment(name)
        )
    response.headers.update(_attachment(name))
    return StatisticsExport(
        patient_id=patient.id,
        patient_code=patient.code,
        first_day=window.first_day,
        last_day=window.last_day,
        time_zone=str(zone),
        units=exports.STATISTIC_UNITS,
        rows=[StatisticRow.model_validate(row) for row in rows],
    )


@router.get(
    "/patients/{patient_id}/fhir",
    response_class=FhirResponse,
    responses={
        200: {
            "content": {fhir.MEDIA_TYPE: {"schema": {"type": "object"}}},
            "description": "a FHIR R4 Bundle (docs/fhir.md)",
        }
    },
    summary="A patient's therapy as a FHIR R4 Bundle: Patient, Procedures, Observations "
    "(sessions, assessments, clinical scales)",
    description="`type=collection` (default) to file, `type=transaction` to post to a FHIR "
    "server (conditional updates on the identifiers, so sending twice does not duplicate)."
    + _WINDOW_DOC,
)
def fhir_bundle(
    settings: SettingsDep,
    db: SessionDep,
    user: CurrentUser,
    patient_id: int,
    bundle_type: Annotated[Literal["collection", "transaction"], Query(alias="type")] = (
        "collection"
    ),
    start: Day = None,
    end: Day = None,
    tz: Zone = "UTC",
) -> FhirResponse:
    zone = _zone(tz)
    patient, window = _patient_in_window(
        db, user, patient_id, start, end, zone, f"FHIR bundle ({bundle_type})"
    )
    history = therapy_history(db, patient, window)
    db.commit()
    base = settings.fhir_system_base
    bundle = fhir.therapy_bundle(history, base, transaction=bundle_type == "transaction")
    name = f"pamdash-{_code(patient)}-fhir-{_span(window)}.json"
    return FhirResponse(
        fhir.bundle_json(bundle),
        media_type=f"{fhir.MEDIA_TYPE}; fhirVersion={fhir.FHIR_VERSION}",
        headers=_attachment(name),
    )
