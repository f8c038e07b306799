"""The emergency stop's line (issue 13: "emergency stop on a path that overload cannot
delay"): a process of its own on a port of its own that vents a station's glove by
signalling its loop process (``backend.sessions.stop_line``, ``docs/safety.md``).

A real server's lifespan starts the real line process; the requests go to it over real
HTTP on loopback; a passive session's real loop process is what it signals.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx2
import pytest

from backend.sessions.stop_line import LoopTargets, Target, start_time
from tests.api_helpers import LONG_PASSIVE as PASSIVE
from tests.api_helpers import PASSWORD, ApiRig, api_rig

pytestmark = [pytest.mark.realtime, pytest.mark.slow]


@dataclass
class Line:
    rig: ApiRig
    db_path: Path
    url: str
    auth: dict[str, str]
    """The patient's therapist."""
    bystander: dict[str, str]
    """A therapist the patient is not assigned to."""

    def start(self, code: str) -> int:
        patient = self.rig.patient(self.auth, code)
        body = {"patient_id": patient, "station_id": self.rig.station_id, "parameters": PASSIVE}
        r = self.rig.client.post("/api/v1/sessions", headers=self.auth, json=body)
        assert r.status_code == 201, r.text
        run_id: int = r.json()["id"]
        return run_id

    def wait_status(self, run_id: int, status: str, timeout_s: float = 5.0) -> dict[str, object]:
        deadline = time.monotonic() + timeout_s
        while True:
            run = self.rig.client.get(f"/api/v1/sessions/{run_id}", headers=self.auth).json()
            if run["status"] == status or time.monotonic() > deadline:
                assert run["status"] == status, run
                return dict(run)
            time.sleep(0.05)

    def end(self, run_id: int) -> None:
        r = self.rig.client.post(f"/api/v1/sessions/{run_id}/stop", headers=self.auth)
        assert r.status_code == 200, r.text


@pytest.fixture(scope="module")
def line(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Line]:
    d = tmp_path_factory.mktemp("line")
    db_path = d / "pamdash.db"
    with api_rig(
        f"sqlite:///{db_path}", d, unattended_pause_s=600.0, stop_line=True, stop_port=0
    ) as rig:
        _, auth = rig.therapist("t.line")
        _, bystander = rig.therapist("t.bystander")
        r = rig.client.get("/api/v1/auth/me", headers=auth)
        port = r.json()["stop_line_port"]
        assert isinstance(port, int) and port > 0, r.text
        yield Line(rig, db_path, f"http://127.0.0.1:{port}", auth, bystander)


def test_anyone_logged_in_vents_a_station_on_the_line_and_the_run_faults_in_their_name(
    line: Line,
) -> None:
    """With another writer holding SQLite's lock: the line only reads."""
    run_id = line.start("P-LINE-1")
    station = line.rig.station_id
    lock = sqlite3.connect(line.db_path, timeout=0.1)
    lock.execute("BEGIN IMMEDIATE")
    try:
        t0 = time.monotonic()
        r = httpx2.post(f"{line.url}/stations/{station}/emergency-stop", headers=line.bystander)
        took = time.monotonic() - t0
    finally:
        lock.rollback()
        lock.close()
    assert r.status_code == 200, r.text
    assert r.json() == {"station_id": station, "run_id": run_id, "signalled": True}
    assert took < 1.0, f"the line waited {took:.2f} s"
    run = line.wait_status(run_id, "faulted")
    assert "emergency_stop" in str(run["fault"]), run
    # The loop vented on the signal: its own event comes through the session's pump, which
    # may be after the session shows faulted.
    deadline = time.monotonic() + 5.0
    events: list[dict[str, str]] = []
    while not any("SIGUSR1" in e["message"] for e in events):
        assert time.monotonic() < deadline, events
        time.sleep(0.05)
        url = f"/api/v1/sessions/{run_id}/events"
        events = line.rig.client.get(url, headers=line.auth).json()
    deadline = time.monotonic() + 5.0
    audited = 0
    while audited == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
        with sqlite3.connect(line.db_path) as db:
            (audited,) = db.execute(
                "SELECT count(*) FROM audit_log WHERE username = 't.bystander' AND detail LIKE ?",
                (f"session {run_id} on station%emergency-stop (stop line)",),
            ).fetchone()
    assert audited == 1
    line.end(run_id)


def test_the_line_stops_a_session_by_run_and_forgets_it_once_it_ends(line: Line) -> None:
    run_id = line.start("P-LINE-2")
    r = httpx2.post(f"{line.url}/sessions/{run_id}/emergency-stop", headers=line.auth)
    assert r.status_code == 200, r.text
    assert r.json()["run_id"] == run_id
    line.wait_status(run_id, "faulted")
    line.end(run_id)
    deadline = time.monotonic() + 5.0
    while True:  # the server tells the line once the session has ended
        r = httpx2.post(f"{line.url}/sessions/{run_id}/emergency-stop", headers=line.auth)
        if r.status_code == 409 or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert r.status_code == 409, r.text
    assert r.json() == {"detail": f"no session is running on session {run_id}"}
    r = httpx2.post(f"{line.url}/stations/{line.rig.station_id}/emergency-stop", headers=line.auth)
    assert r.status_code == 409, r.text
    assert "no session is running on station" in r.json()["detail"]


