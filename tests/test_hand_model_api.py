"""The start-up identification through the sessions API (issue 12 part 4): on by default,
stored with the run, shown while it runs, reusable by the next session, refused where it
cannot apply. Real ASGI app, real loop process, the simulated glove."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from tests.api_helpers import ApiRig, api_rig

V = "/api/v1"
PASSIVE = {"mode": "passive", "peak_rad": 1.0, "period_s": 4.0, "repetitions": 1}


def _start(rig: ApiRig, t: dict[str, str], patient: int, **controller: Any) -> Any:
    body: dict[str, Any] = {
        "patient_id": patient,
        "station_id": rig.station_id,
        "parameters": PASSIVE,
    }
    if controller:
        body["controller"] = controller
    return rig.client.post(f"{V}/sessions", headers=t, json=body)


def _until_ended(rig: ApiRig, t: dict[str, str], run: int) -> tuple[dict[str, Any], list[float]]:
    """Poll until the session ends; its last state and every ``identifying`` seen."""
    seen: list[float] = []
    deadline = time.monotonic() + 60.0
    while (got := rig.client.get(f"{V}/sessions/{run}", headers=t).json())["status"] == "running":
        if got["identifying"] is not None:
            seen.append(got["identifying"])
        assert time.monotonic() < deadline, got
        time.sleep(0.25)
    return got, seen


def test_a_session_identifies_the_hand_stores_it_and_the_next_reuses_it(
    database_url: str, tmp_path: Path
) -> None:
    with api_rig(database_url, tmp_path, unattended_pause_s=120.0, identify_hand=True) as rig:
        # The glove's time 5 times the wall clock's: the protocol and the 4 s of tracking
        # are the glove's (``active_s``), in less of the suite's time.
        driver = {"type": "simulated", "speed": 5.0}
        r = rig.client.patch(
            f"{V}/stations/{rig.station_id}", headers=rig.admin(), json={"driver": driver}
        )
        assert r.status_code == 200, r.text
        _, t = rig.therapist("t.hand")
        patient = rig.patient(t, "P-HAND")
        # Nothing to reuse yet: named, nothing started.
        r = _start(rig, t, patient, hand_model="previous")
        assert r.status_code == 422, r.text
        assert r.json()["detail"][0]["loc"] == ["body", "controller", "hand_model"]
        assert "no earlier session" in r.json()["detail"][0]["msg"]
        # A controller without a hand model cannot identify one.
        r = _start(rig, t, patient, name="rbfnno", hand_model="identify")
        assert r.status_code == 422 and "no hand model" in r.text, r.text
        listed = rig.client.get(f"{V}/sessions", headers=t, params={"patient_id": patient})
        assert listed.json() == []

        r = _start(rig, t, patient)  # the default: pamdash, identify first
        assert r.status_code == 201, r.text
        first = r.json()["id"]
        got, seen = _until_ended(rig, t, first)
        assert got["status"] == "completed", got
        assert seen and max(seen) > 0.2 and all(0.0 <= p < 1.0 for p in seen), seen
        hand = got["hand_model"]
        assert hand["source"] == "identified"
        assert all(f["determined"] for f in hand["fingers"].values()), hand
        assert all(f["flexion_stiffness_n_m_rad"] > 0 for f in hand["fingers"].values())
        # Tracking statistics leave the protocol out: one repetition, tracked for its 4 s.
        assert all(s["repetitions"] == 1 for s in got["statistics"]), got["statistics"]
        assert 3.5 <= got["active_s"] <= 5.0, got["active_s"]
        events = rig.client.get(f"{V}/sessions/{first}/events", headers=t).json()
        identified = [e for e in events if e["alarm"] == "hand_identified"]
        assert len(identified) == 1 and "thumb stiffness" in identified[0]["message"]

        r = _start(rig, t, patient, hand_model="previous")
        assert r.status_code == 201, r.text
        second, seen = _until_ended(rig, t, r.json()["id"])
        assert not seen  # no protocol: it started from the stored hand
        assert second["hand_model"]["source"] == f"session {first}"
        assert second["hand_model"]["fingers"] == hand["fingers"]
