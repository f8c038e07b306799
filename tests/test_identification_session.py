"""An identification session from the API, end to end: a real uvicorn, the loop process,
the simulated glove on a twin the fit is not told about; the session's samples CSV, fitted
by ``pamdash twin fit``, gives that twin back within tests/test_twin_fit.py's tolerances.

The simulated glove runs its time 20 times as fast as the wall clock (``speed``, on a
:class:`~hardware.clock.PacedClock`): the protocol's 272 s of glove time in about 14 s, through
the same loop process, recorder and export as a session in real time.
"""

from __future__ import annotations

import io
import json
import time
from pathlib import Path

import numpy as np
import pytest

from backend.app import create_app
from pamcore.identification import identification_commands, plant_toml
from pamcore.plant_config import PlantConfig
from tests.api_helpers import prepare
from tests.live_server import running
from tests.test_live import Server
from tests.test_twin_fit import HIDDEN_SEED, _check_recovery, _hidden_plant, _run

SPEED = 20.0


@pytest.mark.slow
def test_an_identification_session_records_what_twin_fit_recovers(tmp_path: Path) -> None:
    hidden = _hidden_plant(HIDDEN_SEED)
    plant_file = tmp_path / "hidden.toml"
    plant_file.write_text(plant_toml(hidden))
    settings, password, station_id = prepare(
        f"sqlite:///{tmp_path / 'pamdash.db'}", tmp_path, unattended_pause_s=600.0
    )
    with running(create_app(settings)) as base:
        server = Server(base, password, station_id)
        admin = server.token("admin", password)
        driver = {
            "type": "simulated",
            "plant": str(plant_file),
            "seed": HIDDEN_SEED,
            "speed": SPEED,
        }
        r = server.http.patch(
            f"/api/v1/stations/{station_id}", headers=admin, json={"driver": driver}
        )
        assert r.status_code == 200, r.text
        r = server.http.post(
            "/api/v1/sessions",
            headers=server.auth,
            json={
                "patient_id": server.patient_id,
                "station_id": station_id,
                "parameters": {"mode": "identification"},
            },
        )
        assert r.status_code == 201, r.text
        run = r.json()
        assert run["mode"] == "identification" and run["controller"] == "open-loop"
        seen: list[float] = []
        deadline = time.monotonic() + 20 * identification_commands().duration_s / SPEED
        while time.monotonic() < deadline:
            now = server.get(f"/api/v1/sessions/{run['id']}")
            if now["status"] != "running":
                break
            if now["progress_percent"] is not None:
                seen.append(now["progress_percent"])
            time.sleep(0.2)
        assert now["status"] == "completed", now
        assert now["end_reason"] == "the identification protocol ran to its end"
        assert now["progress_percent"] == 100.0
        # progress rose through the run, in percent
        assert len(seen) > 20 and seen == sorted(seen) and 0.0 <= seen[0] < 10.0 and seen[-1] > 90.0
        csv = server.http.get(
            f"/api/v1/sessions/{run['id']}/samples", headers=server.auth, params={"format": "csv"}
        )
        assert csv.status_code == 200
        # Every period of the protocol was recorded, none dropped at this speed.
        t_s = np.loadtxt(io.StringIO(csv.text), delimiter=",", skiprows=1, usecols=0)
        assert len(t_s) >= round(identification_commands().duration_s / 0.01)
        np.testing.assert_allclose(np.diff(t_s), 0.01, atol=1e-6)
        recording = tmp_path / "identification.csv"
        recording.write_bytes(csv.content)
        server.http.close()
    out = tmp_path / "fitted.toml"
    rc, stdout = _run(["twin", "fit", str(recording), "--out", str(out), "--json"])
    assert rc == 0
    report = json.loads(stdout)
    undetermined = {name: r["undetermined"] for name, r in report["fingers"].items()}
    _check_recovery(PlantConfig.load(out), hidden, undetermined)
