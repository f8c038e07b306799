"""The emergency stop's line: a process of its own, at real-time priority, on a port of its
own, that vents a station's glove by signalling its loop process.

Every other request shares the server's process with the rest: its interpreter, its event
loop, its cores. Under a flood of requests that is enough to hold an emergency stop for
tens of milliseconds on two cores (``docs/performance.md``). This process does nothing
else: it reads the login from the database (its own engine; a live login is only read)
and sends the station's loop process SIGUSR1, on which the loop vents and latches
(``hardware.process``). It runs SCHED_FIFO below the loop, so neither the server nor a
flood preempts it, and the loop still preempts it. The server tells it which loop process
drives which station over a pipe; it answers who pressed the stop back over the same pipe,
and the server faults the run and writes the audit row (``SessionRegistry``).

A loop process is signalled through a pidfd opened when the server names it, after
checking that the process started when the server says it did: a process id reused by
another process after the loop ended is never signalled.

Requests (the dashboard sends both paths at once, ``frontend/src/state/live.ts``):

- ``POST /stations/{id}/emergency-stop`` and ``POST /sessions/{id}/emergency-stop``,
  anyone's who is logged in (as the API's stop by station). A bearer token, or the
  session cookie with the login's CSRF token as the whole body: a ``text/plain`` body, so
  the browser sends it without a preflight, from a page whose ``Origin`` has this
  request's host name. 200 ``{"station_id", "run_id", "signalled": true}``; 401 not
  logged in; 403 a cookie without its CSRF token or from another host; 409 nothing runs
  there; 413 a body over 256 bytes.
- ``GET /health``: 200 ``{"status": "ok"}``.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import secrets
import signal
import socket
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from sqlalchemy import Engine
from sqlalchemy.orm import Session
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import JSONResponse
from starlette.routing import Route

from backend.auth.credentials import token_of
from backend.auth.service import session_for_token
from backend.storage.database import make_engine
from hardware.priority import REALTIME_PRIORITY, realtime_priority, settle_heap

log = logging.getLogger(__name__)

STOP_LINE_PRIORITY = REALTIME_PRIORITY - 10
"""SCHED_FIFO priority of the line: above everything but the control loop's processes."""
MAX_BODY_BYTES = 256
START_TIMEOUT_S = 30.0
CLOSE_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class LineConfig:
    database_url: str
    host: str
    port: int
    """0: chosen by the system (:attr:`StopLine.port` says which)."""
    idle_timeout_s: float


@dataclass(frozen=True)
class Target:
    """A station's live session and the loop process that drives its glove."""

    station_id: int
    run_id: int
    pid: int
    started: int
    """The process's start time (clock ticks after boot, ``/proc/<pid>/stat``)."""


def start_time(pid: int) -> int | None:
    """When process ``pid`` started (clock ticks after boot); ``None`` if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # The command name (field 2) may hold spaces and parentheses: count after its end.
    return int(stat[stat.rindex(")") + 2 :].split()[19])


class StopLine:
    """The server's handle on the line's process: starts it, tells it the live sessions'
    loop processes, hears who pressed a stop there (``on_stop(run_id, user_id)``, on a
    thread of its own), and ends it."""

    def __init__(self, config: LineConfig, on_stop: Callable[[int, int], None]) -> None:
        self._on_stop = on_stop
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(
            target=_child_main, args=(config, child), name="pamdash-stop-line", daemon=True
        )
        self._proc.start()
        child.close()
        self._send_lock = threading.Lock()
        if not self._conn.poll(START_TIMEOUT_S):
            self._proc.kill()
            raise RuntimeError("the emergency stop's line did not start")
        kind, arg = self._conn.recv()
        if kind != "ready":
            self._proc.join(CLOSE_TIMEOUT_S)
            raise RuntimeError(f"the emergency stop's line did not start: {arg}")
        self.port: int = arg
        self._listener = threading.Thread(target=self._listen, name="stop-line", daemon=True)
        self._listener.start()

    def _listen(self) -> None:
        while True:
            try:
                kind, arg = self._conn.recv()
            except (EOFError, OSError):
                return
            if kind == "stopped":
                try:
                    self._on_stop(*arg)
                except Exception:  # the glove is vented already; the record is what failed
                    log.exception("recording an emergency stop from the stop line failed")

    @property
    def alive(self) -> bool:
        """Whether the line's process still runs."""
        return self._proc.is_alive()

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def publish(self, targets: Iterable[tuple[int, int, int]]) -> None:
        """The live sessions now: (station id, run id, loop process id) each."""
        named = []
        for station_id, run_id, pid in targets:
            started = start_time(pid)
            if started is not None:
                named.append(Target(station_id, run_id, pid, started))
        with self._send_lock, contextlib.suppress(OSError):
            self._conn.send(("targets", named))

    def close(self) -> None:
        with self._send_lock, contextlib.suppress(OSError):
            self._conn.send(("close", None))
        self._proc.join(CLOSE_TIMEOUT_S)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(CLOSE_TIMEOUT_S)
        self._conn.close()


