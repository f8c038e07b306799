"""``/patients/{id}/takes``, ``/takes/{id}``, ``/mirror/sources``: takes for mirror mode."""

from __future__ import annotations

import asyncio
import time
from typing import Annotated, Any, Literal

from fastapi import APIRouter, File, Form, HTTPException, Response, UploadFile, status

from backend.api.deps import AdminUser, CurrentUser, LiveSessions, SessionDep, patient_for
from backend.api.json_body import StrictJsonRoute
from backend.audit import audit
from backend.errors import ConflictError, InvalidFieldError
from backend.mirror import service
from backend.mirror.schemas import (
    LslStreamOut,
    MarkerSetOut,
    SourcesOut,
    TakeOut,
    TakePreview,
    TakeRecording,
)
from backend.stations.service import active_station_ids
from backend.storage.models import TakeRecord
from backend.storage.rows import stored
from hardware.errors import HardwareError
from hardware.takes import (
    LSL_ANGLE_CHANNELS,
    LSL_MARKER_CHANNELS,
    MAX_TAKE_BYTES,
    LslAngleSource,
    TakeError,
    TakeRecorder,
)

router = APIRouter(tags=["mirror"], route_class=StrictJsonRoute)

REFUSED: dict[int | str, dict[str, Any]] = {
    400: {"description": "the file or stream is refused; the sentence says why"}
}


def _refuse(message: str) -> HTTPException:
    return HTTPException(status.HTTP_400_BAD_REQUEST, message)


def _take(db: SessionDep, user: CurrentUser, take_id: int, action: str) -> TakeRecord:
    rec = stored(db, TakeRecord, take_id, "take")
    patient_for(db, user, rec.patient_id, action, "take", f"take {take_id}")
    return rec


@router.post(
    "/patients/{patient_id}/takes",
    status_code=status.HTTP_201_CREATED,
    responses={**REFUSED, 413: {"description": "larger than 50 MB"}},
    max_body_size=MAX_TAKE_BYTES + 1_000_000,  # the file and the form around it
    summary="Upload a take: C3D, marker CSV or angle CSV",
)
async def upload_take(
    db: SessionDep,
    user: CurrentUser,
    patient_id: int,
    file: Annotated[UploadFile, File(description="at most 50 MB")],
    name: Annotated[str | None, Form(max_length=128)] = None,
    format_: Annotated[
        Literal["c3d", "marker-csv", "angle-csv"] | None, Form(alias="format")
    ] = None,
    marker_set: Annotated[
        str,
        Form(
            max_length=64,
            description="the marker names of C3D and marker CSV files: a "
            "shipped set or one an admin uploaded (GET /marker-sets)",
        ),
    ] = "paper",
) -> TakeOut:
    patient_for(db, user, patient_id, "create", "take")
    try:
        markers = service.marker_set_named(db, marker_set)
    except service.MarkerSetError as exc:
        db.rollback()
        raise InvalidFieldError("marker_set", str(exc)) from None
    data = await file.read(MAX_TAKE_BYTES + 1)
    filename = file.filename or "upload"
    if len(data) > MAX_TAKE_BYTES:
        raise _refuse(f"{filename!r} is larger than {MAX_TAKE_BYTES // 1_000_000} MB")
    try:
        take = await asyncio.to_thread(service.import_take, data, filename, format_, markers)
    except TakeError as exc:
        db.rollback()  # the access was audited above; nothing else is stored
        raise _refuse(str(exc)) from None
    rec = service.store(db, user, patient_id, name or filename, take)
    db.commit()
    return TakeOut.model_validate(rec)


