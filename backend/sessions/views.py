"""``/sessions``: start, pause, resume, stop, emergency stop, reset; statistics, events,
samples; and the live WebSocket. Routes are thin: the runner checks the transitions."""

from __future__ import annotations

import asyncio
import contextlib
import time
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Request, WebSocket, WebSocketDisconnect, status
from fastapi.responses import StreamingResponse
from sqlalchemy import Engine
from sqlalchemy.orm import Session

from backend.api.access import StreamAccess
from backend.api.deps import (
    CurrentUser,
    EngineDep,
    LiveChecksDep,
    LiveSessions,
    SessionDep,
    StopLaneDep,
    authenticate,
    patient_for,
    require_login,
    run_for,
    still_logged_in,
)
from backend.api.json_body import StrictJsonRoute
from backend.errors import ConflictError
from backend.reports.exports import sample_csv, sample_json
from backend.sessions import service
from backend.sessions.runner import SessionRunner
from backend.sessions.schemas import (
    ActiveRepetitionOut,
    FingerStatisticOut,
    HandModelOut,
    Reason,
    SafetyEventOut,
    SessionOut,
    SessionRecordIn,
    SessionRecordOut,
    SessionStart,
    StationCommandOut,
)
from backend.sessions.service import SessionRegistry, Verb
from backend.storage.models import Booking, SessionRun, User
from backend.storage.recorder import load_samples
from backend.storage.rows import stored
from pamcore.parameters import FINGERS

router = APIRouter(prefix="/sessions", tags=["sessions"], route_class=StrictJsonRoute)
station_router = APIRouter(prefix="/stations", tags=["sessions"], route_class=StrictJsonRoute)
"""The stop path by station: what a person beside a glove knows is the station."""

STATE: dict[int | str, dict[str, Any]] = {
    409: {"description": "not allowed in the session's current state, which the body gives"}
}


def out(run: SessionRun, runner: SessionRunner | None = None) -> SessionOut:
    return SessionOut(
        id=run.id,
        patient_id=run.patient_id,
        station_id=run.station_id,
        booking_id=run.booking_id,
        mode=run.mode,
        controller=run.controller,
        settings=run.settings,
        status=run.status if runner is None or runner.ended.is_set() else runner.status,
        started_at=run.started_at,
        ended_at=run.ended_at,
        end_reason=run.end_reason,
        active_s=run.active_s,
        fault=None if runner is None else runner.fault,
        pause_reason=None
        if runner is None or runner.ended.is_set() or runner.status != "paused"
        else runner.pause_reason,
        progress_percent=_progress_percent(run, runner),
        statistics=[
            FingerStatisticOut.model_validate(s)
            for s in sorted(run.statistics, key=lambda s: FINGERS.index(s.finger))
        ],
        hand_model=None if run.hand_model is None else HandModelOut.model_validate(run.hand_model),
        identifying=None
        if runner is None or runner.ended.is_set() or not runner.identifying
        else runner.identification_progress,
    )


def _progress_percent(run: SessionRun, runner: SessionRunner | None) -> float | None:
    if run.status == "completed":
        return 100.0
    if runner is None or runner.ended.is_set() or runner.progress is None:
        return None
    return round(100.0 * runner.progress, 1)


def _run(db: Session, user: User, run_id: int, action: str, detail: str = "") -> SessionRun:
    return run_for(db, user, run_id, action, "session", detail or f"session {run_id}")[0]


def _live(live: SessionRegistry, run: SessionRun) -> SessionRunner:
    runner = live.runner(run.id)
    if runner is None:
        raise ConflictError(
            f"session {run.id} is {run.status}; it is not running any more", status=run.status
        )
    return runner


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    responses=STATE,
    summary="Start a booked or an ad-hoc session on a station",
)
def start_session(
    live: LiveSessions, db: SessionDep, user: CurrentUser, body: SessionStart
) -> SessionOut:
    if body.booking_id is not None:
        booking = stored(db, Booking, body.booking_id, "booking")
        patient_for(db, user, booking.patient_id, "create", "session")
    elif body.patient_id is not None:
        patient_for(db, user, body.patient_id, "create", "session")
    db.commit()
    run_id = live.start(db, user, body)
    return out(service.reloaded_run(db, run_id), live.runner(run_id))


