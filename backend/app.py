"""The FastAPI application: ``/api/v1``, security headers, and the server's lifespan.

The lifespan opens the database (refusing one that is not migrated), marks
sessions a crash cut short as aborted, and on shutdown ends every live
session (vented) before it closes the database.
"""

from __future__ import annotations

import asyncio
import gc
import re
import sys
from collections.abc import AsyncIterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from anyio import to_thread
from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy import Engine
from sqlalchemy.orm import Session
from starlette.datastructures import Headers, MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.api.deps import StopLineDep
from backend.api.errors import COMMON_RESPONSES, install_error_handlers
from backend.api.guards import (
    JSON_BODY_LIMIT,
    AuthenticateBeforeBody,
    CloseRefusedBodies,
    RateLimit,
    TokenBuckets,
)
from backend.audit.views import router as audit_router
from backend.auth.service import LoginThrottle, PasswordChecks, UnknownNames
from backend.auth.views import router as auth_router
from backend.errors import NotFoundError
from backend.hand.proxy import hand_view_router
from backend.hand.registry import HandViews
from backend.hand.station import StationHands
from backend.mirror.views import router as mirror_router
from backend.patients.views import router as patients_router
from backend.reports.views import router as reports_router
from backend.scales.views import router as scales_router
from backend.scheduling.views import router as scheduling_router
from backend.sessions.service import SessionRegistry
from backend.sessions.stop_line import LineConfig, StopLine
from backend.sessions.views import router as sessions_router
from backend.sessions.views import station_router as station_commands_router
from backend.settings import Settings, get_settings
from backend.stations.service import active_station_ids
from backend.stations.views import router as stations_router
from backend.storage.database import make_engine, require_current
from backend.storage.recorder import abort_interrupted_runs
from hardware.priority import settle_heap

API_PREFIX = "/api/v1"
_PACKAGED_DASHBOARD = Path(__file__).resolve().parent / "dashboard"
FRONTEND_DIST = (
    _PACKAGED_DASHBOARD
    if _PACKAGED_DASHBOARD.is_dir()
    else Path(__file__).resolve().parents[1] / "frontend" / "dist"
)
"""The built dashboard: package data in an installed wheel (``backend/dashboard``, see
``pyproject.toml``), ``frontend/dist`` in a source checkout (``make frontend``)."""
VERSION = "0.1.0"

_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "SAMEORIGIN",
    "Cross-Origin-Opener-Policy": "same-origin",
    "Permissions-Policy": "camera=(), microphone=(), geolocation=()",
}
_CSP = (
    "default-src 'self'; img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'; "
    "connect-src 'self' {stop_line}; frame-ancestors 'self'; form-action 'self'; base-uri 'none'"
)


class SecurityHeaders:
    """Security headers on every HTTP response, and ``no-store`` on the API's.

    Plain ASGI rather than ``@app.middleware("http")``, whose ``BaseHTTPMiddleware`` runs
    each request in a task of its own with streams between (8 % of the server's GIL
    samples, profiled under the scheduling benchmark's load).
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path: str = scope["path"]
        extra = dict(_HEADERS)
        if "/view/" not in path:  # the 3D hand's page needs its own scripts
            line: StopLine | None = getattr(scope["app"].state, "stop_line", None)
            extra["Content-Security-Policy"] = _CSP.format(stop_line=_line_origin(scope, line))
        if path.startswith(API_PREFIX):
            extra["Cache-Control"] = "no-store"
        if scope.get("scheme") == "https":
            extra["Strict-Transport-Security"] = "max-age=31536000"

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                for name, value in extra.items():
                    headers[name] = value
            await send(message)

        await self.app(scope, receive, send_with_headers)


_HOST_NAME = re.compile(r"^[A-Za-z0-9.-]+$|^\[[0-9A-Fa-f:.]+\]$")


def _line_origin(scope: Scope, line: StopLine | None) -> str:
    """The stop line's origin, for the page's ``connect-src``: this request's host name on
    the line's port (nothing without a line or a plain host name)."""
    if line is None:
        return ""
    host = Headers(scope=scope).get("host", "")
    name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
    if not _HOST_NAME.match(name):
        return ""
    scheme = "https" if scope.get("scheme") == "https" else "http"
    return f"{scheme}://{name}:{line.port}"


def _open_hand_views(engine: Engine, views: HandViews) -> None:
    """Start one 3D-hand scene per active station."""
    with Session(engine) as db:
        for station_id in active_station_ids(db):
            views.scene(station_id)


SERVER_OPTIONS: dict[str, Any] = {"ws": "websockets-sansio", "ws_per_message_deflate": False}
"""How uvicorn serves the app (``pamdash serve``, the tests' live server, the benchmarks).
No per-message compression: each telemetry message would be compressed again for every
viewer (its compressor keeps per-connection state), the server's largest cost with 20
viewers; uncompressed they are 1 MB/s on the clinic's network."""


