"""Active sessions through the API on the simulated glove: end to end with repetitions
stored, streamed and reported; bad input refused with a 422 naming the field and nothing
stored; an EMG stream that stops pauses the session, named."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import httpx
from sqlalchemy.orm import Session

from backend.app import create_app
from backend.reports.history import session_record
from backend.reports.summary import session_summary
from backend.storage.database import make_engine
from backend.storage.models import SessionRun
from tests.active_helpers import EmgPlayer
from tests.api_helpers import prepare
from tests.live_server import running
from tests.test_live import Server, _watch

ACTIVE = {
    "mode": "active",
    "target_rad": 1.0,
    "repetitions": 2,
    "movement_s": 2.0,
    "hold_s": 0.5,
    "start_after_s": 3.0,
}
SPEED = 4.0


def _start(s: Server, **parameters: Any) -> httpx.Response:
    return s.http.post(
        "/api/v1/sessions",
        headers=s.auth,
        json={
            "patient_id": s.patient_id,
            "station_id": s.station_id,
            "parameters": {**ACTIVE, **parameters},
        },
    )


def _server(tmp_path: Path) -> tuple[str, Any, str, int]:
    url = f"sqlite:///{tmp_path / 'a.db'}"
    settings, password, station_id = prepare(url, tmp_path, unattended_pause_s=120.0)
    return url, settings, password, station_id


def test_an_active_session_runs_streams_stores_and_reports_its_repetitions(
    tmp_path: Path,
) -> None:
    url, settings, password, station_id = _server(tmp_path)
    with running(create_app(settings)) as base, Server(base, password, station_id) as s:
        admin = s.token("admin", password)
        patient = {"flexion_capacity_n_m": 0.05, "fatigue_time_constant_s": 100000.0}
        r = s.http.patch(
            f"/api/v1/stations/{station_id}",
            headers=admin,
            # The glove's time 4 times the wall clock's: the plan's waits, movements and
            # holds are the glove's, watched live for 7 s of it.
            json={"driver": {"type": "simulated", "patient": patient, "speed": SPEED}},
        )
        assert r.status_code == 200, r.text
        r = _start(s)
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        got = asyncio.run(_watch(base, run_id, s.auth, 7.0 / SPEED))
        samples = [m for m in got if m["type"] == "sample" and "active" in m]
        assert samples and {"phase", "level", "target_rad", "successes"} <= set(
            samples[-1]["active"]
        )
        assert len(samples[-1]["assistance"]) == 5
        assert any(m["type"] == "repetition" for m in got)  # the live plot's points
        run = s.wait_status(run_id, "completed", 30.0)
        assert "active repetitions done" in run["end_reason"]
        reps = s.get(f"/api/v1/sessions/{run_id}/repetitions")
        assert len(reps) == 2 * 5
        first = [x for x in reps if x["repetition"] == 1]
        second = [x for x in reps if x["repetition"] == 2]
        assert all(x["assistance"] == 1.0 and x["initiated_by"] == "patient" for x in first)
        # The patient reached the target: the assistance decayed by the forgetting factor.
        assert all(x["success"] for x in first)
        assert all(abs(x["assistance"] - 0.9) < 1e-9 for x in second)
        pdf = s.http.get(f"/api/v1/sessions/{run_id}/report.pdf", headers=s.auth)
        assert pdf.status_code == 200 and pdf.content.startswith(b"%PDF")
        progress = s.http.get(f"/api/v1/patients/{s.patient_id}/report.pdf", headers=s.auth)
        assert progress.status_code == 200, progress.text
    engine = make_engine(url)
    with Session(engine) as db:
        run_row = db.get(SessionRun, run_id)
        assert run_row is not None
        text = session_summary(session_record(db, run_row))
    engine.dispose()
    assert "2 repetitions were scored and 2 reached the target" in text
    assert "from 100% in the first to 90% in the last" in text


def test_bad_active_parameters_are_named_and_nothing_is_stored(tmp_path: Path) -> None:
    _url, settings, password, station_id = _server(tmp_path)
    two_channels = EmgPlayer(0.1, channels=2)
    slow = EmgPlayer(0.1, rate_hz=500.0)
    cases: list[tuple[dict[str, Any], list[str]]] = [
        ({"intent": "emg"}, ["parameters", "emg"]),
        ({"intent": "emg", "emg": {"name": two_channels.name}}, ["parameters", "emg", "channels"]),
        ({"intent": "emg", "emg": {"name": slow.name}}, ["parameters", "emg", "rate_hz"]),
        (
            {"intent": "emg", "emg": {"name": "pamdash-nobody", "stream_type": None}},
            ["parameters", "emg", "name"],
        ),
        ({"target_rad": 2.4}, ["parameters", "target_rad"]),
        (
            {"assistance": {"forgetting": 0.5, "error_gain": 1.7}},
            ["parameters", "assistance", "error_gain"],
        ),
        (
            {"intent": "emg", "emg": {"name": "x", "onset_ratio": 2.0, "offset_ratio": 3.0}},
            ["parameters", "emg", "offset_ratio"],
        ),
    ]
    with running(create_app(settings)) as base, Server(base, password, station_id) as s:
        for params, loc in cases:
            r = _start(s, **params)
            assert r.status_code == 422, (params, r.text)
            detail = r.json()["detail"][0]
            assert detail["loc"][1:] == loc, (params, detail)
            assert detail["msg"]
        assert s.get("/api/v1/sessions") == []  # not even a failed start: nothing stored


def test_an_emg_stream_that_stops_pauses_the_session_named(tmp_path: Path) -> None:
    _url, settings, password, station_id = _server(tmp_path)
    player = EmgPlayer(30.0, stop_at_s=5.0)
    with running(create_app(settings)) as base, Server(base, password, station_id) as s:
        player.start()
        r = _start(s, intent="emg", emg={"name": player.name}, start_after_s=60.0)
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        run = s.wait_status(run_id, "paused", 20.0)
        assert "EMG" in run["pause_reason"] and "stopped" in run["pause_reason"]
        events = s.get(f"/api/v1/sessions/{run_id}/events")
        assert any(e["alarm"] == "source_pause" and "EMG" in e["message"] for e in events)
        r = s.http.post(f"/api/v1/sessions/{run_id}/stop", headers=s.auth, json={})
        assert r.status_code == 200, r.text
    player.stop()
