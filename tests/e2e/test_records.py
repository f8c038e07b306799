"""The administration and records pages in a real Chromium: the audit log (filters,
paging, CSV; refused to a therapist), a plan edited with a peak per finger, a passive
session with a finger's own peak shown on its summary, and a take's format chosen on
upload with its angles previewed."""

from __future__ import annotations

import math
import re
from pathlib import Path

from playwright.sync_api import Page, expect

from tests.e2e.conftest import (
    SCREENSHOT_TIMEOUT_MS,
    START_TIMEOUT_MS,
    E2EServer,
    log_in,
    screenshot,
)

DEG = 180 / math.pi


def _own_patient(e2e_server: E2EServer, code: str) -> int:
    """A patient of the e2e therapist's own, with Table 2's range (thumb 89.0°), so what a
    test leaves behind (plans, takes) is nobody else's."""
    r = e2e_server.http.post(
        "/api/v1/patients",
        headers=e2e_server.headers,
        json={
            "code": code,
            "affected_side": "right",
            "finger_lengths_mm": [62.0, 78.0, 84.0, 78.0, 62.0],
        },
    )
    assert r.status_code == 201, r.text
    patient_id: int = r.json()["id"]
    return patient_id


def test_an_admin_filters_pages_and_exports_the_audit_log(
    page: Page, e2e_server: E2EServer
) -> None:
    for _ in range(60):  # more than one page (50) of the therapist's reads of this patient
        e2e_server.get(f"/api/v1/patients/{e2e_server.patient_id}")
    log_in(page, "admin", e2e_server.admin_password)
    page.get_by_role("link", name="Audit log").click()
    expect(page.get_by_test_id("audit-table")).to_be_visible()
    form = page.get_by_test_id("audit-filter")
    form.get_by_label("Who", exact=True).select_option(label="Eve Therapist (e2e.therapist)")
    form.get_by_label("Whose data").select_option(label=e2e_server.patient_code)
    form.get_by_label("What").select_option("read")
    form.get_by_test_id("audit-apply").click()
    table = page.get_by_test_id("audit-table")
    expect(page.get_by_test_id("audit-count")).to_contain_text(
        re.compile(r"Entries 1–50 of \d+ that match")
    )
    rows = table.locator("tbody tr")
    expect(rows).to_have_count(50)
    for cells in rows.all()[:5]:
        expect(cells).to_contain_text("e2e.therapist")
        expect(cells).to_contain_text(e2e_server.patient_code)
    last_of_first = int(rows.last.get_attribute("data-entry") or 0)
    page.get_by_test_id("audit-older").click()
    expect(page.get_by_test_id("audit-count")).to_contain_text("Entries 51–")
    assert int(rows.first.get_attribute("data-entry") or 0) < last_of_first
    page.get_by_test_id("audit-newer").click()
    expect(page.get_by_test_id("audit-count")).to_contain_text("Entries 1–50")
    total = int(re.findall(r"of (\d+)", page.get_by_test_id("audit-count").inner_text())[0])
    assert total >= 60
    screenshot(page, "audit-log")

    # The CSV: every match, with the login's cookie.
    href = page.get_by_test_id("audit-csv").get_attribute("href")
    assert href is not None and "format=csv" in href and "username=e2e.therapist" in href
    exported = page.request.get(href)
    assert exported.status == 200 and exported.headers["content-type"].startswith("text/csv")
    lines = exported.text().strip().split("\n")
    assert lines[0].startswith("id,at,user_id,username,action") and len(lines) == total + 1

    # Days: the last one before the first is refused before anything is sent; a day
    # without entries says so.
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url) if "/api/v1/audit" in r.url else None)
    form.get_by_label("From (day)").fill("2030-01-02")
    form.get_by_label("To (day, included)").fill("1/1/2030")
    form.get_by_test_id("audit-apply").click()
    expect(page.get_by_test_id("error-audit-to")).to_contain_text("write the date as YYYY-MM-DD")
    form.get_by_label("To (day, included)").fill("2030-01-01")
    form.get_by_test_id("audit-apply").click()
    expect(page.get_by_test_id("error-audit-to")).to_contain_text("before the first day")
    assert requests == []
    form.get_by_label("To (day, included)").fill("2030-01-03")
    form.get_by_test_id("audit-apply").click()
    expect(page.get_by_test_id("audit-empty")).to_contain_text("No entry matches these filters")


