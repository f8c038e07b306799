"""``/patients/{id}/scales``: thin routes over :mod:`backend.scales.service`. Access goes
through :func:`~backend.api.deps.patient_for`, as for all patient data: checked (a
therapist sees only their patients) and audited, reads and changes alike."""

from __future__ import annotations

from typing import Annotated, TypeVar

from fastapi import APIRouter, Query, Response, status
from sqlalchemy.orm import Session

from backend.api.deps import CurrentUser, SessionDep, patient_for
from backend.api.json_body import StrictJsonRoute
from backend.errors import NotFoundError
from backend.patients.schemas import RECORD_TEXT_PATTERN
from backend.patients.service import patient_record, retract
from backend.scales import service
from backend.scales.definitions import ScaleName
from backend.scales.schemas import (
    AratIn,
    AratOut,
    AshworthIn,
    AshworthOut,
    BoxAndBlockIn,
    BoxAndBlockOut,
    FuglMeyerIn,
    FuglMeyerOut,
    ScaleOut,
)
from backend.storage.models import ClinicalScaleRecord, User

router = APIRouter(prefix="/patients", tags=["clinical scales"], route_class=StrictJsonRoute)
RESOURCE = "clinical_scale"
Out = TypeVar("Out", FuglMeyerOut, AratOut, BoxAndBlockOut, AshworthOut)


@router.get(
    "/{patient_id}/scales", summary="The patient's clinical scales, oldest assessment first"
)
def list_scales(
    db: SessionDep,
    user: CurrentUser,
    patient_id: int,
    scale: Annotated[ScaleName | None, Query(description="only this scale")] = None,
) -> list[ScaleOut]:
    patient_for(db, user, patient_id, "read", RESOURCE, scale or "")
    db.commit()
    return service.out(db, service.records(db, patient_id, scale))


def _enter(db: Session, user: User, patient_id: int, body: service.ScaleIn, kind: type[Out]) -> Out:
    scale = service.SCALE_OF[type(body)]
    patient = patient_for(db, user, patient_id, "create", RESOURCE, scale)
    record = service.enter(db, user, patient, body)
    db.commit()
    (entered,) = service.out(db, [record])
    assert isinstance(entered, kind)
    return entered


@router.post(
    "/{patient_id}/scales/fugl-meyer",
    status_code=status.HTTP_201_CREATED,
    summary="Enter a Fugl-Meyer assessment: the wrist (5 items) and hand (7 items) parts",
)
def enter_fugl_meyer(
    db: SessionDep, user: CurrentUser, patient_id: int, body: FuglMeyerIn
) -> FuglMeyerOut:
    return _enter(db, user, patient_id, body, FuglMeyerOut)


@router.post(
    "/{patient_id}/scales/arat",
    status_code=status.HTTP_201_CREATED,
    summary="Enter an Action Research Arm Test total (0-57)",
)
def enter_arat(db: SessionDep, user: CurrentUser, patient_id: int, body: AratIn) -> AratOut:
    return _enter(db, user, patient_id, body, AratOut)


@router.post(
    "/{patient_id}/scales/box-and-block",
    status_code=status.HTTP_201_CREATED,
    summary="Enter a Box and Block Test: blocks moved in 60 s by each hand",
)
def enter_box_and_block(
    db: SessionDep, user: CurrentUser, patient_id: int, body: BoxAndBlockIn
) -> BoxAndBlockOut:
    return _enter(db, user, patient_id, body, BoxAndBlockOut)


@router.post(
    "/{patient_id}/scales/modified-ashworth",
    status_code=status.HTTP_201_CREATED,
    summary="Enter Modified Ashworth grades of the finger flexors (0, 1, 1+, 2, 3, 4)",
)
def enter_modified_ashworth(
    db: SessionDep, user: CurrentUser, patient_id: int, body: AshworthIn
) -> AshworthOut:
    return _enter(db, user, patient_id, body, AshworthOut)


@router.delete(
    "/{patient_id}/scales/{record_id:int}",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Retract a scale entered in error, saying why (audited with its scores); "
    "to correct one, retract it and enter the right one",
)
def retract_scale(
    db: SessionDep,
    user: CurrentUser,
    patient_id: int,
    record_id: int,
    reason: Annotated[
        str,
        Query(
            min_length=3,
            max_length=500,
            pattern=RECORD_TEXT_PATTERN,
            description="why it is retracted (kept in the audit log)",
        ),
    ],
) -> Response:
    record = patient_record(db, ClinicalScaleRecord, patient_id, record_id)
    said = "" if record is None else f": {service.describe(record)}"
    detail = f"scale {record_id} retracted, reason {reason!r}{said}"
    patient_for(db, user, patient_id, "delete", RESOURCE, detail)
    if record is None:
        raise NotFoundError("clinical scale record", record_id)
    retract(db, record)
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)