class LoopTargets:
    """The line's pidfds of the live sessions' loop processes."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._fds: dict[Target, int] = {}

    def replace(self, targets: list[Target]) -> None:
        with self._lock:
            kept = {t: fd for t, fd in self._fds.items() if t in targets}
            for t, fd in self._fds.items():
                if t not in kept:
                    os.close(fd)
            for t in targets:
                if t not in kept:
                    opened = _pidfd_of(t)
                    if opened is not None:
                        kept[t] = opened
            self._fds = kept

    def signal(self, station_id: int | None, run_id: int | None) -> Target | None:
        """Signal the loop of the station's (or run's) session; the target, or ``None`` if
        no session runs there (or its loop process has gone)."""
        with self._lock:
            for t, fd in self._fds.items():
                if t.station_id == station_id or t.run_id == run_id:
                    try:
                        signal.pidfd_send_signal(fd, signal.SIGUSR1)
                    except ProcessLookupError:
                        return None
                    return t
        return None

    def close(self) -> None:
        self.replace([])


def _pidfd_of(target: Target) -> int | None:
    try:
        fd = os.pidfd_open(target.pid)
    except OSError:
        return None
    if start_time(target.pid) != target.started:  # another process with a reused id
        os.close(fd)
        return None
    return fd


def _child_main(config: LineConfig, conn: Connection) -> None:
    import uvicorn  # noqa: PLC0415 - the line's process only

    logging.basicConfig(level=logging.WARNING)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server's Ctrl-C: it closes the line
    with realtime_priority(STOP_LINE_PRIORITY):
        try:
            sock = socket.create_server((config.host, config.port))
        except OSError as exc:
            conn.send(("error", f"port {config.port}: {exc.strerror}"))
            return
        targets = LoopTargets()
        engine = make_engine(config.database_url, pool_size=1, max_overflow=1)
        with Session(engine) as db:  # the first stop finds the connection open, the query built
            session_for_token(db, "warm-up", config.idle_timeout_s, activity=False)
        app = _app(engine, config, targets, conn)
        server = uvicorn.Server(
            uvicorn.Config(app, log_level="warning", lifespan="off", access_log=False)
        )
        threading.Thread(target=_follow, args=(conn, targets, server), daemon=True).start()
        settle_heap()
        conn.send(("ready", sock.getsockname()[1]))
        try:
            server.run(sockets=[sock])
        finally:
            targets.close()
            engine.dispose()


def _follow(conn: Connection, targets: LoopTargets, server: Any) -> None:
    while True:
        try:
            kind, arg = conn.recv()
        except (EOFError, OSError):  # the server went away: its loops vent on their own
            kind, arg = "close", None
        if kind == "targets":
            targets.replace(arg)
        else:
            server.should_exit = True
            return


def _app(engine: Engine, config: LineConfig, targets: LoopTargets, conn: Connection) -> Starlette:
    def cors(request: Request) -> dict[str, str]:
        origin = request.headers.get("origin")
        if origin is None or not _same_host(origin, request):
            return {}
        return {"Access-Control-Allow-Origin": origin, "Access-Control-Allow-Credentials": "true"}

    async def stop(request: Request) -> JSONResponse:
        headers = {"Cache-Control": "no-store", **cors(request)}

        def refused(status: int, detail: str) -> JSONResponse:
            return JSONResponse({"detail": detail}, status, headers=headers)

        too_long = f"the body may hold at most {MAX_BODY_BYTES} bytes"
        length = request.headers.get("content-length", "0")
        if not length.isdigit() or int(length) > MAX_BODY_BYTES:
            return refused(413, too_long)
        found = token_of(request)
        if found is None:
            return refused(401, "not logged in")
        body = await request.body()
        if len(body) > MAX_BODY_BYTES:
            return refused(413, too_long)
        token, from_cookie = found
        with Session(engine) as db:
            auth = session_for_token(db, token, config.idle_timeout_s, activity=False)
            if auth is None:
                return refused(401, "not logged in")
            user_id, csrf_token = auth.user_id, auth.csrf_token
        if from_cookie:
            if not headers.get("Access-Control-Allow-Origin"):
                return refused(403, "a login cookie from a page of another host")
            sent = body.decode("utf-8", "replace").strip()
            if not secrets.compare_digest(sent.encode(), csrf_token.encode()):
                return refused(403, "the body must be the login's CSRF token")
        ident = int(request.path_params["ident"])
        by_station = request.url.path.startswith("/stations/")
        target = targets.signal(ident if by_station else None, None if by_station else ident)
        if target is None:
            where = f"station {ident}" if by_station else f"session {ident}"
            return refused(409, f"no session is running on {where}")
        with contextlib.suppress(OSError):  # only this event loop's thread sends
            conn.send(("stopped", (target.run_id, user_id)))
        out = {"station_id": target.station_id, "run_id": target.run_id, "signalled": True}
        return JSONResponse(out, headers=headers)

    async def health(request: Request) -> JSONResponse:
        return JSONResponse({"status": "ok"})

    return Starlette(
        routes=[
            Route("/stations/{ident:int}/emergency-stop", stop, methods=["POST"]),
            Route("/sessions/{ident:int}/emergency-stop", stop, methods=["POST"]),
            Route("/health", health, methods=["GET"]),
        ]
    )


def _same_host(origin: str, request: Request) -> bool:
    """Whether a page at ``origin`` is served by the host this request reached (any port:
    the dashboard's is the API's)."""
    try:
        page = urlsplit(origin).hostname
    except ValueError:
        return False
    return page is not None and page == request.url.hostname
