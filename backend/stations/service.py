"""Glove stations, without HTTP: the list, one station, adding and changing one (names
unique; not while a session runs on it), and what each shows of its live session."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.access import may_see_live
from backend.audit import audit
from backend.errors import ConflictError
from backend.sessions.service import SessionRegistry
from backend.stations.schemas import BUSY, StationCreate, StationOut, StationUpdate
from backend.storage.models import Station, User
from backend.storage.rows import stored


def out(live: SessionRegistry, db: Session, user: User, st: Station) -> StationOut:
    """The station and its live session, which ``user`` sees only if it is one of their
    patients' (else only that one runs: :data:`BUSY`)."""
    runner = live.on_station(st.id)
    run_id, run_status = (None, None) if runner is None else (runner.run_id, runner.status)
    if runner is not None and not may_see_live(db, user, runner.patient_id):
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


def stations(db: Session) -> list[Station]:
    """Every station, by name."""
    return list(db.scalars(select(Station).order_by(Station.name)))


def active_station_ids(db: Session) -> list[int]:
    """The stations in service."""
    return list(db.scalars(select(Station.id).where(Station.active)))


def _refuse_taken_name(db: Session, name: str, station_id: int | None = None) -> None:
    other = db.scalar(select(Station).where(Station.name == name))
    if other is not None and other.id != station_id:
        raise ConflictError(f"a station is called {name!r} already")


def create(db: Session, admin: User, body: StationCreate) -> Station:
    """A new station, audited.

    Raises:
        ConflictError: the name is taken.
    """
    _refuse_taken_name(db, body.name)
    st = Station(name=body.name, location=body.location, driver=body.driver)
    db.add(st)
    db.flush()
    audit(db, admin, "create", "station", detail=body.name)
    return st


def update(
    db: Session, admin: User, live: SessionRegistry, station_id: int, body: StationUpdate
) -> Station:
    """The station with the fields given changed, audited with their names.

    Raises:
        NotFoundError: no such station. ConflictError: a live session runs on it, or the
            new name is taken.
    """
    st = stored(db, Station, station_id, "station")
    live.refuse_while_live(db, "station_id", station_id, f"station {station_id}")
    changed: dict[str, Any] = body.model_dump(exclude_none=True)
    if "name" in changed:
        _refuse_taken_name(db, changed["name"], st.id)
    for name, value in changed.items():
        setattr(st, name, value)
    audit(db, admin, "update", "station", detail=f"{st.name}: {', '.join(sorted(changed))}")
    return st