def test_a_therapist_has_no_audit_log(page: Page) -> None:
    log_in(page)
    expect(page.get_by_role("link", name="Accounts")).to_have_count(0)
    expect(page.get_by_role("link", name="Audit log")).to_have_count(0)
    page.goto("/#/audit")
    expect(page.get_by_test_id("start-form")).to_be_visible()  # the console instead
    refused = page.request.get("/api/v1/audit")
    assert refused.status == 403 and "admin" in refused.json()["detail"]


def test_a_plan_is_edited_with_a_peak_per_finger(page: Page, e2e_server: E2EServer) -> None:
    patient_id = _own_patient(e2e_server, "E2E-PLAN")
    r = e2e_server.http.post(
        f"/api/v1/patients/{patient_id}/plans",
        headers=e2e_server.headers,
        json={
            "title": "Passive, 4 weeks",
            "sessions_per_week": 3,
            "parameters": {"mode": "passive", "peak_rad": 0.7, "period_s": 8.0, "repetitions": 5},
        },
    )
    assert r.status_code == 201, r.text
    plan_id = r.json()["id"]
    log_in(page)
    page.goto(f"/#/patients/{patient_id}")
    plans = page.get_by_test_id("plans-table")
    plans.get_by_role("button", name="Edit the plan “Passive, 4 weeks”").click()
    form = page.get_by_test_id("plan-edit-form")
    expect(form.get_by_label("Plan", exact=True)).to_have_value("Passive, 4 weeks")
    expect(form.get_by_label("Peak flexion (°)")).to_have_value("40.1")  # 0.7 rad, rounded down
    form.get_by_label("Plan", exact=True).fill("Passive, 6 weeks")
    form.get_by_label("Peak flexion (°)").fill("100")  # within all but the thumb and little
    form.get_by_text("A peak per finger").click()
    form.get_by_label("Thumb peak (°)").fill("95")
    form.get_by_label("Little peak (°)").fill("60")
    form.get_by_test_id("plan-save").click()
    # Each finger's own range, before anything is sent: the thumb's is 89.0° (Table 2's,
    # as the patient's range is not measured yet), and what was typed is kept.
    expect(form.get_by_test_id(f"error-plan-{plan_id}-peak-thumb")).to_have_text(
        "at most 89.0° (the thumb's measured flexion)"
    )
    expect(form.get_by_label("Plan", exact=True)).to_have_value("Passive, 6 weeks")
    assert e2e_server.get(f"/api/v1/patients/{patient_id}/plans")[0]["title"] == "Passive, 4 weeks"
    form.get_by_label("Thumb peak (°)").fill("30")
    screenshot(page, "plan-edit", figure="page-plan-edit.png", full_page=False)
    form.get_by_test_id("plan-save").click()
    expect(page.get_by_test_id("plan-saved")).to_contain_text("changed")
    expect(plans).to_contain_text("Passive, 6 weeks")
    expect(plans).to_contain_text("peak 100.0° (thumb 30.0°, little 60.0°)")
    (plan,) = e2e_server.get(f"/api/v1/patients/{patient_id}/plans")
    peaks = plan["parameters"]["finger_peaks_rad"]
    assert abs(peaks["thumb"] * DEG - 30) < 1e-9 and abs(peaks["little"] * DEG - 60) < 1e-9
    assert abs(plan["parameters"]["peak_rad"] * DEG - 100) < 1e-9
    # The booking form from the plan starts with its peaks.
    plans.get_by_role("link", name="Book from this plan").click()
    booking = page.get_by_test_id("booking-form")
    expect(booking.get_by_label("Thumb peak (°)")).to_have_value("30")


