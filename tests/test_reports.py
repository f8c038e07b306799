"""Reports and exports through the real ASGI app, on SQLite and PostgreSQL.

A clinic is seeded once per database with a patient's stored sessions (synthetic samples
through the storage API: recorder, chunks, ``finish_run``), a cancelled and a missed
booking, safety events and an assessment; the downloads are read back as their users'
programs would: the PDFs with pypdf (the statistics table's numbers are in the text),
the CSVs with the csv module (the numbers are the stored ones), the FHIR Bundles with
``fhir.resources`` (every one validates, and every reference resolves). The first page
of each report is saved as a PNG in ``test-artifacts/`` to look at. One real passive
session per database goes through the whole path, from the glove's loop to each file.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import statistics
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import UTC, date, datetime, timedelta
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo

import httpx2
import numpy as np
import pypdfium2  # type: ignore[import-untyped]
import pytest
from fhir.resources.R4B.bundle import Bundle
from pypdf import PdfReader
from reportlab.pdfbase import pdfmetrics  # type: ignore[import-untyped]
from sqlalchemy import Engine, select
from sqlalchemy.orm import Session

from backend.patients.schemas import ResistanceOut
from backend.reports import layout, pdf
from backend.reports.exports import SAMPLE_COLUMNS, STATISTIC_COLUMNS, sample_json
from backend.reports.fhir import (
    ENCOUNTER_STATUS,
    FINGER_SITES,
    PROCEDURE_STATUS,
    UCUM,
    systems,
)
from backend.reports.history import (
    AngleSeries,
    BookingRecord,
    PatientRecord,
    RangeRecord,
    SessionRecord,
    TherapyHistory,
    Window,
    load_angles,
    patient_record,
    session_record,
    therapy_history,
)
from backend.reports.summary import duration, events_phrase, progress_summary
from backend.sessions.schemas import FingerStatisticOut, SafetyEventOut
from backend.storage.codec import CHANNELS, SampleBlock
from backend.storage.models import (
    AuditEntry,
    Booking,
    FingerStatistic,
    Patient,
    RangeOfMotionRecord,
    ResistanceRecord,
    SessionRun,
)
from backend.storage.recorder import finish_run, load_samples, start_run
from pamcore.parameters import FINGERS
from tests.api_helpers import ApiRig, api_rig, rig_on
from tests.report_helpers import SyntheticSession, store_session

V = "/api/v1"
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"
DAY0 = datetime(2026, 12, 1, 8, 30, tzinfo=UTC)
WINDOW = {"start": "2026-12-01", "end": "2026-12-14", "tz": "Europe/Berlin"}
CODE = "P-0007"


@dataclass
class Clinic:
    rig: ApiRig
    database: str
    own: dict[str, str]
    foreign: dict[str, str]
    patient: int
    runs: list[int]

    @property
    def engine(self) -> Engine:
        engine: Engine = self.rig.client.app.state.engine  # type: ignore[attr-defined]
        return engine

    def get(self, path: str, headers: dict[str, str] | None = None, /, **params: str) -> Any:
        return self.rig.client.get(f"{V}{path}", headers=headers or self.own, params=params)


def _seed(rig: ApiRig) -> tuple[dict[str, str], dict[str, str], int, list[int]]:
    own_id, own = rig.therapist("t.own")
    _, foreign = rig.therapist("t.foreign")
    patient = rig.patient(own, CODE)
    engine: Engine = rig.client.app.state.engine  # type: ignore[attr-defined]
    sessions = [
        SyntheticSession(DAY0, reach=0.70, seed=1),
        SyntheticSession(DAY0 + timedelta(days=2), reach=0.75, seed=2, dropout_s=(3.0, 3.5)),
        SyntheticSession(DAY0 + timedelta(days=5), reach=0.80, seed=3, status="aborted"),
        SyntheticSession(
            DAY0 + timedelta(days=9),
            reach=0.85,
            seed=4,
            booked=False,
            fingers=("index", "middle", "ring", "little"),
        ),
    ]
    events: list[list[tuple[str, str, bool]]] = [
        [],
        [("rise_rate", "medium", False)],
        [("sensor_implausible", "high", True)],
        [],
    ]
    runs = [
        store_session(engine, spec, patient, rig.station_id, own_id, ev)
        for spec, ev in zip(sessions, events, strict=True)
    ]
    with Session(engine) as db, db.begin():
        for status, day in (("cancelled", 3), ("booked", 7)):  # one cancelled, one missed
            starts = DAY0 + timedelta(days=day)
            db.add(
                Booking(
                    patient_id=patient,
                    station_id=rig.station_id,
                    starts_at=starts,
                    ends_at=starts + timedelta(minutes=30),
                    mode="passive",
                    parameters={},
                    status=status,
                )
            )
        db.add(
            RangeOfMotionRecord(
                patient_id=patient,
                measured_at=DAY0 - timedelta(hours=1),
                flexion_rad=[1.2, 1.3, 1.4, 1.3, 1.2],
                extension_rad=[0.1] * 5,
                source="goniometer",
            )
        )
    return own, foreign, patient, runs


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def clinic(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Clinic]:
    """One seeded clinic per database for the module's read-only tests."""
    data_dir = tmp_path_factory.mktemp(f"reports-{request.param}")
    name = f"pamdash_reports_{request.param}_{id(request)}"
    with rig_on(request.param, data_dir, name) as rig:
        own, foreign, patient, runs = _seed(rig)
        yield Clinic(rig, request.param, own, foreign, patient, runs)


# -- reading the files back --------------------------------------------------------------------


def pdf_text(content: bytes) -> str:
    reader = PdfReader(io.BytesIO(content))
    return "\n".join(page.extract_text() for page in reader.pages)


def save_first_page(content: bytes, name: str) -> Path:
    """The first page as a PNG test artefact (150 dpi), for a person to look at."""
    ARTIFACTS.mkdir(exist_ok=True)
    document = pypdfium2.PdfDocument(content)
    try:
        image = document[0].render(scale=150 / 72).to_pil()
        path = ARTIFACTS / name
        image.save(path)
    finally:
        document.close()
    assert path.stat().st_size > 20_000  # a rendered page, not a blank one
    return path


