"""Clinical scales through the API, on SQLite and PostgreSQL: entered, listed, retracted
with a reason; impossible scores refused naming the field and the values it can take,
with nothing stored; only the patient's therapists (and admins) see them; audited."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, TypeVar

import pytest
from alembic import command
from sqlalchemy import Select, inspect, select
from sqlalchemy.orm import Session

from backend.scales.definitions import FUGL_MEYER_HAND, FUGL_MEYER_WRIST
from backend.storage.database import alembic_config, make_engine, upgrade
from backend.storage.models import AuditEntry, ClinicalScaleRecord
from tests.api_helpers import ApiRig, rig_on
from tests.databases import create_pg, drop_pg
from tests.test_reports import check_bundle, pdf_text

Row = TypeVar("Row")
WRIST = {i.key: 1 for i in FUGL_MEYER_WRIST}
HAND = {i.key: 2 for i in FUGL_MEYER_HAND}
FINGER_GRADES = {"thumb": "1+", "index": "2", "middle": "1", "ring": None, "little": "0"}
GOOD: dict[str, dict[str, Any]] = {
    "fugl-meyer": {"wrist": WRIST, "hand": HAND},
    "arat": {"total": 31},
    "box-and-block": {"affected_blocks": 12, "unaffected_blocks": 55},
    "modified-ashworth": {"fingers": FINGER_GRADES},
}


def scales_url(patient_id: int, scale: str = "") -> str:
    return f"/api/v1/patients/{patient_id}/scales" + (f"/{scale}" if scale else "")


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def rig(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[ApiRig]:
    data_dir = tmp_path_factory.mktemp(f"scales-{request.param}")
    with rig_on(request.param, data_dir, f"pamdash_scales_{id(request)}") as made:
        yield made


def _rows(rig: ApiRig, stmt: Select[Row]) -> list[Row]:
    """What the database holds, read apart from the server."""
    assert rig.settings.database_url is not None
    engine = make_engine(rig.settings.database_url)
    try:
        with Session(engine) as db:
            return list(db.scalars(stmt))
    finally:
        engine.dispose()


def stored(rig: ApiRig, patient_id: int) -> list[ClinicalScaleRecord]:
    return _rows(
        rig, select(ClinicalScaleRecord).where(ClinicalScaleRecord.patient_id == patient_id)
    )


def audit_rows(rig: ApiRig, patient_id: int) -> list[AuditEntry]:
    return _rows(
        rig,
        select(AuditEntry)
        .where(AuditEntry.patient_id == patient_id)
        .where(AuditEntry.resource == "clinical_scale")
        .order_by(AuditEntry.id),
    )


def test_each_scale_is_entered_listed_and_retracted_with_a_reason(rig: ApiRig) -> None:
    tid, headers = rig.therapist("scales.enter")
    patient = rig.patient(headers, "SC-ENTER")
    first = datetime(2026, 11, 2, 9, 0, tzinfo=UTC)
    made: dict[str, dict[str, Any]] = {}
    for k, (scale, body) in enumerate(GOOD.items()):
        at = (first + timedelta(days=k)).isoformat()
        r = rig.client.post(
            scales_url(patient, scale),
            headers=headers,
            json={**body, "assessed_at": at, "notes": f"visit {k}"},
        )
        assert r.status_code == 201, r.text
        made[scale] = r.json()
        assert made[scale]["scale"] == scale
        assert made[scale]["entered_by"] == "Scales.Enter"
        assert made[scale]["notes"] == f"visit {k}"
    fm = made["fugl-meyer"]
    assert (fm["wrist_total"], fm["hand_total"], fm["total"]) == (5, 14, 19)
    assert fm["wrist"] == WRIST and fm["hand"] == HAND
    assert made["arat"]["total"] == 31
    assert made["box-and-block"]["affected_blocks"] == 12
    assert made["box-and-block"]["unaffected_blocks"] == 55
    assert made["modified-ashworth"]["fingers"] == FINGER_GRADES

    listed = rig.client.get(scales_url(patient), headers=headers).json()
    assert [s["scale"] for s in listed] == list(GOOD)  # oldest assessment first
    assert listed == list(made.values())
    only = rig.client.get(scales_url(patient), headers=headers, params={"scale": "arat"}).json()
    assert [s["id"] for s in only] == [made["arat"]["id"]]
    r = rig.client.get(scales_url(patient), headers=headers, params={"scale": "barthel"})
    assert r.status_code == 422 and "fugl-meyer" in r.text

    # A retraction needs a reason; the audit row keeps it and what the entry said.
    arat_id = made["arat"]["id"]
    r = rig.client.delete(scales_url(patient, str(arat_id)), headers=headers)
    assert r.status_code == 422 and "reason" in r.text
    r = rig.client.delete(
        scales_url(patient, str(arat_id)),
        headers=headers,
        params={"reason": "entered for the wrong patient"},
    )
    assert r.status_code == 204, r.text
    left = rig.client.get(scales_url(patient), headers=headers).json()
    assert [s["scale"] for s in left] == ["fugl-meyer", "box-and-block", "modified-ashworth"]
    retracted = [a for a in audit_rows(rig, patient) if a.action == "delete"]
    assert len(retracted) == 1
    assert "entered for the wrong patient" in retracted[0].detail
    assert "arat" in retracted[0].detail and "31" in retracted[0].detail
    assert retracted[0].user_id == tid
    again = rig.client.delete(
        scales_url(patient, str(arat_id)), headers=headers, params={"reason": "twice"}
    )
    assert again.status_code == 404
    # Another patient's record is not this patient's to retract.
    other = rig.patient(headers, "SC-ENTER-2")
    r = rig.client.delete(
        scales_url(other, str(fm["id"])), headers=headers, params={"reason": "wrong patient id"}
    )
    assert r.status_code == 404
    assert len(stored(rig, patient)) == 3
    actions = [a.action for a in audit_rows(rig, patient)]
    assert actions.count("create") == 4 and "read" in actions


def fm(**changes: Any) -> dict[str, Any]:
    return {"wrist": dict(WRIST), "hand": dict(HAND), **changes}


BAD: list[tuple[str, dict[str, Any], str, list[str]]] = [
    # scale, body, the field the 422 names, words its message must hold
    ("fugl-meyer", fm(wrist={**WRIST, "circumduction": 3}), "wrist.circumduction", ["0, 1 or 2"]),
    ("fugl-meyer", fm(hand={**HAND, "pincer_grasp": -1}), "hand.pincer_grasp", ["0, 1 or 2"]),
    ("fugl-meyer", fm(hand={**HAND, "hook_grasp": True}), "hand.hook_grasp", ["whole number"]),
    ("fugl-meyer", fm(hand={**HAND, "hook_grasp": "2"}), "hand.hook_grasp", ["whole number"]),
    ("fugl-meyer", fm(hand={**HAND, "hook_grasp": 1.5}), "hand.hook_grasp", ["whole number"]),
    (
        "fugl-meyer",
        fm(wrist={k: v for k, v in WRIST.items() if k != "circumduction"}),
        "wrist",
        ["5 items", "'circumduction' missing", "stability_elbow_90"],
    ),
    (
        "fugl-meyer",
        fm(hand={**HAND, "finger_to_nose": 2}),
        "hand",
        ["7 items", "unknown item 'finger_to_nose'", "spherical_grasp"],
    ),
    ("fugl-meyer", {"wrist": WRIST}, "hand", ["Field required"]),
    ("fugl-meyer", fm(shoulder={}), "shoulder", ["Extra inputs"]),
    ("arat", {"total": 58}, "total", ["0 to 57"]),
    ("arat", {"total": -1}, "total", ["0 to 57"]),
    ("arat", {"total": 30.5}, "total", ["whole number"]),
    (
        "box-and-block",
        {"affected_blocks": -1, "unaffected_blocks": 50},
        "affected_blocks",
        ["0 to 150 blocks"],
    ),
    (
        "box-and-block",
        {"affected_blocks": 10, "unaffected_blocks": 151},
        "unaffected_blocks",
        ["0 to 150 blocks"],
    ),
    ("box-and-block", {"affected_blocks": 10}, "unaffected_blocks", ["Field required"]),
    (
        "modified-ashworth",
        {"fingers": {**FINGER_GRADES, "thumb": "5"}},
        "fingers.thumb",
        ["'0', '1', '1+', '2', '3' or '4'"],
    ),
    (
        "modified-ashworth",
        {"fingers": {**FINGER_GRADES, "index": 2}},
        "fingers.index",
        ["'1+'"],
    ),
    (
        "modified-ashworth",
        {"fingers": {**FINGER_GRADES, "wrist": "1"}},
        "fingers.wrist",
        ["Extra inputs"],
    ),
    ("modified-ashworth", {"fingers": {"thumb": "1"}}, "fingers.index", ["Field required"]),
    (
        "modified-ashworth",
        {"fingers": dict.fromkeys(FINGER_GRADES)},
        "fingers",
        ["at least one finger"],
    ),
    ("arat", {"total": 20, "notes": " padded "}, "notes", ["pattern"]),
]


def _field(loc: list[Any]) -> str:
    assert loc[0] == "body", loc
    return ".".join(str(p) for p in loc[1:])


@pytest.mark.parametrize(("scale", "body", "field", "words"), BAD)
def test_an_impossible_score_is_refused_naming_the_field_and_what_is_allowed(
    rig: ApiRig, scale: str, body: dict[str, Any], field: str, words: list[str]
) -> None:
    headers = rig.admin()
    patient = rig.patient(headers, f"SC-BAD-{BAD.index((scale, body, field, words))}")
    r = rig.client.post(scales_url(patient, scale), headers=headers, json=body)
    assert r.status_code == 422, r.text
    errors = {_field(e["loc"]): e["msg"] for e in r.json()["detail"]}
    assert field in errors, errors
    for word in words:
        assert word in errors[field], errors
    assert stored(rig, patient) == []  # nothing half-stored


def test_a_time_in_the_future_or_beyond_storage_is_refused(rig: ApiRig) -> None:
    headers = rig.admin()
    patient = rig.patient(headers, "SC-WHEN")
    later = (datetime.now(UTC) + timedelta(days=1)).isoformat()
    for at, words in ((later, "in the future"), ("0001-01-01T00:00:00+14:00", "outside the years")):
        r = rig.client.post(
            scales_url(patient, "arat"), headers=headers, json={"total": 12, "assessed_at": at}
        )
        assert r.status_code == 422, r.text
        assert r.json()["detail"][0]["loc"] == ["body", "assessed_at"]
        assert words in r.json()["detail"][0]["msg"]
    r = rig.client.post(
        scales_url(patient, "arat"),
        headers=headers,
        json={"total": 12, "assessed_at": "2026-12-01T10:00:00"},
    )
    assert r.status_code == 422  # a time without its zone is ambiguous
    assert stored(rig, patient) == []


def test_only_the_patient_s_therapists_see_or_change_their_scales(rig: ApiRig) -> None:
    _, own = rig.therapist("scales.own")
    _, other = rig.therapist("scales.other")
    patient = rig.patient(own, "SC-MINE")
    r = rig.client.post(scales_url(patient, "arat"), headers=own, json={"total": 40})
    assert r.status_code == 201
    record = r.json()["id"]
    calls: list[tuple[str, str, dict[str, Any]]] = [
        ("GET", scales_url(patient), {}),
        ("POST", scales_url(patient, "arat"), {"json": {"total": 41}}),
        ("POST", scales_url(patient, "fugl-meyer"), {"json": fm()}),
        ("DELETE", scales_url(patient, str(record)), {"params": {"reason": "not mine"}}),
    ]
    for method, url, kwargs in calls:
        r = rig.client.request(method, url, headers=other, **kwargs)
        assert r.status_code == 403, (method, url, r.text)
    assert len(stored(rig, patient)) == 1
    denied = [a for a in audit_rows(rig, patient) if a.action == "denied"]
    assert len(denied) == 4
    # An admin sees every patient; an unknown patient is a 404.
    assert len(rig.client.get(scales_url(patient), headers=rig.admin()).json()) == 1
    assert rig.client.get(scales_url(987654), headers=rig.admin()).status_code == 404
    # Deleting the patient deletes their scales.
    assert rig.client.delete(f"/api/v1/patients/{patient}", headers=rig.admin()).status_code == 204
    assert stored(rig, patient) == []


@pytest.mark.parametrize("database", ["sqlite", "postgresql"])
def test_the_migration_goes_down_and_up_again(database: str, tmp_path: Path) -> None:
    name = f"pamdash_scales_migration_{id(tmp_path)}"
    url = f"sqlite:///{tmp_path / 'pamdash.db'}" if database == "sqlite" else create_pg(name)
    try:
        upgrade(url)
        command.downgrade(alembic_config(url), "0011")  # the one before the scales (0012)
        engine = make_engine(url)
        assert "clinical_scale" not in inspect(engine).get_table_names()
        engine.dispose()
        upgrade(url)
        engine = make_engine(url)
        assert "clinical_scale" in inspect(engine).get_table_names()
        engine.dispose()
    finally:
        if database == "postgresql":
            drop_pg(name)


def test_the_progress_pdf_and_the_fhir_bundle_carry_the_scales(rig: ApiRig) -> None:
    headers = rig.admin()
    patient = rig.patient(headers, "SC-REPORT")
    entries = [
        ("fugl-meyer", "2026-11-02T09:00:00+00:00", fm()),  # 5 + 14 = 19
        (
            "fugl-meyer",
            "2026-11-30T09:00:00+00:00",
            {"wrist": dict.fromkeys(WRIST, 2), "hand": HAND},
        ),  # 10 + 14 = 24
        ("arat", "2026-11-03T09:00:00+00:00", {"total": 23}),
        ("arat", "2026-12-01T09:00:00+00:00", {"total": 34}),
        (
            "box-and-block",
            "2026-11-04T09:00:00+00:00",
            {"affected_blocks": 9, "unaffected_blocks": 61},
        ),
        (
            "modified-ashworth",
            "2026-11-05T09:00:00+00:00",
            {"fingers": FINGER_GRADES, "notes": "after the stretch"},
        ),
        ("arat", "2026-10-01T09:00:00+00:00", {"total": 5}),  # before the window
    ]
    for scale, at, body in entries:
        r = rig.client.post(
            scales_url(patient, scale), headers=headers, json={**body, "assessed_at": at}
        )
        assert r.status_code == 201, r.text
    window = {"start": "2026-11-01", "end": "2026-12-10"}

    r = rig.client.get(f"/api/v1/patients/{patient}/report.pdf", headers=headers, params=window)
    assert r.status_code == 200
    text = " ".join(pdf_text(r.content).split())
    for words in (
        "Fugl-Meyer upper extremity, wrist and hand",
        "first to last assessment: 19 → 24 points (+5)",
        "Action Research Arm Test",
        "first to last assessment: 23 → 34 points (+11)",
        "Box and Block Test",
        "15 %",  # 9 of 61 blocks
        "Modified Ashworth Scale, finger flexors",
        "after the stretch",
        "not tested",
    ):
        assert words in text, words
    assert "→ 34" in text and "5 → 34" not in text  # the October one is outside the window

    r = rig.client.get(f"/api/v1/patients/{patient}/fhir", headers=headers, params=window)
    assert r.status_code == 200
    bundle = check_bundle(r.text)
    observations = [
        e["resource"] for e in bundle["entry"] if e["resource"]["resourceType"] == "Observation"
    ]
    by_code: dict[str, list[dict[str, Any]]] = {}
    for o in observations:
        assert o["category"][0]["coding"][0]["code"] == "survey"
        by_code.setdefault(o["code"]["coding"][0]["code"], []).append(o)
    fugl_meyer = by_code["fugl-meyer-wrist-hand"]
    assert [o["valueQuantity"]["value"] for o in fugl_meyer] == [19, 24]
    items = {c["code"]["coding"][0]["code"]: c for c in fugl_meyer[0]["component"]}
    assert items["fugl-meyer-wrist"]["valueQuantity"]["value"] == 5
    assert items["fugl-meyer-hand-pincer_grasp"]["valueInteger"] == 2
    assert len(items) == 2 + 12
    assert [o["valueQuantity"]["value"] for o in by_code["arat-total"]] == [23, 34]
    (bbt,) = by_code["box-and-block"]
    assert [c["valueQuantity"]["value"] for c in bbt["component"]] == [9, 61]
    ashworth = by_code["modified-ashworth-finger-flexors"]
    assert {o["bodySite"]["text"]: o["valueCodeableConcept"]["text"] for o in ashworth} == {
        "right thumb": "1+",
        "right index": "2",
        "right middle": "1",
        "right little": "0",
    }  # the ring finger was not tested: no Observation
    assert ashworth[0]["note"] == [{"text": "after the stretch"}]
    # Every code the export names is one it defines, and none is LOINC's.
    assert "loinc" not in r.text.lower()
    assert check_bundle(
        rig.client.get(
            f"/api/v1/patients/{patient}/fhir",
            headers=headers,
            params={**window, "type": "transaction"},
        ).text,
        "transaction",
    )
