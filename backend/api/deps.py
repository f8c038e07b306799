"""Dependencies of the routes, as ``Annotated`` aliases (full-stack-fastapi-template's
``api/deps.py``): the database session, the logged-in user, the roles, patient access.

Authentication: the session token comes from the HttpOnly cookie (browser) or
an ``Authorization: Bearer`` header (clinic software). A cookie-authenticated
request that changes anything must carry the login's CSRF token in the
``X-CSRF-Token`` header; a WebSocket with a cookie must come from our origin.
"""

from __future__ import annotations

import secrets
from collections.abc import Awaitable, Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated, Any, cast

from fastapi import Depends, HTTPException, Request, status
from sqlalchemy import Engine
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

from backend.api.access import may_see
from backend.audit import audit
from backend.auth.credentials import CSRF_HEADER, SAFE_METHODS, token_of
from backend.auth.service import LoginThrottle, session_for_token
from backend.errors import NotAllowedError
from backend.sessions.service import SessionRegistry, stored_run
from backend.sessions.stop_line import StopLine
from backend.settings import Settings
from backend.storage.models import AuthSession, Patient, SessionRun, User
from backend.storage.rows import stored

BACKGROUND_HEADER = "X-Pamdash-Background"
"""``1`` on a page's own polling: the request does not keep the login from idling out."""


def get_db(request: Request) -> Iterator[Session]:
    # A request's objects stay loaded after its commits: reading them for the response
    # would otherwise reload each one with a query of its own.
    with Session(request.app.state.engine, expire_on_commit=False) as db:
        yield db


SessionDep = Annotated[Session, Depends(get_db)]


def _state(attribute: str) -> Callable[[HTTPConnection], Awaitable[Any]]:
    """A dependency giving the server's object ``app.state.<attribute>`` (set by the
    lifespan in ``backend.app``): views never read ``app.state`` themselves. It works on a
    request and a WebSocket alike, and runs on the event loop, never waiting for a request
    thread (the emergency stop's lane depends on that)."""

    async def get(conn: HTTPConnection) -> Any:
        return getattr(conn.app.state, attribute)

    return get


SettingsDep = Annotated[Settings, Depends(_state("settings"))]
LiveSessions = Annotated[SessionRegistry, Depends(_state("sessions"))]
"""The live sessions of this server (:class:`SessionRegistry`)."""
EngineDep = Annotated[Engine, Depends(_state("engine"))]
"""The server's database engine, for work outside the request's session (streaming)."""
LoginThrottleDep = Annotated[LoginThrottle, Depends(_state("login_throttle"))]
"""The server's password checks and unknown-name throttle (``backend.auth.service``)."""
StopLineDep = Annotated[StopLine | None, Depends(_state("stop_line"))]
"""The emergency stop's own process, if the server runs one (``backend.sessions.stop_line``)."""
StopLaneDep = Annotated[ThreadPoolExecutor, Depends(_state("stop_lane"))]
"""The threads of the emergency stop by station, apart from the request threads."""
LiveChecksDep = Annotated[ThreadPoolExecutor, Depends(_state("live_checks"))]
"""The threads that re-check an open telemetry stream's login, apart from the request
threads (and from the stop's)."""


def _unauthorised(message: str) -> HTTPException:
    return HTTPException(
        status.HTTP_401_UNAUTHORIZED, message, headers={"WWW-Authenticate": "Bearer"}
    )


def authenticate(
    conn: HTTPConnection, db: Session, method: str, use: bool = True
) -> AuthSession | None:
    """The login behind a request or WebSocket, or ``None``; checks CSRF and origin.

    With ``use`` (and no ``X-Pamdash-Background: 1``) the request counts against the idle
    logoff, which writes to the database; the emergency stop's lane reads only, so a
    database busy with writes cannot hold up a stop."""
    found = token_of(conn)
    if found is None:
        return None
    token, from_cookie = found
    settings: Settings = conn.app.state.settings
    background = conn.headers.get(BACKGROUND_HEADER.lower()) == "1"
    auth = session_for_token(db, token, settings.idle_timeout_s, activity=use and not background)
    if auth is None or not from_cookie:
        return auth
    if conn.scope["type"] == "websocket":
        origin = conn.headers.get("origin")
        host = conn.headers.get("host")
        if origin is not None and host is not None and origin.split("://", 1)[-1] != host:
            return None
    elif method not in SAFE_METHODS:
        sent = conn.headers.get(CSRF_HEADER.lower(), "")
        if not secrets.compare_digest(sent, auth.csrf_token):
            raise NotAllowedError(f"missing or wrong {CSRF_HEADER} header")
    return auth


def still_logged_in(conn: HTTPConnection, engine: Engine | None = None) -> bool:
    """Whether the connection carries a live login, without counting this as its use (for
    a check before a body is read, and the periodic one of an open WebSocket), read
    through ``engine`` (default: the server's). Blocking: run it in a thread from async
    code."""
    found = token_of(conn)
    if found is None:
        return False
    settings: Settings = conn.app.state.settings
    with Session(engine or conn.app.state.engine) as db:
        return session_for_token(db, found[0], settings.idle_timeout_s, activity=False) is not None


NOT_LOGGED_IN = "not logged in, or logged off after being idle"


def require_login(request: Request, db: Session, use: bool = True) -> AuthSession:
    """The request's login (:func:`authenticate`); 401 without one."""
    auth = authenticate(request, db, request.method, use)
    if auth is None:
        raise _unauthorised(NOT_LOGGED_IN)
    return auth


def current_login(request: Request, db: SessionDep) -> AuthSession:
    return require_login(request, db)


CurrentLogin = Annotated[AuthSession, Depends(current_login)]


def current_user(auth: CurrentLogin) -> User:
    return auth.user


CurrentUser = Annotated[User, Depends(current_user)]


def require_admin(user: CurrentUser) -> User:
    if user.role != "admin":
        raise NotAllowedError("only an admin may do this")
    return user


AdminUser = Annotated[User, Depends(require_admin)]


def patient_for(
    db: Session,
    user: User,
    patient_id: int,
    action: str,
    resource: str = "patient",
    detail: str = "",
) -> Patient:
    """The patient, if ``user`` may access it; the access is audited either way.

    Raises:
        NotFoundError: no such patient. NotAllowedError: not one of the user's patients.
    """
    patient = stored(db, Patient, patient_id, "patient")
    if not may_see(db, user, patient_id):
        audit(db, user, "denied", resource, patient_id, f"{action} refused: not assigned")
        db.commit()
        raise NotAllowedError(f"patient {patient_id} is not assigned to you")
    audit(db, user, action, resource, patient_id, detail)
    return patient


def run_for(
    db: Session, user: User, run_id: int, action: str, resource: str, detail: str
) -> tuple[SessionRun, Patient]:
    """The session and its patient, if ``user`` may access the patient (audited, as
    :func:`patient_for`).

    Raises:
        NotFoundError: no such session, or its patient gone. NotAllowedError: not one of
            the user's patients.
    """
    run = stored_run(db, run_id)
    return run, patient_for(db, user, cast(int, run.patient_id), action, resource, detail)
