"""``/stations``: list and status for everyone logged in; changes by an admin. Thin
routes over :mod:`backend.stations.service`."""

from __future__ import annotations

from fastapi import APIRouter, status

from backend.api.deps import AdminUser, CurrentUser, LiveSessions, SessionDep
from backend.api.json_body import StrictJsonRoute
from backend.stations import service
from backend.stations.schemas import StationCreate, StationOut, StationUpdate
from backend.storage.models import Station
from backend.storage.rows import stored

router = APIRouter(prefix="/stations", tags=["stations"], route_class=StrictJsonRoute)


@router.get("", summary="Every station and what runs on it")
def list_stations(live: LiveSessions, db: SessionDep, user: CurrentUser) -> list[StationOut]:
    return [service.out(live, db, user, s) for s in service.stations(db)]


@router.get("/{station_id}", summary="One station's status")
def get_station(
    live: LiveSessions, db: SessionDep, user: CurrentUser, station_id: int
) -> StationOut:
    return service.out(live, db, user, stored(db, Station, station_id, "station"))


@router.post("", status_code=status.HTTP_201_CREATED, summary="Add a station (admin)")
def create_station(
    live: LiveSessions, db: SessionDep, admin: AdminUser, body: StationCreate
) -> StationOut:
    st = service.create(db, admin, body)
    db.commit()
    return service.out(live, db, admin, st)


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
    st = service.update(db, admin, live, station_id, body)
    db.commit()
    return service.out(live, db, admin, st)
