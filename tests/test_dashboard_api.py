"""What the dashboard's remaining pages need from the API, on SQLite and PostgreSQL: the
audit log for admins, plans that can be edited, a peak per finger, and the therapist's
record (notes, pain, why it was stopped) in the PDF and FHIR exports."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from fhir.resources.R4B.bundle import Bundle
from pypdf import PdfReader
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.sessions.schemas import ControllerSettings, PassiveParameters
from backend.sessions.service import passive_spec
from backend.storage.models import AuditEntry, Patient
from tests.api_helpers import ApiRig, api_rig
from tests.report_helpers import SyntheticSession, store_session

V = "/api/v1"
PASSIVE = {"mode": "passive", "peak_rad": 1.0, "period_s": 8.0, "repetitions": 3}
ROM = {"flexion_rad": [0.96, 1.6, 1.7, 1.6, 1.5], "extension_rad": [0.3] * 5}
SLOT = {"starts_at": "2026-12-15T09:00:00+01:00", "ends_at": "2026-12-15T09:30:00+01:00"}


@pytest.fixture
def rig(database_url: str, tmp_path: Path) -> Iterator[ApiRig]:
    with api_rig(database_url, tmp_path) as r:
        yield r


def _audit_rows(rig: ApiRig) -> list[AuditEntry]:
    engine = rig.client.app.state.engine  # type: ignore[attr-defined]
    with Session(engine) as db:
        return list(db.scalars(select(AuditEntry).order_by(AuditEntry.id)))


# -- the audit log ---------------------------------------------------------------------------


def test_the_audit_log_is_paged_filtered_and_exported_for_admins_only(rig: ApiRig) -> None:
    c = rig.client
    _, t = rig.therapist("t.audit")
    _, other = rig.therapist("t.other")
    mine = rig.patient(t, "P-AUD-1")
    theirs = rig.patient(other, "P-AUD-2")
    for _ in range(3):
        assert c.get(f"{V}/patients/{mine}", headers=t).status_code == 200
    assert c.get(f"{V}/patients/{theirs}", headers=t).status_code == 403  # denied, audited
    admin = rig.admin()

    everything = c.get(f"{V}/audit", headers=admin, params={"limit": 2})
    assert everything.status_code == 200, everything.text
    page = everything.json()
    assert page["limit"] == 2 and len(page["entries"]) == 2 and page["total"] > 5
    ids = [e["id"] for e in page["entries"]]
    assert ids == sorted(ids, reverse=True)  # newest first
    # Pages stay put while entries come in (reading the log is one).
    older = {"limit": 2, "before_id": page["next_before_id"]}
    second = c.get(f"{V}/audit", headers=admin, params=older).json()
    assert page["next_before_id"] == ids[-1]
    assert [e["id"] for e in second["entries"]] == [ids[-1] - 1, ids[-1] - 2]
    oldest = c.get(f"{V}/audit", headers=admin, params={"limit": 2, "before_id": 3}).json()
    assert [e["id"] for e in oldest["entries"]] == [2, 1] and oldest["next_before_id"] is None

    by_patient = c.get(f"{V}/audit", headers=admin, params={"patient_id": mine}).json()
    assert by_patient["entries"] and {e["patient_id"] for e in by_patient["entries"]} == {mine}
    assert {e["patient_code"] for e in by_patient["entries"]} == {"P-AUD-1"}
    reads = c.get(
        f"{V}/audit",
        headers=admin,
        params={"patient_id": mine, "username": "t.audit", "action": "read"},
    ).json()
    assert reads["total"] == 3 and {e["resource"] for e in reads["entries"]} == {"patient"}, reads
    denied = c.get(f"{V}/audit", headers=admin, params={"action": "denied"}).json()
    assert [(e["username"], e["patient_id"]) for e in denied["entries"]] == [("t.audit", theirs)]

    now = datetime.now(UTC)
    window = {"since": (now - timedelta(hours=1)).isoformat(), "until": now.isoformat()}
    recent = c.get(f"{V}/audit", headers=admin, params={**window, "patient_id": mine}).json()
    # Everything so far, and the two reads of the log filtered by this patient since.
    assert recent["total"] == by_patient["total"] + 2
    future = {"since": (now + timedelta(hours=1)).isoformat()}
    assert c.get(f"{V}/audit", headers=admin, params=future).json() == {
        "total": 0,
        "limit": 100,
        "entries": [],
        "next_before_id": None,
    }

    exported = c.get(f"{V}/audit", headers=admin, params={"patient_id": mine, "format": "csv"})
    assert exported.status_code == 200 and exported.headers["content-type"].startswith("text/csv")
    assert "attachment" in exported.headers["content-disposition"]
    rows = list(csv.DictReader(io.StringIO(exported.text)))
    assert len(rows) == recent["total"] + 1 and {r["patient_code"] for r in rows} == {"P-AUD-1"}

    # Reading the audit log is itself audited, with the filter it used.
    last = _audit_rows(rig)[-1]
    assert (last.username, last.action, last.resource) == ("admin", "read", "audit_log")
    assert last.patient_id == mine and "csv" in last.detail and f"patient_id={mine}" in last.detail

    # A name someone typed is never a spreadsheet formula in the export.
    formula = '=HYPERLINK("http://x")'
    plan = {"title": formula, "sessions_per_week": 1, "parameters": {**PASSIVE, "peak_rad": 0.5}}
    assert c.post(f"{V}/patients/{mine}/plans", headers=t, json=plan).status_code == 201
    exported = c.get(f"{V}/audit", headers=admin, params={"format": "csv", "action": "create"})
    details = [r["detail"] for r in csv.DictReader(io.StringIO(exported.text))]
    assert "'" + formula in details and not any(d.startswith("=") for d in details)


def test_the_audit_log_is_refused_to_therapists_and_bad_filters_are_named(rig: ApiRig) -> None:
    c = rig.client
    _, t = rig.therapist("t.nosy")
    before = len(_audit_rows(rig))
    refused = c.get(f"{V}/audit", headers=t)
    assert refused.status_code == 403 and "admin" in refused.json()["detail"]
    assert c.get(f"{V}/audit", headers=t, params={"format": "csv"}).status_code == 403
    assert c.get(f"{V}/audit").status_code == 401
    assert not [e for e in _audit_rows(rig)[before:] if e.resource == "audit_log"]
    admin = rig.admin()
    now = datetime.now(UTC).isoformat()
    for params, field in (
        ({"limit": 0}, "limit"),
        ({"limit": 501}, "limit"),
        ({"before_id": 0}, "before_id"),
        ({"action": "peek"}, "action"),
        ({"since": "2026-12-17T10:00:00"}, "since"),  # no time zone
        ({"since": now, "until": now}, "until"),
        ({"patient_id": "one"}, "patient_id"),
        ({"format": "xml"}, "format"),
    ):
        r = c.get(f"{V}/audit", headers=admin, params=params)
        assert r.status_code == 422, (params, r.text)
        assert r.json()["detail"][0]["loc"] == ["query", field], params


# -- plans -----------------------------------------------------------------------------------


def test_a_plan_is_edited_audited_and_checked_against_the_range(rig: ApiRig) -> None:
    c = rig.client
    _, t = rig.therapist("t.plan")
    _, stranger = rig.therapist("t.stranger")
    pid = rig.patient(t, "P-PLAN")
    other = rig.patient(t, "P-PLAN-2")
    assert c.post(f"{V}/patients/{pid}/range-of-motion", headers=t, json=ROM).status_code == 201
    within = {**PASSIVE, "peak_rad": 0.9}  # the thumb's range is 0.96 rad
    body = {"title": "Passive, 4 weeks", "sessions_per_week": 5, "parameters": within}
    plan = c.post(f"{V}/patients/{pid}/plans", headers=t, json=body).json()
    url = f"{V}/patients/{pid}/plans/{plan['id']}"

    r = c.patch(url, headers=t, json={"title": "Passive, 6 weeks", "sessions_per_week": 3})
    assert r.status_code == 200, r.text
    assert (r.json()["title"], r.json()["sessions_per_week"]) == ("Passive, 6 weeks", 3)
    assert r.json()["parameters"]["peak_rad"] == 0.9  # left out: unchanged
    moved = {**within, "finger_peaks_rad": {"ring": 1.5}}
    r = c.patch(url, headers=t, json={"parameters": moved})
    assert r.status_code == 200, r.text
    assert r.json()["parameters"]["finger_peaks_rad"] == {"ring": 1.5}
    edits = [e for e in _audit_rows(rig) if e.resource == "plan" and e.action == "update"]
    assert [e.detail for e in edits] == [
        f"plan {plan['id']}: sessions_per_week, title",
        f"plan {plan['id']}: parameters",
    ]

    stored = c.get(f"{V}/patients/{pid}/plans", headers=t).json()
    for bad, loc in (
        ({"parameters": {**PASSIVE, "peak_rad": 1.2}}, ["body", "parameters", "peak_rad"]),
        ({"sessions_per_week": 22}, ["body", "sessions_per_week"]),
        ({"title": ""}, ["body", "title"]),
        ({"mode": "passive"}, ["body", "mode"]),
    ):
        refused = c.patch(url, headers=t, json=bad)
        assert refused.status_code == 422, bad
        assert refused.json()["detail"][0]["loc"] == loc, refused.text
    beyond = c.patch(url, headers=t, json={"parameters": {**PASSIVE, "peak_rad": 1.2}})
    assert (
        "thumb" in beyond.json()["detail"][0]["msg"]
        and "55.0°" in beyond.json()["detail"][0]["msg"]
    )
    assert c.get(f"{V}/patients/{pid}/plans", headers=t).json() == stored  # nothing half-written

    assert c.patch(url, headers=stranger, json={"title": "mine"}).status_code == 403
    assert (
        c.patch(
            f"{V}/patients/{other}/plans/{plan['id']}", headers=t, json={"title": "x"}
        ).status_code
        == 404
    )
    assert (
        c.patch(f"{V}/patients/{pid}/plans/999999", headers=t, json={"title": "x"}).status_code
        == 404
    )
    # A new plan beyond the range is refused as a booking is.
    too_far = {**body, "parameters": {**within, "finger_peaks_rad": {"thumb": 1.0}}}
    r = c.post(f"{V}/patients/{pid}/plans", headers=t, json=too_far)
    assert r.status_code == 422
    assert r.json()["detail"][0]["loc"] == ["body", "parameters", "finger_peaks_rad", "thumb"]


# -- a peak per finger -----------------------------------------------------------------------


def test_each_finger_s_peak_is_checked_against_its_own_range(rig: ApiRig) -> None:
    c = rig.client
    _, t = rig.therapist("t.peaks")
    pid = rig.patient(t, "P-PEAKS")
    # The limits the forms check against: Table 2's until a range is measured, then it.
    table2 = c.get(f"{V}/patients/{pid}", headers=t).json()["flexion_limit_rad"]
    np.testing.assert_allclose(np.degrees(table2), [89.0, 118.0, 120.0, 119.0, 91.0])
    assert c.post(f"{V}/patients/{pid}/range-of-motion", headers=t, json=ROM).status_code == 201
    assert c.get(f"{V}/patients/{pid}", headers=t).json()["flexion_limit_rad"] == ROM["flexion_rad"]
    booking = {"patient_id": pid, "station_id": rig.station_id, **SLOT}
    # The thumb's range (0.96 rad) no longer caps the others: its own peak is lower.
    ok = {**PASSIVE, "peak_rad": 1.4, "finger_peaks_rad": {"thumb": 0.9, "middle": 1.65}}
    r = c.post(f"{V}/bookings", headers=t, json={**booking, "parameters": ok})
    assert r.status_code == 201, r.text
    assert r.json()["parameters"]["finger_peaks_rad"] == {"thumb": 0.9, "middle": 1.65}

    ring = {**PASSIVE, "finger_peaks_rad": {"thumb": 0.9, "ring": 1.7}}
    r = c.patch(f"{V}/bookings/{r.json()['id']}", headers=t, json={"parameters": ring})
    assert r.status_code == 422
    (error,) = r.json()["detail"]
    assert error["loc"] == ["body", "parameters", "finger_peaks_rad", "ring"]
    assert error["msg"].startswith("ring: 1.700 rad (97.4°)") and "(91.7°)" in error["msg"]

    for bad, text in (
        ({**PASSIVE, "fingers": ["index"], "finger_peaks_rad": {"ring": 1.0}}, "not among"),
        ({**PASSIVE, "finger_peaks_rad": {"pinky": 1.0}}, "pinky"),
        ({**PASSIVE, "finger_peaks_rad": {"index": 0.0}}, "greater than 0"),
        ({**PASSIVE, "finger_peaks_rad": {"index": 3.0}}, "less than or equal to 2.5"),
    ):
        r = c.post(f"{V}/bookings", headers=t, json={**booking, "parameters": bad})
        assert r.status_code == 422, bad
        assert any(text in e["msg"] or text in e["loc"] for e in r.json()["detail"]), r.text


def test_the_session_s_trajectory_and_prescription_take_each_finger_s_peak() -> None:
    params = PassiveParameters.model_validate(
        {**PASSIVE, "fingers": ["thumb", "index", "ring"], "finger_peaks_rad": {"thumb": 0.7}}
    )
    patient = Patient(code="P-SPEC", affected_side="right", finger_lengths_mm=[60.0] * 5)
    patient.ranges = []  # Table 2's range
    spec = passive_spec({"type": "simulated", "seed": 0}, patient, params, ControllerSettings())
    expected = np.array([0.7, 1.0, 0.0, 1.0, 0.0])
    # The supervisor is prescribed the trajectory's bounds: each finger's own peak.
    assert spec.trajectory is not None and spec.setup is not None
    bounds = spec.trajectory.bounds()
    assert bounds is not None
    np.testing.assert_allclose(bounds[0], expected)
    np.testing.assert_allclose(spec.setup.desired_samples[:, :, 0].max(axis=0), expected, atol=1e-9)
    assert [params.peak_of(f) for f in params.fingers] == [0.7, 1.0, 1.0]


# -- the therapist's record in the exports ---------------------------------------------------


def _recorded_sessions(rig: ApiRig) -> tuple[dict[str, str], int, list[int]]:
    """Two ended sessions of a patient: one completed with notes and pain recorded, one
    stopped early with a reason and nothing recorded."""
    therapist_id, t = rig.therapist("t.record")
    pid = rig.patient(t, "P-REC")
    engine = rig.client.app.state.engine  # type: ignore[attr-defined]
    day = datetime(2026, 12, 2, 9, 0, tzinfo=UTC)
    runs = [
        store_session(engine, SyntheticSession(day, seed=1), pid, rig.station_id, therapist_id),
        store_session(
            engine,
            SyntheticSession(day + timedelta(days=1), seed=2, status="aborted"),
            pid,
            rig.station_id,
            therapist_id,
        ),
    ]
    record = {
        "notes": "Tolerated well.\nRing finger stiff <b>early</b>.",
        "pain_before_nrs": 4,
        "pain_after_nrs": 2,
    }
    r = rig.client.put(f"{V}/sessions/{runs[0]}/record", headers=t, json=record)
    assert r.status_code == 200, r.text
    return t, pid, runs


def _pdf_text(content: bytes) -> str:
    return " ".join(
        " ".join(p.extract_text() for p in PdfReader(io.BytesIO(content)).pages).split()
    )


def test_the_pdfs_show_notes_pain_and_why_a_session_was_stopped(rig: ApiRig) -> None:
    t, pid, (noted, stopped) = _recorded_sessions(rig)
    one = rig.client.get(f"{V}/sessions/{noted}/report.pdf", headers=t)
    assert one.status_code == 200
    text = _pdf_text(one.content)
    assert "Clinical record" in text and "4 → 2 (0–10)" in text
    assert "Tolerated well." in text and "Ring finger stiff <b>early</b>." in text
    assert "by T.Record" in text
    other = _pdf_text(rig.client.get(f"{V}/sessions/{stopped}/report.pdf", headers=t).content)
    assert "Stopped because stopped by T Own: patient tired" in other
    assert "Nothing was recorded" not in other  # the reason is a record
    progress = rig.client.get(
        f"{V}/patients/{pid}/report.pdf",
        headers=t,
        params={"start": "2026-12-01", "end": "2026-12-14"},
    )
    assert progress.status_code == 200
    text = _pdf_text(progress.content)
    assert "Pain (0–10)" in text and "4 → 2" in text
    assert f"Session {noted}," in text and "Tolerated well." in text
    assert (
        f"Session {stopped}," in text and "Stopped because: stopped by T Own: patient tired" in text
    )


def test_the_fhir_bundle_carries_notes_pain_and_the_stop_reason(rig: ApiRig) -> None:
    t, pid, (noted, stopped) = _recorded_sessions(rig)
    r = rig.client.get(
        f"{V}/patients/{pid}/fhir", headers=t, params={"start": "2026-12-01", "end": "2026-12-14"}
    )
    assert r.status_code == 200, r.text
    bundle = json.loads(r.text)
    Bundle.model_validate(bundle)
    resources = [e["resource"] for e in bundle["entry"]]
    procedures = {
        p["identifier"][0]["value"]: p for p in resources if p["resourceType"] == "Procedure"
    }
    notes = procedures[str(noted)]["note"]
    assert (
        len(notes) == 2 and notes[1]["text"] == "Tolerated well.\nRing finger stiff <b>early</b>."
    )
    assert notes[1]["authorString"] == "T.Record" and "time" in notes[1]
    assert len(procedures[str(stopped)]["note"]) == 1  # nothing recorded: the settings only
    assert procedures[str(stopped)]["statusReason"]["text"] == "stopped by T Own: patient tired"
    pain = [
        o
        for o in resources
        if o["resourceType"] == "Observation" and o["code"]["coding"][0]["code"] == "72514-3"
    ]
    assert sorted((o["code"]["text"], o["valueInteger"]) for o in pain) == [
        ("Pain, 0-10 numeric rating, after the session", 2),
        ("Pain, 0-10 numeric rating, before the session", 4),
    ]
    assert {o["code"]["coding"][0]["system"] for o in pain} == {"http://loinc.org"}
    assert {o["partOf"][0]["reference"] for o in pain} == {
        next(e["fullUrl"] for e in bundle["entry"] if e["resource"] is procedures[str(noted)])
    }