SWITCH_INTERVAL_S = 0.001
"""How long a thread may keep the interpreter while another waits for it (Python's default
is 5 ms). The event loop that sends telemetry and the emergency stop's thread each wait for
it after every socket or database call, behind the request threads: at 5 ms a turn, a
handful of busy requests made a stop wait for hundreds of milliseconds."""


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application; nothing is opened until its lifespan starts."""
    settings = settings or get_settings()
    views = HandViews(host="127.0.0.1", base_port=settings.hand_view_port)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        to_thread.current_default_thread_limiter().total_tokens = settings.request_threads
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        engine = make_engine(settings.resolved_database_url())
        require_current(engine)
        abort_interrupted_runs(engine, settings.server_id)
        _open_hand_views(engine, views)
        app.state.engine = engine
        app.state.settings = settings
        app.state.hand_views = views
        app.state.login_throttle = LoginThrottle(
            UnknownNames(),
            PasswordChecks(settings.password_check_workers, settings.password_check_queue),
        )
        # The sessions' own pool: a flood of requests cannot take their connections.
        recording = make_engine(settings.resolved_database_url(), pool_size=4, max_overflow=8)
        app.state.sessions = SessionRegistry(
            recording, settings, asyncio.get_running_loop(), on_frame=hands.show_frame
        )
        app.state.stop_lane = ThreadPoolExecutor(2, thread_name_prefix="emergency-stop")
        app.state.stop_line = None
        if settings.stop_line:
            line = LineConfig(
                settings.resolved_database_url(),
                settings.host,
                settings.stop_port,
                settings.idle_timeout_s,
            )
            app.state.stop_line = await asyncio.to_thread(app.state.sessions.open_stop_line, line)
        app.state.live_checks = ThreadPoolExecutor(2, thread_name_prefix="live-check")
        hands.attach(engine, app.state.sessions, app.state.live_checks)
        if settings.settle_heap:
            settle_heap()
        try:
            yield
        finally:
            if settings.settle_heap:
                gc.unfreeze()  # what this app held is collectable again (tests run many)
            app.state.stop_lane.shutdown(wait=False)
            app.state.live_checks.shutdown(wait=False)
            await asyncio.to_thread(app.state.sessions.shutdown)
            views.stop_all()
            recording.dispose()
            engine.dispose()

    app = FastAPI(
        title="pamdash",
        version=VERSION,
        summary="Therapy sessions on a soft robotic glove: patients, scheduling, live sessions.",
        description="Research and clinical-trial software, not a certified medical device. "
        "Log in with POST /api/v1/auth/login (browser: HttpOnly cookie plus the X-CSRF-Token "
        "header) or POST /api/v1/auth/token (bearer token). Angles are radians, pressures kPa.",
        lifespan=lifespan,
        openapi_url=f"{API_PREFIX}/openapi.json",
        # Off: FastAPI's Swagger UI and ReDoc load from a CDN, which the app's own CSP
        # blocks (a blank page) and an offline clinic cannot reach; the schema stays.
        docs_url=None,
        redoc_url=None,
    )
    install_error_handlers(app)

    logins = frozenset({f"{API_PREFIX}/auth/login", f"{API_PREFIX}/auth/token"})
    app.add_middleware(AuthenticateBeforeBody, prefix=API_PREFIX, open_paths=logins)
    if settings.rate_limit_per_s > 0:
        buckets = TokenBuckets(settings.rate_limit_per_s, settings.rate_limit_burst)
        app.add_middleware(RateLimit, prefix=API_PREFIX, buckets=buckets)
    app.add_middleware(CloseRefusedBodies)
    app.add_middleware(SecurityHeaders)  # outermost: refusals carry the headers too

    # Bodies beyond the limit are refused (413) before they are read; an upload says more.
    # On the router, not the app: the app's limiter answers outside the middleware, which
    # could then not close the connection (CloseRefusedBodies) nor add the headers.
    api = APIRouter(prefix=API_PREFIX, max_body_size=JSON_BODY_LIMIT, responses=COMMON_RESPONSES)

    @api.get("/health", tags=["server"], summary="Liveness, without logging in")
    def health(line: StopLineDep) -> dict[str, str]:
        """``stop_line``: ``listening``, ``down`` (its process has died: the API's stop
        still works, the dashboard falls back to it) or ``off`` (``PAMDASH_STOP_LINE``)."""
        state = "off" if line is None else "listening" if line.alive else "down"
        return {"status": "ok", "version": VERSION, "stop_line": state}

    for router in (
        auth_router,
        patients_router,
        scales_router,
        stations_router,
        scheduling_router,
        sessions_router,
        station_commands_router,
        reports_router,
        mirror_router,
        audit_router,
    ):
        api.include_router(router)
    app.include_router(api)

    hands = StationHands(views)
    app.include_router(hand_view_router(views, hands.authorise, hands.shown_on), prefix=API_PREFIX)

    if (FRONTEND_DIST / "index.html").is_file():
        # The built dashboard (frontend/, built by make run and make test): one address
        # serves everything. Not a mount at "/": that would answer every unknown API path
        # and method too (404 where the API says 405).
        app.mount("/assets", StaticFiles(directory=FRONTEND_DIST / "assets"), name="assets")

        @app.get("/", include_in_schema=False)
        def dashboard() -> FileResponse:
            return FileResponse(FRONTEND_DIST / "index.html")

        @app.get("/{name}", include_in_schema=False)
        def dashboard_file(name: str) -> FileResponse:
            path = FRONTEND_DIST / name
            if name.startswith(".") or not path.is_file():
                raise NotFoundError("file", repr(name))
            return FileResponse(path)
    else:

        @app.get("/", include_in_schema=False)
        def index() -> HTMLResponse:
            return HTMLResponse(_INDEX)

    return app


_INDEX = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>pamdash</title>
<meta name="viewport" content="width=device-width, initial-scale=1"></head>
<body style="font-family: sans-serif; max-width: 40em; margin: 2em auto">
<h1>pamdash is running</h1>
<p>The dashboard is not built here (<code>make run</code> builds it).</p>
<p>Research and clinical-trial software, not a certified medical device.</p>
<p>The REST API is under <code>/api/v1</code>; its OpenAPI schema is
<a href="/api/v1/openapi.json">/api/v1/openapi.json</a>. Log in with
<code>POST /api/v1/auth/token</code> using the account printed when the server started.
Each station's 3D hand is at <code>/api/v1/stations/&lt;id&gt;/view/</code> once logged in.</p>
</body></html>"""