def filename(r: httpx2.Response) -> str:
    match = re.fullmatch(r'attachment; filename="([^"]+)"', r.headers["content-disposition"])
    assert match, r.headers["content-disposition"]
    return match.group(1)


def stored_statistics(engine: Engine, run_id: int) -> dict[str, FingerStatistic]:
    with Session(engine) as db:
        rows = db.scalars(select(FingerStatistic).where(FingerStatistic.run_id == run_id))
        return {s.finger: s for s in rows}


def degrees(rad: float | None) -> str:
    assert rad is not None
    return f"{math.degrees(rad):.2f}"


def references(value: Any) -> Iterator[str]:
    """Every ``reference`` in a FHIR JSON document."""
    if isinstance(value, dict):
        for key, item in value.items():
            if key == "reference" and isinstance(item, str):
                yield item
            else:
                yield from references(item)
    elif isinstance(value, list):
        for item in value:
            yield from references(item)


UCUM_CODES = {"deg", "{score}", "{blocks}", "N.m/rad", "N.m.s/rad"}
"""Angles in degrees; the clinical scales' points and blocks (UCUM annotations); the
resistance index's static and velocity-dependent parts."""


def check_bundle(text: str, bundle_type: str = "collection") -> dict[str, Any]:
    """The Bundle validates (fhir.resources R4B) and is internally sound: every reference
    resolves inside it, the codes of required bindings are allowed ones, every quantity is
    UCUM. Its JSON."""
    bundle = Bundle.model_validate_json(text)
    assert bundle.type == bundle_type
    data: dict[str, Any] = bundle.model_dump(mode="json", by_alias=True, exclude_none=True)
    full_urls = [e["fullUrl"] for e in data["entry"]]
    assert len(set(full_urls)) == len(full_urls)
    assert set(references(data)) <= set(full_urls)
    for entry in data["entry"]:
        resource = entry["resource"]
        kind = resource["resourceType"]
        if kind == "Procedure":
            assert resource["status"] in set(PROCEDURE_STATUS.values())
            assert resource["encounter"]["reference"] in full_urls
            assert not re.search(r"\b1 (repetitions|safety events)\b", str(resource))
        if kind == "Encounter":
            assert resource["status"] in set(ENCOUNTER_STATUS.values())
        if kind == "Observation":
            assert resource["status"] == "final"
            quantities = [resource.get("valueQuantity")] + [
                c.get("valueQuantity") for c in resource.get("component", [])
            ]
            for q in filter(None, quantities):
                assert q["system"] == UCUM and q["code"] in UCUM_CODES, q
        if bundle_type == "transaction":
            ident = resource["identifier"][0]
            assert entry["request"]["method"] == "PUT"
            assert entry["request"]["url"] == (
                f"{kind}?identifier={ident['system']}|{ident['value']}"
            )
    return data


# -- the session report --------------------------------------------------------------------------


def test_the_session_report_pdf_has_table_3_for_each_finger(clinic: Clinic) -> None:
    run = clinic.runs[1]
    r = clinic.get(f"/sessions/{run}/report.pdf", tz="Europe/Berlin")
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/pdf"
    assert filename(r) == f"pamdash-{CODE}-session-{run}-2026-12-03.pdf"
    text = pdf_text(r.content)
    for expected in (
        "Session report",
        f"Session {run}",
        CODE,
        "T.Own",
        "Station 1",
        "passive",
        "57.3° (1.000 rad)",
        "rbfnno",
        "Thursday 03 December 2026",
        "09:30",
        "Europe/Berlin",
        "rise_rate",
        "Angles in degrees",
    ):
        assert expected in text, expected
    for finger, s in stored_statistics(clinic.engine, run).items():
        row = f"{finger} {degrees(s.max_error_rad)} {degrees(s.mean_error_rad)} "
        row += f"{degrees(s.rmse_rad)} {degrees(s.reached_flexion_rad)} {s.repetitions}"
        assert row in text, (row, text)
    save_first_page(r.content, f"session-report-page1-{clinic.database}.png")


def test_a_session_report_marks_the_fingers_at_rest(clinic: Clinic) -> None:
    text = pdf_text(clinic.get(f"/sessions/{clinic.runs[3]}/report.pdf").content)
    assert "thumb (at rest)" in text and "index (at rest)" not in text
    assert "moved the index, middle, ring and little fingers" in text


# -- the progress report ---------------------------------------------------------------------------


def pooled(engine: Engine, runs: list[int], finger: str) -> tuple[float, float, float]:
    """Table 3 over sessions, computed here independently: max, sample-weighted mean,
    pooled RMS (rad)."""
    rows = [s for run in runs if (s := stored_statistics(engine, run).get(finger))]
    n = sum(s.samples for s in rows)
    return (
        max(s.max_error_rad or 0.0 for s in rows),
        sum((s.mean_error_rad or 0.0) * s.samples for s in rows) / n,
        math.sqrt(sum((s.rmse_rad or 0.0) ** 2 * s.samples for s in rows) / n),
    )