def test_a_finger_s_own_peak_is_driven_and_shown_on_the_summary(
    page: Page, e2e_server: E2EServer
) -> None:
    log_in(page)
    page.goto(f"/#/console/{e2e_server.station_id}")  # another test may add a station
    form = page.get_by_test_id("start-form")
    form.get_by_label("Patient", exact=True).select_option(label=e2e_server.patient_code)
    form.get_by_label("Peak flexion (°)").fill("40")
    form.get_by_label("Cycle period (s)").fill("4")
    form.get_by_label("Repetitions").fill("1")
    form.get_by_text("A peak per finger").click()
    form.get_by_label("Ring peak (°)").fill("150")
    form.get_by_test_id("start").click()
    expect(form.get_by_text("at most 119.0° (the ring's measured flexion)")).to_be_visible()
    form.get_by_label("Ring peak (°)").fill("25")
    form.get_by_test_id("start").click()
    expect(page.get_by_test_id("run-status")).to_have_text("RUNNING", timeout=START_TIMEOUT_MS)
    expect(page.get_by_test_id("ended-panel")).to_contain_text("completed", timeout=45_000)
    # Followed with a patient timeout: on a loaded machine the console's renderer (the 3D
    # hand in software GL) has kept a click on the link waiting more than 15 s.
    summary = page.get_by_test_id("open-summary").get_attribute("href")
    assert summary is not None and summary.startswith("#/sessions/")
    page.goto(f"/{summary}", timeout=SCREENSHOT_TIMEOUT_MS)
    stats = page.get_by_test_id("summary-stats")
    expect(stats.locator('tr[data-finger="ring"] td[data-col="planned"]')).to_have_text("25.0°")
    expect(stats.locator('tr[data-finger="index"] td[data-col="planned"]')).to_have_text("40.0°")
    # The ring reached about its own peak, not the others'.
    reached = stats.locator('tr[data-finger="ring"] td[data-col="reached"]').inner_text()
    assert float(reached.rstrip("°")) < 33, reached


def _angle_csv(seconds: float = 3.0) -> bytes:
    rows = ["time_s,thumb_rad,index_rad,middle_rad,ring_rad,little_rad"]
    for k in range(int(seconds * 100)):
        t = k / 100
        rows.append(
            f"{t:.2f},"
            + ",".join(f"{0.2 * (i + 1) * math.sin(math.pi * t / seconds):.4f}" for i in range(5))
        )
    return ("\n".join(rows) + "\n").encode()


def test_a_take_s_format_is_chosen_on_upload_and_its_angles_previewed(
    page: Page, e2e_server: E2EServer, tmp_path: Path
) -> None:
    patient_id = _own_patient(e2e_server, "E2E-TAKE")
    code = "E2E-TAKE"
    log_in(page)
    page.goto(f"/#/console/{e2e_server.station_id}")  # another test may add a station
    form = page.get_by_test_id("start-form")
    form.get_by_label("Patient", exact=True).select_option(label=code)
    form.get_by_label("Mirror").check()
    form.get_by_label("Where the healthy hand's angles come from").select_option("take")
    takes = form.get_by_test_id("take-manager")
    # A file whose name does not say its format: the server asks for it ...
    take = tmp_path / "healthy-hand.txt"
    take.write_bytes(_angle_csv())
    takes.get_by_label(re.compile("^Upload a take")).set_input_files(take)
    takes.get_by_test_id("take-upload").click()
    expect(page.get_by_test_id("error-take-file")).to_contain_text("say the format")
    # ... and the form lets the therapist say it, as the API names them.
    formats = takes.get_by_label("Format")
    assert formats.locator("option").evaluate_all("os => os.map(o => o.value)") == [
        "",
        "c3d",
        "marker-csv",
        "angle-csv",
    ]
    expect(takes.get_by_label("Marker set")).to_be_visible()
    formats.select_option("angle-csv")
    expect(takes.get_by_label("Marker set")).to_have_count(0)  # angles need no marker names
    takes.get_by_test_id("take-upload").click()
    expect(takes.get_by_test_id("take-message")).to_contain_text(
        "Uploaded “healthy-hand.txt”: 3.0 s."
    )
    preview = takes.get_by_test_id("take-preview")
    expect(preview).to_contain_text("300 frames")
    for finger in ("thumb", "index", "middle", "ring", "little"):
        expect(preview.get_by_test_id(f"take-preview-{finger}").locator("canvas")).to_have_count(1)
    screenshot(page, "take-preview", figure="page-take-preview.png")
    (stored,) = e2e_server.get(f"/api/v1/patients/{patient_id}/takes")
    assert stored["frames"] == 300 and stored["source"]