@router.post(
    "/patients/{patient_id}/takes/record",
    status_code=status.HTTP_201_CREATED,
    responses=REFUSED,
    summary="Record a live LSL stream into a take",
)
def record_take(db: SessionDep, user: CurrentUser, patient_id: int, body: TakeRecording) -> TakeOut:
    patient_for(db, user, patient_id, "create", "take")
    db.commit()
    if body.lsl_name is None and body.lsl_type is None:
        raise _refuse("give lsl_name or lsl_type: the stream to record")
    try:
        source = LslAngleSource(name=body.lsl_name, stream_type=body.lsl_type)
    except HardwareError as exc:
        raise _refuse(str(exc)) from None
    recorder = TakeRecorder(source=f"LSL {source.stream_name}")
    try:
        end = time.monotonic() + body.duration_s
        while time.monotonic() < end:
            recorder.pull_from(source)
            time.sleep(0.02)
    except HardwareError as exc:
        raise _refuse(str(exc)) from None
    finally:
        source.close()
    try:
        take = recorder.take()
    except (TakeError, ValueError) as exc:
        raise _refuse(f"nothing usable was recorded: {exc}") from None
    rec = service.store(db, user, patient_id, body.name, take)
    db.commit()
    return TakeOut.model_validate(rec)


@router.get("/patients/{patient_id}/takes", summary="The patient's takes, newest first")
def list_takes(db: SessionDep, user: CurrentUser, patient_id: int) -> list[TakeOut]:
    patient_for(db, user, patient_id, "read", "take")
    db.commit()
    return [TakeOut.model_validate(r) for r in service.takes(db, patient_id)]


@router.get("/takes/{take_id}", summary="One take, with its angles thinned for a preview")
def get_take(db: SessionDep, user: CurrentUser, take_id: int) -> TakePreview:
    rec = _take(db, user, take_id, "read")
    db.commit()
    return service.preview(rec)


@router.delete(
    "/takes/{take_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Delete a take; not while a session plays it",
    responses={409: {"description": "a live session plays the take; the body names it"}},
)
def delete_take(db: SessionDep, user: CurrentUser, live: LiveSessions, take_id: int) -> Response:
    rec = _take(db, user, take_id, "delete")
    service.delete_take(db, live, rec)
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get("/marker-sets", summary="Marker sets a take may be uploaded with")
def list_marker_sets(db: SessionDep, user: CurrentUser) -> list[MarkerSetOut]:
    return service.marker_sets(db)


MARKER_SET_BYTES = 64_000


@router.post(
    "/marker-sets",
    status_code=status.HTTP_201_CREATED,
    summary="Upload a lab's marker set (TOML, docs/mirror.md); admins only",
)
async def upload_marker_set(
    db: SessionDep,
    user: AdminUser,
    name: Annotated[str, Form(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9 ._-]+$")],
    file: Annotated[UploadFile, File(description="a TOML file, at most 64 kB")],
) -> MarkerSetOut:
    data = await file.read(MARKER_SET_BYTES + 1)
    filename = file.filename or "upload.toml"
    if len(data) > MARKER_SET_BYTES:
        raise InvalidFieldError(
            "file", f"{filename!r} is larger than {MARKER_SET_BYTES // 1000} kB"
        )
    try:
        markers = service.parse_marker_set(data, filename)
    except service.MarkerSetError as exc:
        raise InvalidFieldError("file", str(exc)) from None
    try:
        rec = service.store_marker_set(db, user, name, markers)
    except service.MarkerSetError as exc:
        raise ConflictError(str(exc), name=name) from None
    audit(db, user, "create", "marker_set", detail=name)
    db.commit()
    return MarkerSetOut(name=rec.name, shipped=False, markers=list(markers.names))


@router.get("/mirror/sources", summary="Live sources a mirror session could use now")
def sources(live: LiveSessions, db: SessionDep, user: CurrentUser) -> SourcesOut:
    import pylsl  # type: ignore[import-untyped]  # noqa: PLC0415  (loads liblsl)

    streams = [
        LslStreamOut(
            name=i.name(),
            type=i.type(),
            channels=i.channel_count(),
            rate_hz=i.nominal_srate(),
            usable=i.channel_count() in (LSL_ANGLE_CHANNELS, LSL_MARKER_CHANNELS),
        )
        for i in pylsl.resolve_streams(wait_time=0.5)
    ]
    idle = [s for s in active_station_ids(db) if live.on_station(s) is None]
    return SourcesOut(lsl_streams=streams, glove_stations=idle)