def test_the_progress_report_pdf_shows_adherence_trends_and_pooled_statistics(
    clinic: Clinic,
) -> None:
    r = clinic.get(f"/patients/{clinic.patient}/report.pdf", **WINDOW)
    assert r.status_code == 200, r.text
    assert filename(r) == f"pamdash-{CODE}-progress-2026-12-01-to-2026-12-14.pdf"
    text = pdf_text(r.content)
    flat = " ".join(text.split())
    for expected in (
        "Progress report",
        "01 Dec 2026 – 14 Dec 2026 (Europe/Berlin)",
        "Between 01 Dec 2026 and 14 Dec 2026, P-0007 had 4 sessions (3 completed, 1 stopped "
        "early):",
        "3 of 4 scheduled sessions held. 1 session was ad hoc (not booked).",
        "the flexion the glove reached rose",
        "There were 2 safety events; 1 of them stopped the glove until a person reset it.",
        "Scheduled sessions (bookings, not cancelled) 4",
        "Cancelled bookings 1",
        "Scheduled sessions held 75 %",
        "Repetitions done / planned (passive sessions; mirror ones have no plan) 8 / 8",
        "sensor_implausible",
        "goniometer",
    ):
        assert expected in flat, expected
    for finger in FINGERS:
        moved = [run for k, run in enumerate(clinic.runs) if k < 3 or finger != "thumb"]
        mx, mean, rms = pooled(clinic.engine, moved, finger)
        row = f"{finger} {degrees(mx)} {degrees(mean)} {degrees(rms)}"
        assert row in flat, (row, flat)
    save_first_page(r.content, f"progress-report-page1-{clinic.database}.png")


def test_a_window_without_sessions_gives_a_report_that_says_so(clinic: Clinic) -> None:
    r = clinic.get(f"/patients/{clinic.patient}/report.pdf", start="2025-01-01", end="2025-01-31")
    assert r.status_code == 200 and r.content.startswith(b"%PDF")
    flat = " ".join(pdf_text(r.content).split())
    assert "No sessions were held between 01 Jan 2025 and 31 Jan 2025." in flat
    assert "There are no sessions in this period" in flat
    assert "No safety events." in flat


# -- CSV and JSON ----------------------------------------------------------------------------------


def test_the_statistics_csv_and_json_give_back_the_stored_numbers(clinic: Clinic) -> None:
    r = clinic.get(f"/patients/{clinic.patient}/statistics", format="csv", **WINDOW)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/csv")
    assert filename(r) == f"pamdash-{CODE}-statistics-2026-12-01-to-2026-12-14.csv"
    reader = csv.DictReader(io.StringIO(r.text))
    assert tuple(reader.fieldnames or ()) == STATISTIC_COLUMNS
    assert {"max_error_rad", "rmse_rad", "started_at_utc", "duration_s"} <= set(STATISTIC_COLUMNS)
    rows = list(reader)
    assert len(rows) == 4 * 5
    as_json = clinic.get(f"/patients/{clinic.patient}/statistics", **WINDOW).json()
    assert as_json["units"]["rmse_rad"] == "rad" and len(as_json["rows"]) == 20
    for row, item in zip(rows, as_json["rows"], strict=True):
        stored = stored_statistics(clinic.engine, int(row["session_id"]))[row["finger"]]
        for column in ("max_error_rad", "mean_error_rad", "rmse_rad", "reached_flexion_rad"):
            assert float(row[column]) == getattr(stored, column) == item[column]  # exactly
        assert int(row["samples"]) == stored.samples == item["samples"]
        assert row["exercised"] == ("1" if item["exercised"] else "0")
    thumb_at_rest = next(r for r in rows if r["session_id"] == str(clinic.runs[3]))
    assert thumb_at_rest["finger"] == "thumb" and thumb_at_rest["exercised"] == "0"


def test_a_session_s_samples_csv_streams_the_stored_samples(clinic: Clinic) -> None:
    run = clinic.runs[1]  # with a sensor dropout on the ring finger
    r = clinic.get(f"/sessions/{run}/samples", format="csv")
    assert r.status_code == 200
    lines = r.text.splitlines()
    assert lines[0].split(",") == list(SAMPLE_COLUMNS)
    assert "ring_measured_rad" in SAMPLE_COLUMNS and "thumb_pressure_a_kpa" in SAMPLE_COLUMNS
    cells = [line.split(",") for line in lines[1:]]
    table = np.array([[float(c) if c else np.nan for c in row] for row in cells])
    stored = load_samples(clinic.engine, run)
    assert table.shape == (stored.t_s.shape[0], 31)
    np.testing.assert_allclose(table[:, 0], stored.t_s, atol=5e-7)
    for k, (name, column) in enumerate(
        (n, c)
        for n in (
            "desired_rad",
            "measured_rad",
            "command_a_kpa",
            "command_b_kpa",
            "pressure_a_kpa",
            "pressure_b_kpa",
        )
        for c in range(5)
    ):
        want = stored.channels[name][:, column]
        got = table[:, 1 + k]
        assert np.array_equal(np.isnan(got), np.isnan(want)), name
        np.testing.assert_allclose(got, want, atol=1e-9, equal_nan=True, err_msg=name)
    assert np.isnan(table[:, SAMPLE_COLUMNS.index("ring_measured_rad")]).sum() == 50