def test_the_line_refuses_who_is_not_logged_in_and_a_cookie_without_its_csrf_token(
    line: Line,
) -> None:
    run_id = line.start("P-LINE-3")
    stop = f"{line.url}/stations/{line.rig.station_id}/emergency-stop"
    assert httpx2.post(stop).status_code == 401
    assert httpx2.post(stop, headers={"Authorization": "Bearer forged"}).status_code == 401
    r = httpx2.post(stop, headers=line.auth, content=b"x" * 257)
    assert r.status_code == 413, r.text

    # The dashboard's login: the session cookie and its CSRF token.
    r = line.rig.client.post(
        "/api/v1/auth/login", json={"username": "t.line", "password": PASSWORD}
    )
    cookie = {"Cookie": f"pamdash_session={r.cookies['pamdash_session']}"}
    csrf = r.json()["csrf_token"]
    dashboard = {"Origin": "http://127.0.0.1:8000", **cookie}
    r = httpx2.post(stop, headers=dashboard)
    assert r.status_code == 403 and "CSRF" in r.json()["detail"], r.text
    r = httpx2.post(stop, headers={**cookie, "Origin": "http://evil.example"}, content=csrf)
    assert r.status_code == 403 and "another host" in r.json()["detail"], r.text
    assert line.wait_status(run_id, "running")
    r = httpx2.post(stop, headers={**dashboard, "Content-Type": "text/plain"}, content=csrf)
    assert r.status_code == 200, r.text
    assert r.headers["access-control-allow-origin"] == "http://127.0.0.1:8000"
    assert r.headers["access-control-allow-credentials"] == "true"
    line.wait_status(run_id, "faulted")
    line.end(run_id)


def test_the_dashboard_may_reach_the_line(line: Line) -> None:
    """The page's Content-Security-Policy names the line's origin in ``connect-src``."""
    port = line.url.rsplit(":", 1)[1]
    r = line.rig.client.get("/api/v1/auth/me", headers={**line.auth, "Host": "bed-3.clinic"})
    assert f"connect-src 'self' http://bed-3.clinic:{port};" in r.headers["content-security-policy"]
    r = httpx2.get(f"{line.url}/health")
    assert r.json() == {"status": "ok"}
    assert line.rig.client.get("/api/v1/health").json()["stop_line"] == "listening"


TRAPS_USR1 = (
    "import signal, sys, time\n"
    "signal.signal(signal.SIGUSR1, lambda *_: (print('USR1', flush=True), sys.exit(0)))\n"
    "print('ready', flush=True)\n"
    "time.sleep(30)\n"
)


def test_the_line_never_signals_a_process_that_only_has_the_id_the_server_named() -> None:
    """A loop process that ended and whose id another process took: its start time differs,
    so the line holds no pidfd for it and signals nothing; the process it was told of, with
    the right start time, gets SIGUSR1."""
    command = [sys.executable, "-c", TRAPS_USR1]
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True) as proc:
        assert proc.stdout is not None and proc.stdout.readline() == "ready\n"
        started = start_time(proc.pid)
        assert started is not None
        targets = LoopTargets()
        targets.replace([Target(1, 10, proc.pid, started + 1)])  # another process's start
        assert targets.signal(1, None) is None
        assert proc.poll() is None
        right = Target(1, 10, proc.pid, started)
        targets.replace([right])
        assert targets.signal(1, None) == right
        assert proc.stdout.readline() == "USR1\n"
        assert proc.wait(5) == 0
        assert targets.signal(1, None) is None  # gone: nothing to signal, no error
        targets.close()


def test_a_dead_line_shows_in_health_and_the_api_s_stop_still_works(
    tmp_path: Path,
) -> None:
    """The line's process killed: ``/health`` says ``down`` (for monitoring), and the
    dashboard's other path, the API, still vents."""
    with api_rig(
        f"sqlite:///{tmp_path / 'pamdash.db'}", tmp_path, stop_line=True, stop_port=0
    ) as rig:
        _, auth = rig.therapist("t.dead-line")
        patient = rig.patient(auth, "P-DEAD-LINE")
        body = {"patient_id": patient, "station_id": rig.station_id, "parameters": PASSIVE}
        r = rig.client.post("/api/v1/sessions", headers=auth, json=body)
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        stop_line = rig.client.app.state.stop_line  # type: ignore[attr-defined]
        os.kill(stop_line.pid, signal.SIGKILL)
        deadline = time.monotonic() + 5.0
        while stop_line.alive and time.monotonic() < deadline:
            time.sleep(0.05)
        assert rig.client.get("/api/v1/health").json()["stop_line"] == "down"
        r = rig.client.post(f"/api/v1/sessions/{run_id}/emergency-stop", headers=auth)
        assert r.status_code == 200 and r.json()["status"] == "faulted", r.text
        rig.client.post(f"/api/v1/sessions/{run_id}/stop", headers=auth)
