"""The crash test: a running session, the server hung (SIGSTOP) and then killed with
SIGKILL, restarted.

Samples up to the last second are in the database, the session is aborted with
statistics, and the glove was vented: the control-loop process notices its
parent is gone, vents, says so and exits (even with its queues' pipes full). On SQLite
and PostgreSQL, with the real ``pamdash serve`` command.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO

import httpx
import pytest

from backend.storage.database import upgrade
from tests.api_helpers import PASSWORD
from tests.live_server import free_port

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

PAMDASH = str(Path(sys.executable).with_name("pamdash"))


def _serve(env: dict[str, str], log: IO[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [PAMDASH, "serve"], env=env, stdout=log, stderr=subprocess.STDOUT, text=True
    )


def _wait_up(base: str, proc: subprocess.Popen[str], timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the server exited"
        try:
            if httpx.get(f"{base}/api/v1/health", timeout=1.0).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    raise AssertionError("the server did not come up")


def _descendants(pid: int) -> list[int]:
    """The processes under ``pid``, its children's children too (Linux ``/proc``): the
    control loop is forked by multiprocessing's fork server, a child of the server."""
    tasks = Path(f"/proc/{pid}/task").glob("*/children")
    children = [int(c) for f in tasks for c in f.read_text().split()]
    return children + [d for c in children for d in _descendants(c)]


def _running(pid: int) -> bool:
    """Whether ``pid`` is alive and not a zombie waiting to be reaped."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def test_sigkill_mid_session_loses_at_most_a_second(database_url: str, tmp_path: Path) -> None:
    upgrade(database_url)
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    env = {
        **os.environ,
        "DATABASE_URL": database_url,
        "PAMDASH_DATA_DIR": str(tmp_path),
        "PAMDASH_PORT": str(port),
        "PAMDASH_HAND_VIEW_PORT": "0",
        "PAMDASH_STOP_PORT": "0",
        "PAMDASH_UNATTENDED_PAUSE_S": "600",
        "PAMDASH_IDENTIFY_HAND": "false",
    }
    log_path = tmp_path / "server.log"
    with log_path.open("w") as log:
        server = _serve(env, log)
        try:
            _wait_up(base, server)
            printed = log_path.read_text()
            # Into a log only where the password is, never the password (issue 13)
            secret = tmp_path / "password-admin.txt"
            assert f"its password is in {secret.resolve()}" in printed, printed
            assert secret.stat().st_mode & 0o777 == 0o600
            password = secret.read_text().strip()
            assert password not in printed
            http = httpx.Client(base_url=base, timeout=30.0)
            admin = {
                "Authorization": "Bearer "
                + http.post(
                    "/api/v1/auth/token", json={"username": "admin", "password": password}
                ).json()["access_token"]
            }
            http.post(
                "/api/v1/users",
                headers=admin,
                json={
                    "username": "t.crash",
                    "full_name": "T",
                    "role": "therapist",
                    "password": PASSWORD,
                },
            )
            t = {
                "Authorization": "Bearer "
                + http.post(
                    "/api/v1/auth/token", json={"username": "t.crash", "password": PASSWORD}
                ).json()["access_token"]
            }
            pid = http.post(
                "/api/v1/patients",
                headers=t,
                json={
                    "code": "P-CRASH",
                    "affected_side": "left",
                    "finger_lengths_mm": [60, 75, 80, 75, 60],
                },
            ).json()["id"]
            station = http.get("/api/v1/stations", headers=t).json()[0]["id"]
            r = http.post(
                "/api/v1/sessions",
                headers=t,
                json={
                    "patient_id": pid,
                    "station_id": station,
                    "parameters": {
                        "mode": "passive",
                        "peak_rad": 1.0,
                        "period_s": 6.0,
                        "repetitions": 50,
                    },
                },
            )
            assert r.status_code == 201, r.text
            run_id = r.json()["id"]
            started = time.monotonic()
            time.sleep(4.0)
            ran_s = time.monotonic() - started
            loops = _descendants(server.pid)
            assert loops, "no control-loop process under the server"
            # The server hangs first (nobody drains the loop's queues, their pipes fill up),
            # then it is killed: the loop must still vent and its process end.
            server.send_signal(signal.SIGSTOP)
            time.sleep(2.0)
            server.send_signal(signal.SIGKILL)
            server.wait(10)
            http.close()
        finally:
            if server.poll() is None:
                server.kill()
        # The orphaned control loop vents and exits on its own.
        deadline = time.monotonic() + 10.0
        while "glove vented" not in log_path.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert "control loop stopped: glove vented" in log_path.read_text()
        while any(_running(p) for p in loops) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [p for p in loops if _running(p)]
        for p in left:  # not to leave it behind on the machine
            os.kill(p, signal.SIGKILL)
        assert not left, "the orphaned control loop did not exit"

        again = _serve(env, log)
        try:
            _wait_up(base, again)
            http = httpx.Client(base_url=base, timeout=30.0)
            t = {
                "Authorization": "Bearer "
                + http.post(
                    "/api/v1/auth/token", json={"username": "t.crash", "password": PASSWORD}
                ).json()["access_token"]
            }
            run = http.get(f"/api/v1/sessions/{run_id}", headers=t).json()
            assert run["status"] == "aborted" and "server stopped" in run["end_reason"]
            samples = http.get(f"/api/v1/sessions/{run_id}/samples", headers=t).json()
            stored_s = samples["t_s"][-1]
            # At most the last second (plus start-up slack) was lost.
            assert stored_s >= ran_s - 1.0 - 0.5, (stored_s, ran_s)
            index = next(s for s in run["statistics"] if s["finger"] == "index")
            assert index["samples"] == len(samples["t_s"]) and index["rmse_rad"] is not None
            http.close()
        finally:
            again.send_signal(signal.SIGTERM)
            again.wait(30)