def test_a_session_s_samples_json_gives_back_the_stored_samples(clinic: Clinic) -> None:
    run = clinic.runs[1]  # with a sensor dropout on the ring finger: nulls
    r = clinic.get(f"/sessions/{run}/samples")
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    data = r.json()
    stored = load_samples(clinic.engine, run)
    assert data["run_id"] == run and data["fingers"] == list(FINGERS) and data["every"] == 1
    np.testing.assert_array_equal(data["t_s"], stored.t_s)
    for name, values in stored.channels.items():
        got = np.array(data[name], dtype=float)  # null reads back as NaN
        np.testing.assert_array_equal(got, values, err_msg=name)
    assert sum(row[3] is None for row in data["measured_rad"]) == 50
    thin = clinic.get(f"/sessions/{run}/samples", points="7").json()
    assert thin["every"] == -(-len(stored.t_s) // 7) and len(thin["t_s"]) <= 7
    np.testing.assert_array_equal(thin["t_s"], stored.t_s[:: thin["every"]])


def test_samples_json_is_written_a_slice_at_a_time() -> None:
    """Long sessions: the JSON comes in pieces, across the slices' seams unchanged."""
    n = 25_001
    t = np.arange(n, dtype=np.float64) * 0.01
    channels = {name: np.random.default_rng(0).normal(size=(n, 5)) for name, _ in CHANNELS}
    channels["measured_rad"][[0, 9_999, 10_000, n - 1], 2] = np.nan
    pieces = list(sample_json(3, SampleBlock(t, channels), None))
    assert len(pieces) > 2 * (1 + len(CHANNELS))  # several slices per column
    data = json.loads("".join(pieces))
    np.testing.assert_array_equal(data["t_s"], t)
    for name, values in channels.items():
        np.testing.assert_array_equal(np.array(data[name], dtype=float), values, err_msg=name)


# -- FHIR ----------------------------------------------------------------------------------------


def test_the_fhir_bundle_validates_and_carries_the_statistics(clinic: Clinic) -> None:
    r = clinic.get(f"/patients/{clinic.patient}/fhir", **WINDOW)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/fhir+json; fhirVersion=4.0"
    assert filename(r) == f"pamdash-{CODE}-fhir-2026-12-01-to-2026-12-14.json"
    data = check_bundle(r.text)
    resources = [e["resource"] for e in data["entry"]]
    (patient,) = [x for x in resources if x["resourceType"] == "Patient"]
    assert patient["identifier"][0]["value"] == CODE
    assert not {"name", "birthDate", "telecom", "address"} & set(patient)
    assert patient["meta"]["security"][0]["code"] == "PSEUDED"
    procedures = [x for x in resources if x["resourceType"] == "Procedure"]
    assert [p["identifier"][0]["value"] for p in procedures] == [str(r) for r in clinic.runs]
    # An Encounter per session, one Practitioner (the therapist) who performed each.
    by_url = {e["fullUrl"]: e["resource"] for e in data["entry"]}
    encounters = [x for x in resources if x["resourceType"] == "Encounter"]
    assert [e["identifier"][0]["value"] for e in encounters] == [str(r) for r in clinic.runs]
    (therapist,) = [x for x in resources if x["resourceType"] == "Practitioner"]
    assert therapist["name"] == [{"text": "T.Own"}]
    for p in procedures:
        encounter = by_url[p["encounter"]["reference"]]
        assert encounter["identifier"][0]["value"] == p["identifier"][0]["value"]
        assert by_url[p["performer"][0]["actor"]["reference"]] == therapist
        assert encounter["class"]["code"] == "AMB" and encounter["status"] == "finished"
    assert [p["status"] for p in procedures] == ["completed", "completed", "stopped", "completed"]
    assert procedures[0]["code"]["coding"][0] == {
        "system": "http://snomed.info/sct",
        "code": "229065009",
        "display": "Exercise therapy (regime/therapy)",
    }
    assert procedures[0]["bodySite"][0]["coding"][0]["code"] == "78791008"  # right hand
    observations = {
        x["identifier"][0]["value"]: x for x in resources if x["resourceType"] == "Observation"
    }
    # 3 sessions × 5 fingers + 1 × 4 (thumb at rest), two kinds each; 5 assessments
    assert len(observations) == 2 * (3 * 5 + 4) + 5
    assessed = [o for o in observations.values() if o["category"][0]["coding"][0]["code"] == "exam"]
    assert len(assessed) == 5 and all(
        o["code"]["coding"][0]
        == {
            "system": "http://snomed.info/sct",
            "code": "364564000",
            "display": "Range of joint movement (observable entity)",
        }
        for o in assessed
    )
    assert all(
        o["encounter"]["reference"] in by_url
        for o in observations.values()
        if o["category"][0]["coding"][0]["code"] == "therapy"
    )
    for run in clinic.runs:
        for finger, s in stored_statistics(clinic.engine, run).items():
            reached = observations.get(f"session-{run}-{finger}-reached-flexion")
            if run == clinic.runs[3] and finger == "thumb":
                assert reached is None
                continue
            assert reached is not None
            assert reached["valueQuantity"]["value"] == round(
                math.degrees(s.reached_flexion_rad or 0.0), 2
            )
            assert reached["bodySite"]["coding"][0]["code"] == FINGER_SITES[finger][0]
            error = observations[f"session-{run}-{finger}-tracking-error"]
            rms = [c for c in error["component"] if c["code"]["coding"][0]["code"].endswith("rms")]
            assert rms[0]["valueQuantity"]["value"] == round(math.degrees(s.rmse_rad or 0.0), 2)
    transaction = clinic.get(f"/patients/{clinic.patient}/fhir", type="transaction", **WINDOW)
    check_bundle(transaction.text, "transaction")


def test_a_session_that_stored_nothing_still_reports(clinic: Clinic) -> None:
    """Aborted before the first sample: every file still opens and says so."""
    engine = clinic.engine
    run = start_run(
        engine,
        "passive",
        "rbfnno",
        patient_id=clinic.patient,
        station_id=clinic.rig.station_id,
        settings={},
    )
    finish_run(engine, run, "aborted", "the glove did not start")
    with Session(engine) as db, db.begin():
        db.get_one(SessionRun, run).started_at = datetime(2025, 6, 2, 9, tzinfo=UTC)
    text = " ".join(pdf_text(clinic.get(f"/sessions/{run}/report.pdf").content).split())
    assert "No samples were stored" in text and "the glove did not start" in text
    june = {"start": "2025-06-01", "end": "2025-06-30"}
    text = " ".join(
        pdf_text(clinic.get(f"/patients/{clinic.patient}/report.pdf", **june).content).split()
    )
    assert "had 1 session (0 completed, 1 stopped early)" in text
    data = check_bundle(clinic.get(f"/patients/{clinic.patient}/fhir", **june).text)
    kinds = [e["resource"]["resourceType"] for e in data["entry"]]
    assert kinds == ["Patient", "Device", "Encounter", "Procedure"]
    assert data["entry"][3]["resource"]["statusReason"]["text"] == "the glove did not start"
    rows = clinic.get(f"/patients/{clinic.patient}/statistics", format="csv", **june).text
    assert [line.split(",")[12] for line in rows.splitlines()[1:]] == [""] * 5  # no reach


def test_a_measurement_is_not_a_session_of_therapy(clinic: Clinic) -> None:
    """An assessment or identification run measures the hand: not a session in the
    progress report, its minutes or FHIR's Procedures."""
    engine = clinic.engine
    for mode in ("assessment", "identification"):
        run = start_run(
            engine,
            mode,
            "open-loop",
            patient_id=clinic.patient,
            station_id=clinic.rig.station_id,
            settings={},
        )
        finish_run(engine, run, "completed", "the protocol ran to its end")
        with Session(engine) as db, db.begin():
            db.get_one(SessionRun, run).started_at = datetime(2025, 7, 2, 9, tzinfo=UTC)
    july = {"start": "2025-07-01", "end": "2025-07-31"}
    text = " ".join(
        pdf_text(clinic.get(f"/patients/{clinic.patient}/report.pdf", **july).content).split()
    )
    assert "had 1 session" not in text and "had 2 sessions" not in text, text[:400]
    data = check_bundle(clinic.get(f"/patients/{clinic.patient}/fhir", **july).text)
    kinds = [e["resource"]["resourceType"] for e in data["entry"]]
    assert "Procedure" not in kinds and "Encounter" not in kinds, kinds


def test_the_resistance_index_is_in_the_progress_report_and_fhir(clinic: Clinic) -> None:
    """Resistance indices of an assessment session, stored as its rows directly (running
    the assessment on the twin would take a minute and is tested in
    ``tests/test_assessment_api.py``): the window's, not one from before, each finger's
    first and newest in the PDF, every one an Observation with its units in FHIR."""
    engine = clinic.engine
    run = start_run(
        engine,
        "assessment",
        "open-loop",
        patient_id=clinic.patient,
        station_id=clinic.rig.station_id,
        settings={},
    )
    finish_run(engine, run, "completed", "the protocol ran to its end")
    measured = [  # finger, day in August 2025, stiffness, velocity part, slow, fast speed
        ("index", 4, 0.0016, 0.0485, 0.21, 0.98),
        ("thumb", 10, 0.0127, 0.0325, 0.19, 0.74),
        ("index", 20, 0.0021, 0.0531, 0.20, 0.97),
    ]
    with Session(engine) as db, db.begin():
        db.get_one(SessionRun, run).started_at = datetime(2025, 8, 4, 9, tzinfo=UTC)
        for finger, day, k, c, slow, fast in [*measured, ("middle", -20, 0.9, 0.9, 0.2, 1.0)]:
            at = datetime(2025, 8, 1, 9, tzinfo=UTC) + timedelta(days=day - 1)
            db.add(
                ResistanceRecord(
                    patient_id=clinic.patient,
                    run_id=run,
                    finger=finger,
                    measured_at=at,
                    stiffness_n_m_rad=k,
                    velocity_n_m_s_rad=c,
                    slow_kpa=14.7,
                    fast_kpa=63.6,
                    slow_rad_s=slow,
                    fast_rad_s=fast,
                )
            )
    august = {"start": "2025-08-01", "end": "2025-08-31", "tz": "Europe/Berlin"}
    r = clinic.get(f"/patients/{clinic.patient}/report.pdf", **august)
    assert r.status_code == 200, r.text
    text = " ".join(pdf_text(r.content).split())
    assert "Resistance index (glove; not a Modified Ashworth score)" in text
    assert "thumb only 10 Aug 2025 11:00 0.0127 0.0325 0.19 / 0.74" in text, text
    assert "index first 04 Aug 2025 11:00 0.0016 0.0485 0.21 / 0.98" in text
    assert "index newest 20 Aug 2025 11:00 0.0021 0.0531 0.20 / 0.97" in text
    assert "middle" not in text.split("Resistance index (glove")[1]  # July's: not in August
    assert text.index("thumb only") < text.index("index first")  # in FINGERS order

    data = check_bundle(clinic.get(f"/patients/{clinic.patient}/fhir", **august).text)
    index = [
        e["resource"]
        for e in data["entry"]
        if e["resource"].get("code", {}).get("coding", [{}])[0].get("code")
        == "glove-resistance-index"
    ]
    assert len(index) == len(measured)
    for o, (finger, day, k, c, slow, fast) in zip(index, measured, strict=True):
        assert o["category"][0]["coding"][0]["code"] == "exam"
        assert "not a Modified Ashworth score" in o["code"]["text"]
        assert "not a Modified Ashworth score" in o["code"]["coding"][0]["display"]
        assert o["bodySite"]["coding"][0]["code"] == FINGER_SITES[finger][0]
        assert o["effectiveDateTime"] == f"2025-08-{day:02d}T09:00:00Z"
        static, velocity = (c["valueQuantity"] for c in o["component"])
        assert (static["value"], static["code"], static["unit"]) == (k, "N.m/rad", "N·m/rad")
        assert (velocity["value"], velocity["code"]) == (c, "N.m.s/rad")
        assert o["method"]["text"] == (
            f"glove-resistance (assessment session {run}): extended at {slow:.2f} and "
            f"{fast:.2f} rad/s, taking 14.7 and 63.6 kPa of chamber A beyond the glove alone"
        )
    kinds = {e["resource"]["resourceType"] for e in data["entry"]}
    assert "Procedure" not in kinds  # the assessment session is a measurement
    check_bundle(
        clinic.get(f"/patients/{clinic.patient}/fhir", type="transaction", **august).text,
        "transaction",
    )


def test_the_fhir_systems_follow_the_installation_s_base() -> None:
    assert systems("urn:pamdash")["patient-code"] == "urn:pamdash:patient-code"
    assert systems("https://fhir.clinic.example/pamdash/")["codes"] == (
        "https://fhir.clinic.example/pamdash/codes"
    )


# -- bad input and refusals ----------------------------------------------------------------------


def test_unknown_ids_bad_windows_and_someone_else_s_patient(clinic: Clinic) -> None:
    p = f"/patients/{clinic.patient}"
    paths = [
        f"/sessions/{clinic.runs[0]}/report.pdf",
        f"{p}/report.pdf",
        f"{p}/statistics",
        f"{p}/fhir",
    ]
    for path in (
        "/sessions/987654/report.pdf",
        "/patients/987654/report.pdf",
        "/patients/987654/statistics",
        "/patients/987654/fhir",
    ):
        r = clinic.get(path)
        assert r.status_code == 404 and "does not exist" in r.json()["detail"], path
    for path in paths[1:]:
        r = clinic.get(path, start="2026-12-10", end="2026-12-01")
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "start"], path
    for path in paths:
        r = clinic.get(path, tz="Mars/Olympus_Mons")
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "tz"], path
        assert clinic.rig.client.get(f"{V}{path}").status_code == 401
    with Session(clinic.engine) as db:
        mark = db.scalar(select(AuditEntry.id).order_by(AuditEntry.id.desc()).limit(1)) or 0
    for path in paths:
        r = clinic.get(path, clinic.foreign)
        assert r.status_code == 403 and "not assigned to you" in r.json()["detail"], path
    with Session(clinic.engine) as db:
        denied = db.scalars(select(AuditEntry).where(AuditEntry.id > mark)).all()
    assert [(a.username, a.action, a.patient_id) for a in denied] == [
        ("t.foreign", "denied", clinic.patient)
    ] * len(paths)


