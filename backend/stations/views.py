"""``/stations``: list and status for everyone logged in; changes by an admin."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, status
from pydantic import BaseModel, ConfigDict, Field, field_validator
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.access import may_see
from backend.api.deps import AdminUser, CurrentUser, LiveSessions, SessionDep
from backend.api.json_body import StrictJsonRoute
from backend.audit import audit
from backend.errors import ConflictError, NotFoundError
from backend.sessions.service import SessionRegistry
from backend.storage.models import Patient, Station, User
from hardware.config import load_driver_config
from hardware.errors import DriverConfigError

router = APIRouter(prefix="/stations", tags=["stations"], route_class=StrictJsonRoute)

_IN = ConfigDict(extra="forbid")
Driver = Annotated[
    dict[str, Any],
    Field(
        examples=[{"type": "simulated", "seed": 0}],
        description="a driver configuration (docs/architecture.md): simulated, serial or nidaq",
    ),
]


def _valid_driver(value: dict[str, Any]) -> dict[str, Any]:
    try:
        return load_driver_config(value).model_dump(mode="json")
    except DriverConfigError as exc:
        raise ValueError(str(exc)) from None


class StationCreate(BaseModel):
    model_config = _IN

    name: Annotated[str, Field(min_length=1, max_length=64, examples=["Room 2, bed A"])]
    location: Annotated[str, Field(max_length=128)] = ""
    driver: Driver = Field(default_factory=lambda: {"type": "simulated"})

    _driver = field_validator("driver")(_valid_driver)


class StationUpdate(BaseModel):
    model_config = _IN

    name: Annotated[str, Field(min_length=1, max_length=64)] | None = None
    location: Annotated[str, Field(max_length=128)] | None = None
    driver: Driver | None = None
    active: bool | None = None

    @field_validator("driver")
    @classmethod
    def _driver(cls, value: dict[str, Any] | None) -> dict[str, Any] | None:
        return None if value is None else _valid_driver(value)


BUSY = "busy"


class StationOut(BaseModel):
    id: int
    name: str
    location: str
    driver_type: str
    active: bool
    run_id: int | None = Field(
        description="the session running on it, if any (and if it is one of your patients')"
    )
    run_status: str | None = Field(
        description=f"its status; {BUSY!r} for another therapist's patient's session"
    )
    viewers: int
    hand_view_path: str = Field(description="the 3D hand, to embed in an iframe")


def _out(live: SessionRegistry, db: Session, user: User, st: Station) -> StationOut:
    runner = live.on_station(st.id)
    run_id, run_status = (None, None) if runner is None else (runner.run_id, runner.status)
    if runner is not None:
        present = db.get(Patient, runner.patient_id) is not None
        if not may_see(db, user, runner.patient_id if present else None):
            run_id, run_status = None, BUSY  # another therapist's session: only that one runs
    return StationOut(
        id=st.id,
        name=st.name,
        location=st.location,
        driver_type=str(st.driver.get("type")),
        active=st.active,
        run_id=run_id,
        run_status=run_status,
        viewers=0 if runner is None else runner.telemetry.viewers,
        hand_view_path=f"/api/v1/stations/{st.id}/view/",
    )


@router.get("", summary="Every station and what runs on it")
def list_stations(live: LiveSessions, db: SessionDep, user: CurrentUser) -> list[StationOut]:
    return [_out(live, db, user, s) for s in db.scalars(select(Station).order_by(Station.name))]


@router.get("/{station_id}", summary="One station's status")
def get_station(
    live: LiveSessions, db: SessionDep, user: CurrentUser, station_id: int
) -> StationOut:
    st = db.get(Station, station_id)
    if st is None:
        raise NotFoundError("station", station_id)
    return _out(live, db, user, st)


@router.post("", status_code=status.HTTP_201_CREATED, summary="Add a station (admin)")
def create_station(
    live: LiveSessions, db: SessionDep, admin: AdminUser, body: StationCreate
) -> StationOut:
    if db.scalar(select(Station).where(Station.name == body.name)) is not None:
        raise ConflictError(f"a station is called {body.name!r} already")
    st = Station(name=body.name, location=body.location, driver=body.driver)
    db.add(st)
    db.flush()
    audit(db, admin, "create", "station", detail=body.name)
    db.commit()
    return _out(live, db, admin, st)


@router.patch(
    "/{station_id}",
    summary="Change a station (admin); not while a session runs on it",
    responses={409: {"description": "a live session runs on it; the body names it"}},
)
def update_station(
    db: SessionDep,
    admin: AdminUser,
    live: LiveSessions,
    station_id: int,
    body: StationUpdate,
) -> StationOut:
    st = db.get(Station, station_id)
    if st is None:
        raise NotFoundError("station", station_id)
    live.refuse_while_live(db, "station_id", station_id, f"station {station_id}")
    changed = body.model_dump(exclude_none=True)
    if "name" in changed:
        other = db.scalar(select(Station).where(Station.name == changed["name"]))
        if other is not None and other.id != st.id:
            raise ConflictError(f"a station is called {changed['name']!r} already")
    for name, value in changed.items():
        setattr(st, name, value)
    audit(db, admin, "update", "station", detail=f"{st.name}: {', '.join(sorted(changed))}")
    db.commit()
    return _out(live, db, admin, st)
