"""The stations' 3D hands as the server runs them: each scene sized to the patient on its
station and moved with every loop sample, and seen only by whom may see that patient
(the same rule as their data, :mod:`backend.api.access`)."""

from __future__ import annotations

from fastapi import FastAPI
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

from backend.api.access import stream_access
from backend.api.deps import authenticate
from backend.hand.registry import HandViews
from backend.storage.models import Patient
from hardware.loop import LoopSample


class StationHands:
    """What the server's sessions and the hand proxy need of the scenes, for one app."""

    def __init__(self, app: FastAPI, views: HandViews) -> None:
        self.app = app
        self.views = views
        self._hand_of: dict[int, int] = {}  # station → the patient its scene is sized to

    def show_frame(self, station_id: int, sample: LoopSample) -> None:
        """A session's sample on its station's scene (the session runner calls it)."""
        scene = self.views.get(station_id)
        runner = self.app.state.sessions.on_station(station_id)
        if scene is None or runner is None:
            return
        if self._hand_of.get(station_id) != runner.patient_id:
            with Session(self.app.state.engine) as db:
                patient = db.get_one(Patient, runner.patient_id)
                scene.set_hand(patient.finger_lengths_mm, patient.affected_side)  # type: ignore[arg-type]
            self._hand_of[station_id] = runner.patient_id
        scene.show(sample.measured_rad, sample.desired_rad)

    def shown_on(self, station_id: int) -> int | None:
        """The patient whose hand the station's scene shows now, if any."""
        runner = self.app.state.sessions.on_station(station_id)
        return None if runner is None else runner.patient_id

    async def authorise(self, conn: HTTPConnection, station_id: int) -> int | None:
        """401 nobody logged in, 403 someone else's patient (audited as ``denied``), else
        ``None``; the pose stream's opening is audited as a ``read``, its assets are not."""
        with Session(self.app.state.engine) as db:
            auth = authenticate(conn, db, "GET")
            if auth is None:
                return 401
            runner = self.app.state.sessions.on_station(station_id)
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