def test_every_download_is_audited_with_what_was_read(clinic: Clinic) -> None:
    with Session(clinic.engine) as db:
        mark = db.scalar(select(AuditEntry.id).order_by(AuditEntry.id.desc()).limit(1)) or 0
    clinic.get(f"/patients/{clinic.patient}/fhir", **WINDOW)
    clinic.get(f"/sessions/{clinic.runs[0]}/report.pdf")
    with Session(clinic.engine) as db:
        rows = db.scalars(select(AuditEntry).where(AuditEntry.id > mark)).all()
    assert [(a.username, a.action, a.resource, a.patient_id, a.detail) for a in rows] == [
        (
            "t.own",
            "read",
            "report",
            clinic.patient,
            "FHIR bundle (collection), 2026-12-01..2026-12-14",
        ),
        ("t.own", "read", "report", clinic.patient, f"session {clinic.runs[0]}: report.pdf"),
    ]


# -- rendering: threads, wording ------------------------------------------------------------------


@pytest.mark.slow
def test_reports_render_in_parallel_threads(clinic: Clinic) -> None:
    """No shared state: three session reports and a progress report at once, each right."""
    with Session(clinic.engine) as db:
        patient = db.get_one(Patient, clinic.patient)
        who = patient_record(patient)
        records = [session_record(db, db.get_one(SessionRun, run)) for run in clinic.runs[1:]]
        history = therapy_history(
            db, patient, Window(date(2026, 12, 1), date(2026, 12, 14), ZoneInfo("Europe/Berlin"))
        )
    angles = {run: load_angles(clinic.engine, run) for run in clinic.runs}

    def render(record: SessionRecord | TherapyHistory) -> bytes:
        if isinstance(record, SessionRecord):
            return pdf.session_report(record, who, angles[record.id])
        return pdf.progress_report(record, angles[clinic.runs[-1]])

    with ThreadPoolExecutor(max_workers=4) as pool:
        done = list(pool.map(render, [*records, history]))
    for record, content in zip(records, done, strict=False):
        text = pdf_text(content)
        assert f"Session {record.id}" in text
        index = stored_statistics(clinic.engine, record.id)["index"]
        assert f"index {degrees(index.max_error_rad)} {degrees(index.mean_error_rad)}" in text
    assert "Progress report" in pdf_text(done[-1])


