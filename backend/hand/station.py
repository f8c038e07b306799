"""The stations' 3D hands as the server runs them: each scene sized to the patient on its
station and moved with every loop sample, and seen only by whom may see that patient
(the same rule as their data, :mod:`backend.api.access`)."""

from __future__ import annotations

import asyncio
from concurrent.futures import Executor

from sqlalchemy import Engine
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

from backend.api.access import stream_access
from backend.api.deps import authenticate
from backend.hand.registry import HandViews
from backend.sessions.runner import SessionRunner
from backend.sessions.service import SessionRegistry
from backend.storage.models import Patient
from hardware.loop import LoopSample


class StationHands:
    """What the server's sessions and the hand proxy need of the scenes, for one app: the
    server's database and live sessions, given by :meth:`attach` when the app starts."""

    def __init__(self, views: HandViews) -> None:
        self.views = views
        self._hand_of: dict[int, int] = {}  # station → the patient its scene is sized to
        self._engine: Engine | None = None
        self._sessions: SessionRegistry | None = None
        self._checks: Executor | None = None

    def attach(self, engine: Engine, sessions: SessionRegistry, checks: Executor) -> None:
        """The server's database, its live sessions, and the threads that check a viewer's
        login (not the request threads: a flood cannot hold the check up)."""
        self._engine, self._sessions, self._checks = engine, sessions, checks

    def _runner_on(self, station_id: int) -> SessionRunner | None:
        return None if self._sessions is None else self._sessions.on_station(station_id)

    def show_frame(self, station_id: int, sample: LoopSample) -> None:
        """A session's sample on its station's scene (the session runner calls it)."""
        scene = self.views.get(station_id)
        runner = self._runner_on(station_id)
        if scene is None or runner is None or self._engine is None:
            return
        if self._hand_of.get(station_id) != runner.patient_id:
            with Session(self._engine) as db:
                patient = db.get_one(Patient, runner.patient_id)
                scene.set_hand(patient.finger_lengths_mm, patient.affected_side)  # type: ignore[arg-type]
            self._hand_of[station_id] = runner.patient_id
        scene.show(sample.measured_rad, sample.desired_rad)

    def shown_on(self, station_id: int) -> int | None:
        """The patient whose hand the station's scene shows now, if any."""
        runner = self._runner_on(station_id)
        return None if runner is None else runner.patient_id

    async def authorise(self, conn: HTTPConnection, station_id: int) -> int | None:
        """401 nobody logged in, 403 someone else's patient (audited as ``denied``), else
        ``None``; the pose stream's opening is audited as a ``read``, its assets are not.
        The database is asked on the check threads, never on the event loop."""
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._checks, self._authorise, conn, station_id)

    def _authorise(self, conn: HTTPConnection, station_id: int) -> int | None:
        if self._engine is None:
            raise RuntimeError("the 3D hands are asked before the server has started")
        with Session(self._engine) as db:
            auth = authenticate(conn, db, "GET")
            if auth is None:
                return 401
            runner = self._runner_on(station_id)
            if runner is None:
                return None
            present = db.get(Patient, runner.patient_id) is not None
            access = stream_access(
                db,
                auth.user,
                runner.patient_id if present else None,
                "hand_view",
                f"station {station_id}",
                audit_allowed=conn.scope["type"] == "websocket",
            )
            return None if access == "allowed" else 403
