"""A passive session through a real uvicorn: started by the API, streamed over a real
WebSocket at the display rate, paused, emergency-stopped, reset, and ended with
per-finger statistics in the database; on SQLite and PostgreSQL."""

from __future__ import annotations

import asyncio
import json
import sqlite3
import time
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import websockets

from backend.app import create_app
from tests.api_helpers import PASSWORD, prepare
from tests.live_server import running

pytestmark = pytest.mark.realtime

PASSIVE = {"mode": "passive", "peak_rad": 1.0, "period_s": 4.0, "repetitions": 2}


class Server:
    def __init__(self, base: str, admin_password: str, station_id: int) -> None:
        self.base = base
        self.http = httpx.Client(base_url=base, timeout=30.0)
        self.station_id = station_id
        admin = self.token("admin", admin_password)
        r = self.http.post(
            "/api/v1/users",
            headers=admin,
            json={
                "username": "t.live",
                "full_name": "T Live",
                "role": "therapist",
                "password": PASSWORD,
            },
        )
        assert r.status_code == 201, r.text
        self.auth = self.token("t.live", PASSWORD)
        r = self.http.post(
            "/api/v1/patients",
            headers=self.auth,
            json={
                "code": "P-LIVE",
                "affected_side": "right",
                "finger_lengths_mm": [60.0, 75.0, 80.0, 75.0, 60.0],
            },
        )
        self.patient_id = r.json()["id"]

    def __enter__(self) -> Server:
        return self

    def __exit__(self, *exc: object) -> None:
        self.http.close()

    def token(self, username: str, password: str) -> dict[str, str]:
        r = self.http.post("/api/v1/auth/token", json={"username": username, "password": password})
        return {"Authorization": f"Bearer {r.json()['access_token']}"}

    def start(self, **params: Any) -> dict[str, Any]:
        r = self.http.post(
            "/api/v1/sessions",
            headers=self.auth,
            json={
                "patient_id": self.patient_id,
                "station_id": self.station_id,
                "parameters": {**PASSIVE, **params},
            },
        )
        assert r.status_code == 201, r.text
        body: dict[str, Any] = r.json()
        return body

    def post(self, path: str) -> httpx.Response:
        return self.http.post(path, headers=self.auth)

    def get(self, path: str) -> Any:
        r = self.http.get(path, headers=self.auth)
        assert r.status_code == 200, r.text
        return r.json()

    def wait_status(self, run_id: int, status: str, timeout_s: float = 30.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            run: dict[str, Any] = self.get(f"/api/v1/sessions/{run_id}")
            if run["status"] == status:
                return run
            time.sleep(0.1)
        raise AssertionError(f"session {run_id} not {status}: {run}")


@pytest.fixture
def server(database_url: str, tmp_path: Path) -> Iterator[Server]:
    settings, password, station_id = prepare(database_url, tmp_path, unattended_pause_s=60.0)
    with running(create_app(settings)) as base, Server(base, password, station_id) as s:
        yield s


async def _watch(
    base: str, run_id: int, headers: dict[str, str], seconds: float
) -> list[dict[str, Any]]:
    url = base.replace("http", "ws") + f"/api/v1/sessions/{run_id}/live"
    got: list[dict[str, Any]] = []
    async with websockets.connect(url, additional_headers=headers) as ws:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                got.append(json.loads(await asyncio.wait_for(ws.recv(), end - time.monotonic())))
            except (TimeoutError, websockets.ConnectionClosed):
                break
    return got


@pytest.mark.slow
def test_a_passive_session_streams_and_ends_with_statistics(server: Server) -> None:
    run = server.start()
    assert run["status"] == "running"
    got = asyncio.run(_watch(server.base, run["id"], server.auth, 3.0))
    samples = [m for m in got if m["type"] == "sample"]
    rate = len(samples) / 3.0
    assert 30 <= rate <= 60, rate  # downsampled from the loop's 100 Hz to the display rate
    assert max(m["desired_rad"][1] for m in samples) > 0.3  # the trajectory moves
    assert max(m["measured_rad"][1] for m in samples) > 0.2  # and the finger follows
    assert all(m["status"] == "running" for m in samples)
    # The 3D hand of the station, through the authorised proxy only.
    view = f"/api/v1/stations/{server.station_id}/view/"
    page = server.http.get(view, headers=server.auth)
    assert page.status_code == 200 and "html" in page.headers["content-type"]
    assert server.http.get(view).status_code == 401
    done = server.wait_status(run["id"], "completed", 30.0)
    stats = {s["finger"]: s for s in done["statistics"]}
    assert set(stats) == {"thumb", "index", "middle", "ring", "little"}
    for s in stats.values():
        assert s["samples"] > 700  # 8 s at 100 Hz, some lost to start-up at most
        assert 0 < s["rmse_rad"] < 0.5 and s["max_error_rad"] >= s["rmse_rad"]
    assert stats["index"]["repetitions"] == 2
    samples_json = server.get(f"/api/v1/sessions/{run['id']}/samples")
    assert len(samples_json["t_s"]) == stats["index"]["samples"]
    thin = server.get(f"/api/v1/sessions/{run['id']}/samples?points=100")
    assert len(thin["t_s"]) <= 100 and thin["t_s"] == samples_json["t_s"][:: thin["every"]]
    csv = server.http.get(
        f"/api/v1/sessions/{run['id']}/samples", params={"format": "csv"}, headers=server.auth
    )
    assert csv.headers["content-type"].startswith("text/csv")
    lines = csv.text.splitlines()
    assert (
        lines[0].startswith("t_s,thumb_desired_rad,") and len(lines) == len(samples_json["t_s"]) + 1
    )
    # A finished session cannot be started again or resumed.
    assert server.post(f"/api/v1/sessions/{run['id']}/resume").status_code == 409


def test_emergency_stop_vents_and_latches_until_a_reset(server: Server) -> None:
    run = server.start(repetitions=20)
    rid = run["id"]
    time.sleep(1.5)
    r = server.post(f"/api/v1/sessions/{rid}/emergency-stop")
    assert r.status_code == 200 and r.json()["status"] == "faulted"
    got = asyncio.run(_watch(server.base, rid, server.auth, 1.0))
    late = [m for m in got if m["type"] == "sample"][-10:]
    assert late and all(m["safety_state"] == "faulted" for m in late)
    assert all(max(m["command_a_kpa"]) == 0 and max(m["command_b_kpa"]) == 0 for m in late)
    # The trajectory stands still while faulted: after the reset it goes on from there.
    assert all(m["desired_rad"] == late[0]["desired_rad"] for m in late)
    resume = server.post(f"/api/v1/sessions/{rid}/resume")
    assert resume.status_code == 409 and resume.json()["detail"]["status"] == "faulted"
    reset = server.post(f"/api/v1/sessions/{rid}/reset").json()
    assert reset["status"] == "paused" and "reset by" in reset["pause_reason"]
    resumed = server.post(f"/api/v1/sessions/{rid}/resume").json()
    assert resumed["status"] == "running" and resumed["pause_reason"] is None
    paused = server.post(f"/api/v1/sessions/{rid}/pause").json()
    assert paused["status"] == "paused" and paused["pause_reason"].startswith("by ")
    stopped = server.post(f"/api/v1/sessions/{rid}/stop").json()
    assert stopped["status"] == "aborted" and "stopped by" in stopped["end_reason"]
    assert (
        stopped["active_s"]
        < (
            datetime.fromisoformat(stopped["ended_at"])
            - datetime.fromisoformat(stopped["started_at"])
        ).total_seconds()
    )  # the faulted and paused time is not tracking time
    alarms = [e["alarm"] for e in server.get(f"/api/v1/sessions/{rid}/events")]
    assert "emergency_stop" in alarms and "reset" in alarms and "paused" in alarms
    assert server.post(f"/api/v1/sessions/{rid}/stop").status_code == 409
    # Stopped while faulted, it ends faulted, with the fault as its reason.
    again = server.start(repetitions=20)["id"]
    assert server.post(f"/api/v1/sessions/{again}/emergency-stop").json()["status"] == "faulted"
    ended = server.post(f"/api/v1/sessions/{again}/stop").json()
    assert ended["status"] == "faulted" and "stopped by" in ended["end_reason"]


def test_a_second_session_on_a_busy_station_is_409(server: Server) -> None:
    run = server.start(repetitions=20)
    r = server.http.post(
        "/api/v1/sessions",
        headers=server.auth,
        json={
            "patient_id": server.patient_id,
            "station_id": server.station_id,
            "parameters": PASSIVE,
        },
    )
    assert r.status_code == 409 and r.json()["detail"]["run_id"] == run["id"]
    beyond = server.http.post(
        "/api/v1/sessions",
        headers=server.auth,
        json={
            "patient_id": server.patient_id,
            "station_id": server.station_id,
            "parameters": {**PASSIVE, "peak_rad": 2.4},
        },
    )
    assert beyond.status_code in (409, 422)
    server.post(f"/api/v1/sessions/{run['id']}/stop")


def test_a_session_nobody_watches_pauses_and_says_why(database_url: str, tmp_path: Path) -> None:
    settings, password, station_id = prepare(database_url, tmp_path, unattended_pause_s=1.0)
    with running(create_app(settings)) as base, Server(base, password, station_id) as s:
        run = s.start(repetitions=20)
        paused = s.wait_status(run["id"], "paused", 10.0)
        assert paused["status"] == "paused"
        events = s.get(f"/api/v1/sessions/{run['id']}/events")
        unattended = [e for e in events if e["alarm"] == "unattended"]
        assert unattended and "no one has watched" in unattended[0]["message"]
        s.post(f"/api/v1/sessions/{run['id']}/stop")


@pytest.mark.alone  # its timing failed beside another test worker (pytest -n 2)
@pytest.mark.slow
def test_a_locked_database_delays_the_recording_but_loses_nothing(tmp_path: Path) -> None:
    database = tmp_path / "pamdash.db"
    settings, password, station_id = prepare(
        f"sqlite:///{database}", tmp_path, unattended_pause_s=60.0
    )
    with running(create_app(settings)) as base, Server(base, password, station_id) as s:
        run = s.start(repetitions=20)
        time.sleep(1.0)
        blocker = sqlite3.connect(database, timeout=10.0)
        blocker.execute("BEGIN EXCLUSIVE")  # another program holds the write lock for 7 s
        time.sleep(7.0)
        blocker.rollback()
        blocker.close()
        time.sleep(1.5)
        assert s.get(f"/api/v1/sessions/{run['id']}")["status"] == "running"
        stopped = s.post(f"/api/v1/sessions/{run['id']}/stop")
        assert stopped.status_code == 200 and stopped.json()["status"] == "aborted"
        t = np.asarray(s.get(f"/api/v1/sessions/{run['id']}/samples")["t_s"])
        assert t[-1] > 9.0
        assert np.max(np.diff(t)) < 0.1  # no second of samples lost while the lock was held