def test_the_wording_of_the_summaries() -> None:
    assert events_phrase(0, 0) == "There were no safety events."
    assert events_phrase(1, 0) == "There was 1 safety event; it did not stop the glove."
    assert events_phrase(3, 3).endswith("each stopped the glove until a person reset it.")
    assert events_phrase(3, 0) == "There were 3 safety events, none of which stopped the glove."
    assert [duration(s) for s in (45, 750, 3900, None)] == ["45 s", "12 min", "1 h 05 min", "–"]
    patient = PatientRecord(1, "P-0001", "left", ())
    empty = TherapyHistory(patient, Window(date(2027, 1, 4), date(2027, 1, 10), UTC), (), (), ())
    assert progress_summary(empty) == ["No sessions were held between 04 Jan 2027 and 10 Jan 2027."]


# -- one real session, from the glove's loop to each file ---------------------------------------


@pytest.mark.realtime
@pytest.mark.slow
def test_a_real_session_downloads_as_pdf_csv_and_fhir(database_url: str, tmp_path: Path) -> None:
    passive = {"mode": "passive", "peak_rad": 1.0, "period_s": 4.0, "repetitions": 1}
    with api_rig(database_url, tmp_path, unattended_pause_s=120.0) as rig:
        _, t = rig.therapist("t.live")
        patient = rig.patient(t, "P-LIVE")
        c = rig.client
        # A start that fails (no such LSL stream) is an attempt kept for the audit, not a
        # session: out of the progress report, its minutes, the statistics and FHIR.
        mirror = {"mode": "mirror", "source": {"kind": "lsl", "name": "no-such-stream"}}
        failed = c.post(
            f"{V}/sessions",
            headers=t,
            json={"patient_id": patient, "station_id": rig.station_id, "parameters": mirror},
        )
        assert failed.status_code == 409 and "no LSL stream" in failed.text
        attempt = c.get(f"{V}/sessions/{failed.json()['detail']['run_id']}", headers=t).json()
        assert attempt["status"] == "not_started" and "did not start" in attempt["end_reason"]
        r = c.post(
            f"{V}/sessions",
            headers=t,
            json={"patient_id": patient, "station_id": rig.station_id, "parameters": passive},
        )
        assert r.status_code == 201, r.text
        run = r.json()["id"]
        deadline = time.monotonic() + 40.0
        while (got := c.get(f"{V}/sessions/{run}", headers=t).json())["status"] != "completed":
            assert time.monotonic() < deadline, got
            time.sleep(0.2)
        stats = {s["finger"]: s for s in got["statistics"]}
        report = c.get(f"{V}/sessions/{run}/report.pdf", headers=t)
        text = pdf_text(report.content)
        for finger, s in stats.items():
            row = f"{finger} {degrees(s['max_error_rad'])} {degrees(s['mean_error_rad'])} "
            assert row + degrees(s["rmse_rad"]) in text
        done = statistics.median_low([s["repetitions"] for s in stats.values()])
        assert f"{done} of 1 planned repetition." in " ".join(text.split())
        database = "sqlite" if database_url.startswith("sqlite") else "postgresql"
        save_first_page(report.content, f"session-report-real-page1-{database}.png")
        progress = c.get(f"{V}/patients/{patient}/report.pdf", headers=t)
        progress_text = " ".join(pdf_text(progress.content).split())
        assert "had 1 session (1 completed)" in progress_text
        assert "stopped early (aborted or faulted) 0" in progress_text
        table = c.get(f"{V}/patients/{patient}/statistics", headers=t, params={"format": "csv"})
        rows = list(csv.DictReader(io.StringIO(table.text)))
        assert {row["finger"]: float(row["rmse_rad"]) for row in rows} == {
            f: s["rmse_rad"] for f, s in stats.items()
        }
        samples = c.get(f"{V}/sessions/{run}/samples", headers=t, params={"format": "csv"})
        assert len(samples.text.splitlines()) == stats["index"]["samples"] + 1
        bundle = check_bundle(c.get(f"{V}/patients/{patient}/fhir", headers=t).text)
        kinds = [e["resource"]["resourceType"] for e in bundle["entry"]]
        assert kinds.count("Procedure") == 1 and kinds.count("Observation") == 10
        assert {row["session_id"] for row in rows} == {str(run)}