@router.get("", summary="Sessions, newest first, by patient, station or status")
def list_sessions(
    db: SessionDep,
    user: CurrentUser,
    patient_id: int | None = None,
    station_id: int | None = None,
    status_: Annotated[str | None, Query(alias="status")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
) -> list[SessionOut]:
    if patient_id is not None:
        patient_for(db, user, patient_id, "read", "session", "session list")
    runs = service.list_runs(db, user, patient_id, station_id, status_, limit)
    db.commit()
    return [out(r) for r in runs]


@router.get("/{run_id}", summary="One session, with its statistics once it has ended")
def get_session(live: LiveSessions, db: SessionDep, user: CurrentUser, run_id: int) -> SessionOut:
    run = _run(db, user, run_id, "read")
    db.commit()
    return out(run, live.runner(run_id))


def _transition(
    live: SessionRegistry, db: Session, user: User, run_id: int, verb: Verb, reason: str = ""
) -> SessionOut:
    runner = live.runner(run_id)
    if runner is None:
        row = _run(db, user, run_id, "update", f"session {run_id}: {verb}")
        db.commit()
        runner = _live(live, row)
    service.command_live(db, user, runner, verb, reason)
    return out(service.reloaded_run(db, run_id), runner)


@router.post(
    "/{run_id}/emergency-stop",
    responses=STATE,
    summary="Vent every chamber now; the session is faulted until reset",
)
def emergency_stop(
    live: LiveSessions, db: SessionDep, user: CurrentUser, run_id: int
) -> SessionOut:
    return _transition(live, db, user, run_id, "emergency-stop")


@router.post("/{run_id}/pause", responses=STATE, summary="Pause (vented); the trajectory holds")
def pause(
    live: LiveSessions, db: SessionDep, user: CurrentUser, run_id: int, body: Reason | None = None
) -> SessionOut:
    return _transition(live, db, user, run_id, "pause", body.reason if body else "")


@router.post("/{run_id}/resume", responses=STATE, summary="Resume a paused session")
def resume(live: LiveSessions, db: SessionDep, user: CurrentUser, run_id: int) -> SessionOut:
    return _transition(live, db, user, run_id, "resume")


@router.post("/{run_id}/stop", responses=STATE, summary="End the session now (vented)")
def stop(
    live: LiveSessions, db: SessionDep, user: CurrentUser, run_id: int, body: Reason | None = None
) -> SessionOut:
    return _transition(live, db, user, run_id, "stop", body.reason if body else "")


@router.post(
    "/{run_id}/reset",
    responses=STATE,
    summary="Clear a fault (a person's decision); the session stays paused",
)
def reset(live: LiveSessions, db: SessionDep, user: CurrentUser, run_id: int) -> SessionOut:
    return _transition(live, db, user, run_id, "reset")


def _by_station(
    live: SessionRegistry, db: Session, user: User, station_id: int, verb: Verb, reason: str = ""
) -> StationCommandOut:
    runner = live.on_station(station_id)
    if runner is None:
        raise ConflictError(f"no session is running on station {station_id}", run_id=None)
    service.command_live(db, user, runner, verb, reason, by_station=True)
    return StationCommandOut(
        station_id=station_id, run_id=runner.run_id, status=runner.status, fault=runner.fault
    )


NOTHING_RUNS: dict[int | str, dict[str, Any]] = {
    409: {"description": "no session runs on the station, or its state does not allow it"}
}


def _emergency_stop_lane(
    request: Request, live: SessionRegistry, station_id: int
) -> StationCommandOut:
    # The sessions' own connection pool: a flood of requests cannot hold this one up.
    with Session(live.engine, expire_on_commit=False) as db:
        user = require_login(request, db, use=False).user  # a read: no write to wait for
        return _by_station(live, db, user, station_id, "emergency-stop")


@station_router.post(
    "/{station_id}/emergency-stop",
    responses={**NOTHING_RUNS, 401: {"description": "not logged in"}},
    summary="Vent the station's glove now, whoever's session it is (anyone logged in)",
)
async def station_emergency_stop(
    request: Request, live: LiveSessions, lane: StopLaneDep, station_id: int
) -> StationCommandOut:
    """On a lane of its own: not the request threads (all may be busy under a flood), not
    their connection pool; no dependency runs in the request threads first."""
    # Its dependencies (LiveSessions, StopLaneDep) are async: they run on the event loop.
    loop = asyncio.get_running_loop()
    return await loop.run_in_executor(lane, _emergency_stop_lane, request, live, station_id)


@station_router.post(
    "/{station_id}/pause", responses=NOTHING_RUNS, summary="Pause the station's session (vented)"
)
def station_pause(
    live: LiveSessions,
    db: SessionDep,
    user: CurrentUser,
    station_id: int,
    body: Reason | None = None,
) -> StationCommandOut:
    return _by_station(live, db, user, station_id, "pause", body.reason if body else "")


@station_router.post(
    "/{station_id}/stop", responses=NOTHING_RUNS, summary="End the station's session now (vented)"
)
def station_stop(
    live: LiveSessions,
    db: SessionDep,
    user: CurrentUser,
    station_id: int,
    body: Reason | None = None,
) -> StationCommandOut:
    return _by_station(live, db, user, station_id, "stop", body.reason if body else "")


@router.get("/{run_id}/statistics", summary="Per-finger statistics (Table 3's format), rad")
def statistics(db: SessionDep, user: CurrentUser, run_id: int) -> list[FingerStatisticOut]:
    run = _run(db, user, run_id, "read", f"session {run_id}: statistics")
    db.commit()
    return out(run).statistics


@router.get(
    "/{run_id}/repetitions",
    summary="An active session's scored repetitions, per finger, in order (docs/active.md)",
)
def active_repetitions(db: SessionDep, user: CurrentUser, run_id: int) -> list[ActiveRepetitionOut]:
    _run(db, user, run_id, "read", f"session {run_id}: repetitions")
    db.commit()
    return [ActiveRepetitionOut.model_validate(r) for r in service.repetitions(db, run_id)]


@router.get("/{run_id}/events", summary="Safety events of the session, in order")
def events(db: SessionDep, user: CurrentUser, run_id: int) -> list[SafetyEventOut]:
    _run(db, user, run_id, "read", f"session {run_id}: events")
    db.commit()
    return [SafetyEventOut.model_validate(e) for e in service.safety_events(db, run_id)]


@router.get(
    "/{run_id}/samples",
    summary="Every stored sample: JSON columns, or CSV with units",
    responses={200: {"content": {"application/json": {}, "text/csv": {}}}},
)
def samples(
    engine: EngineDep,
    db: SessionDep,
    user: CurrentUser,
    run_id: int,
    format_: Annotated[Literal["json", "csv"], Query(alias="format")] = "json",
    points: Annotated[
        int | None,
        Query(
            ge=2,
            le=1_000_000,
            description="JSON: thin to at most this many samples, "
            "evenly spaced (a chart needs a few thousand, not a session-hour's 360 000)",
        ),
    ] = None,
) -> StreamingResponse:
    run = _run(db, user, run_id, "read", f"session {run_id}: samples ({format_})")
    db.commit()
    if format_ == "csv":
        name = f"pamdash-session-{run.id}-samples.csv"
        return StreamingResponse(
            sample_csv(engine, run_id),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )
    block = load_samples(engine, run_id)
    return StreamingResponse(sample_json(run_id, block, points), media_type="application/json")


def _live_access(websocket: WebSocket, engine: Engine, run_id: int) -> tuple[StreamAccess, str]:
    """Who connects and may they watch (blocking: off the event loop)."""
    with Session(engine) as db:
        auth = authenticate(websocket, db, "GET")
        return service.live_access(db, None if auth is None else auth.user, run_id)


RECHECK_S = 5.0
"""How often an open telemetry stream checks that its login is still live, s."""


@router.websocket("/{run_id}/live")
async def live(
    websocket: WebSocket,
    engine: EngineDep,
    sessions: LiveSessions,
    checks: LiveChecksDep,
    run_id: int,
) -> None:
    """The session's telemetry at the display rate: JSON messages of type ``sample``
    (angles rad, pressures kPa), ``event`` and ``status``. Same authorisation as REST."""
    loop = asyncio.get_running_loop()
    access, run_status = await loop.run_in_executor(checks, _live_access, websocket, engine, run_id)
    code = {"allowed": None, "logged_out": 4401, "no_patient": 4404, "forbidden": 4403}[access]
    await websocket.accept()  # then the close code: refused at the handshake, a browser
    if code is not None:  # would see only "failed", never which refusal it was
        await websocket.close(code=code)
        return
    runner = sessions.runner(run_id)
    if runner is None:
        await websocket.send_json({"type": "status", "status": run_status, "run_id": run_id})
        await websocket.close()
        return
    viewer = runner.telemetry.join()
    checks_on = sessions.engine

    async def forward() -> None:
        checked = time.monotonic()
        check: asyncio.Future[bool] | None = None
        with contextlib.suppress(WebSocketDisconnect, RuntimeError):
            while (message := await viewer.queue.get()) is not None:
                # Logged out, disabled, password changed? Checked beside the stream, on
                # threads and connections of the sessions' own: a flood cannot hold it up.
                if check is not None and check.done():
                    # A check the database could not answer leaves the stream open: the
                    # person watching a glove must not lose sight of it to a busy database.
                    if check.exception() is None and not check.result():
                        await websocket.close(code=4401)
                        return
                    check = None
                if check is None and time.monotonic() - checked > RECHECK_S:
                    checked = time.monotonic()
                    check = loop.run_in_executor(checks, still_logged_in, websocket, checks_on)
                await websocket.send_text(message)
            await websocket.close(code=1013 if viewer.dropped else 1000)

    async def watch_close() -> None:
        with contextlib.suppress(WebSocketDisconnect, RuntimeError):
            while True:
                await websocket.receive_text()

    # One task sends, one notices the viewer leave; whichever ends first ends both.
    tasks = {asyncio.create_task(forward()), asyncio.create_task(watch_close())}
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        runner.telemetry.leave(viewer)


@router.get("/{run_id}/record", summary="The therapist's notes and the patient's pain (0-10)")
def get_record(db: SessionDep, user: CurrentUser, run_id: int) -> SessionRecordOut:
    _run(db, user, run_id, "read", f"session {run_id}: record")
    db.commit()
    return service.session_record(db, run_id)


@router.put("/{run_id}/record", summary="Record notes and pain (0-10), during or after a session")
def put_record(
    db: SessionDep, user: CurrentUser, run_id: int, body: SessionRecordIn
) -> SessionRecordOut:
    _run(db, user, run_id, "update", f"session {run_id}: record")
    return service.write_session_record(db, user, run_id, body)