def _record(
    ident: int,
    mode: str,
    day: int,
    reached_rad: float,
    booking_id: int | None = None,
    source: dict[str, Any] | None = None,
    events: tuple[SafetyEventOut, ...] = (),
) -> SessionRecord:
    start = datetime(2027, 1, 4 + day, 9, tzinfo=UTC)
    params: dict[str, Any] = {"mode": mode}
    if mode == "passive":
        params |= {"peak_rad": 1.2, "period_s": 15.0, "repetitions": 3}
    else:
        params |= {
            "source": source or {"kind": "take", "take_id": 1},
            "cutoff_hz": 4.0,
            "duration_s": 300.0,
            "healthy_flexion_rad": None,
            "healthy_extension_rad": None,
        }
    stats = tuple(
        FingerStatisticOut(
            finger=f,
            samples=1000,
            max_error_rad=0.2,
            mean_error_rad=0.1,
            rmse_rad=0.12,
            reached_flexion_rad=reached_rad,
            repetitions=3,
        )
        for f in FINGERS
    )
    return SessionRecord(
        id=ident,
        status="completed",
        mode=mode,
        controller="rbfnno",
        started_at=start,
        ended_at=start + timedelta(seconds=53),
        end_reason="",
        active_s=45.0,
        settings={"parameters": params, "take_name": "grasp, left hand"},
        therapist="T",
        therapist_id=1,
        station_id=1,
        station="Station 1",
        booking_id=booking_id,
        statistics=stats,
        events=events,
    )


def test_adherence_and_trends_compare_like_with_like() -> None:
    """A booking nobody started is not held, whatever ad-hoc session was completed; a
    mirror session has no planned repetitions; trends are per mode, so passive sessions
    at a steady 1.0 rad and mirror ones at a steady 1.5 rad make no "fall"."""
    patient = PatientRecord(1, "P-0001", "left", ())
    window = Window(date(2027, 1, 4), date(2027, 1, 17), UTC)
    sessions = (
        _record(1, "mirror", 0, 1.5),
        _record(2, "mirror", 1, 1.5),
        _record(3, "passive", 2, 1.0),
        _record(4, "passive", 3, 1.0),
    )
    booked = (BookingRecord(7, datetime(2027, 1, 5, 9, tzinfo=UTC), "booked"),)
    history = TherapyHistory(patient, window, sessions, (), booked)
    a = history.adherence
    assert (a.scheduled, a.held, a.ad_hoc, a.held_share) == (1, 0, 4, 0.0)
    assert (a.repetitions, a.planned_repetitions) == (6, 6)  # the passive sessions only
    assert a.minutes == pytest.approx(4 * 45.0 / 60.0)  # tracking time, not wall time
    text = " ".join(progress_summary(history))
    assert "0 of 1 scheduled session held" in text and "4 sessions were ad hoc" in text
    assert "fell" not in text and "rose" not in text
    assert "Mirror sessions: comparing the first and the last session" in text
    assert "Passive sessions: comparing the first and the last session" in text
    flat = " ".join(pdf_text(pdf.progress_report(history)).split())
    assert "Scheduled sessions held 0 %" in flat
    assert "Change per finger, mirror sessions" in flat and "+0.0" in flat
    assert "Repetitions done / planned (passive sessions; mirror ones have no plan) 6 / 6" in flat


def text_boxes(content: bytes) -> list[tuple[int, float, float, float, float, str]]:
    """Each run of text the PDF draws: page, x from, x to, baseline y, size (pt), text."""
    layout.register_fonts()
    boxes: list[tuple[int, float, float, float, float, str]] = []
    for n, page in enumerate(PdfReader(io.BytesIO(content)).pages):

        def visit(
            text: str, cm: list[float], tm: list[float], font: Any, size: float, n: int = n
        ) -> None:
            text = text.strip()
            if not text:
                return
            face = layout.BOLD if font and "Bold" in str(font.get("/BaseFont", "")) else layout.FONT
            x, y, pt = tm[4] * cm[0] + cm[4], tm[5] * cm[3] + cm[5], size * cm[0]
            boxes.append((n, x, x + pdfmetrics.stringWidth(text, face, pt), y, pt, text))

        page.extract_text(visitor_text=visit)
    return boxes


def assert_no_overprint(content: bytes) -> list[str]:
    """No two runs of text on one line overlap; the runs, to check words against."""
    boxes = text_boxes(content)
    for i, (page, x0, x1, y, size, text) in enumerate(boxes):
        for other in boxes[i + 1 :]:
            same_line = other[0] == page and abs(other[3] - y) < 0.6 * min(size, other[4])
            if same_line:
                assert other[1] >= x1 - 0.5 or other[2] <= x0 + 0.5, (text, other[5])
    return [b[5] for b in boxes]


def _whole_words(runs: list[str], header: Sequence[str]) -> None:
    words = {w for run in runs for w in run.split()}
    for label in header:
        for word in label.split():
            assert word in words, f"{word!r} of {label!r} broken or missing"


def test_pdf_tables_are_laid_out_from_their_content() -> None:
    """Every table of both reports: no column prints over the next, no header breaks
    inside a word; a mirror session's settings in words; the cycle chart for exactly
    three 15 s cycles (44.99 s from first to last sample at 100 Hz)."""
    at = datetime(2027, 1, 5, 1, 45, 19, tzinfo=UTC)
    events = (
        SafetyEventOut(
            id=1,
            at=at,
            alarm="source_hold",
            priority="medium",
            message="no sample from the healthy hand for 0.26 s: holding",
            finger=None,
            latched=False,
        ),
        SafetyEventOut(
            id=2,
            at=at,
            alarm="sensor_implausible",
            priority="high",
            message="the ring finger's sensor jumped by 0.9 rad in one period, "
            "faster than a finger moves",
            finger="ring",
            latched=True,
        ),
    )
    lsl = {"kind": "lsl", "name": "HealthyHand", "stream_type": None}
    mirror = _record(2, "mirror", 1, 1.5, source=lsl, events=events)
    patient = PatientRecord(1, "P-0001", "left", ("Therapist With A Long Name",))
    session_pdf = pdf.session_report(mirror, patient, None)
    runs = assert_no_overprint(session_pdf)
    _whole_words(runs, pdf.STATISTICS_HEADER)
    _whole_words(runs, ["Time", "Alarm", "Priority", "Finger", "Latched", "Message"])
    flat = " ".join(pdf_text(session_pdf).split())
    assert "live LSL stream named “HealthyHand”" in flat
    assert "low-pass at 4 Hz (delay 40 ms)" in flat and "onto 90 % of the patient" in flat
    assert "None" not in flat and "{'kind'" not in flat
    take = pdf_text(pdf.session_report(_record(3, "mirror", 2, 1.5), patient, None))
    assert "take “grasp, left hand” (id 1), played back once" in " ".join(take.split())

    t = np.arange(4500) / 100.0  # 3 × 15 s
    desired = np.tile((0.5 * (1 - np.cos(2 * np.pi * t / 15.0)))[:, None], (1, 5))
    series = AngleSeries(t, desired, desired * 0.9)
    passive = _record(4, "passive", 3, 1.0, booking_id=7, events=events)
    with_chart = pdf_text(pdf.session_report(passive, patient, series))
    assert "cycle by cycle" in with_chart

    ranges = (RangeRecord(at, (1.2,) * 5, (0.1,) * 5, "goniometer"),)
    booked = (BookingRecord(7, at, "started"),)
    sessions = (_record(1, "mirror", 0, 1.5), mirror, passive, _record(5, "passive", 4, 1.1))
    window = Window(date(2027, 1, 4), date(2027, 1, 17), UTC)
    progress = pdf.progress_report(TherapyHistory(patient, window, sessions, ranges, booked))
    runs = assert_no_overprint(progress)
    _whole_words(runs, ["Session", "Date", "Mode", "Status", "Duration", "Tracking", "Events"])
    assert "mirror completed 53 s 45 s" in " ".join(" ".join(runs).split())
    _whole_words(runs, ["Session", "Time", "Alarm", "Priority", "Finger", "Latched"])
    _whole_words(runs, ["Measured", "Source"])
    assert "Resistance index" not in " ".join(runs)  # none measured: no section


def test_the_resistance_section_is_laid_out_from_its_content() -> None:
    """Five fingers, each measured twice (the ring once): no column prints over the next,
    no header breaks inside a word, the first and the newest of each finger."""
    patient = PatientRecord(1, "P-0001", "left", ())
    window = Window(date(2027, 1, 4), date(2027, 1, 17), UTC)

    def index(k: int, finger: str, day: int) -> ResistanceOut:
        return ResistanceOut(
            id=k,
            run_id=9,
            finger=finger,
            measured_at=datetime(2027, 1, day, 10, tzinfo=UTC),
            method="glove-resistance",
            stiffness_n_m_rad=-0.0004 + 0.001 * k,
            velocity_n_m_s_rad=0.0485 + 0.001 * k,
            slow_kpa=14.7,
            fast_kpa=63.6,
            slow_rad_s=0.21,
            fast_rad_s=0.98,
        )

    measured = [index(k, f, 5) for k, f in enumerate(FINGERS)]
    measured += [index(10 + k, f, 12) for k, f in enumerate(FINGERS) if f != "ring"]
    history = TherapyHistory(patient, window, (), (), (), resistance=tuple(measured))
    runs = assert_no_overprint(pdf.progress_report(history))
    _whole_words(runs, pdf.RESISTANCE_HEADER)
    flat = " ".join(" ".join(runs).split())
    assert "Resistance index (glove; not a Modified Ashworth score)" in flat
    assert "ring only 05 Jan 2027 10:00 0.0026 0.0515" in flat
    assert "little first 05 Jan 2027 10:00 0.0036 0.0525 0.21 / 0.98" in flat
    assert "little newest 12 Jan 2027 10:00 0.0136 0.0625" in flat
    assert "thumb first 05 Jan 2027 10:00 -0.0004" in flat
    rows = pdf.resistance_rows(history, UTC)
    assert [r[:2] for r in rows[1:]] == [
        [f, which] for f in FINGERS for which in (("only",) if f == "ring" else ("first", "newest"))
    ]
