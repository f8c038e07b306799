"""The patient's page runs a glove assessment on the simulated glove and confirms the range
it measured: it waits unconfirmed until the therapist confirms it, then is the range. The
station's console, open in a second tab turned to the patient, tells them what to do."""

from __future__ import annotations

import re

from playwright.sync_api import Page, expect

from tests.e2e.conftest import E2EServer, log_in


def test_an_assessment_from_the_patients_page_and_its_range_confirmed(
    page: Page, e2e_server: E2EServer
) -> None:
    # a patient of its own: confirming changes the range other tests rely on
    r = e2e_server.http.post(
        "/api/v1/patients",
        headers=e2e_server.headers,
        json={
            "code": "E2E-ASSESS",
            "affected_side": "right",
            "finger_lengths_mm": [60.0, 75.0, 80.0, 75.0, 60.0],
        },
    )
    assert r.status_code == 201, r.text
    patient_id = r.json()["id"]
    log_in(page)
    page.goto(f"/#/patients/{patient_id}")
    card = page.get_by_test_id("assessments")
    expect(card).to_contain_text("not a Modified Ashworth score")
    # without a confirmed range the passive test is refused, naming the finger
    card.get_by_role("button", name="Start the assessment").click()
    expect(card.get_by_role("alert")).to_contain_text("the thumb has no confirmed range of motion")
    card.get_by_label("Passive range of motion", exact=False).uncheck()
    card.get_by_label("Resistance index", exact=False).uncheck()
    # the patient's screen: the station's console in a second tab
    screen = page.context.new_page()
    screen.goto(f"/#/console/{e2e_server.station_id}")
    card.get_by_role("button", name="Start the assessment").click()
    status = card.get_by_test_id("assessment-status")
    expect(status).to_contain_text("running", timeout=60_000)
    said = screen.get_by_test_id("patient-instruction")
    expect(said).to_contain_text("Active range of motion", timeout=30_000)
    expect(said).to_contain_text("Flex your fingers as far as you can")
    expect(said.get_by_test_id("instruction-seconds")).to_have_text(re.compile(r"— [1-4] s"))
    expect(said).to_contain_text("Open your hand as far as you can", timeout=10_000)
    expect(status).to_contain_text("completed", timeout=60_000)
    # nothing to do once it is over (the stream says so once the run's end is stored)
    expect(said).to_have_count(0, timeout=20_000)
    screen.close()
    waiting = card.get_by_test_id("unconfirmed-ranges")
    expect(waiting).to_contain_text("glove, active")
    expect(page.get_by_test_id("rom-table")).to_contain_text("Not measured")
    waiting.get_by_role("button", name="Confirm as the patient's range").click()
    expect(card).to_contain_text("None. Sessions are limited to the newest confirmed range.")
    expect(page.get_by_test_id("rom-table")).to_contain_text("Newest confirmed")
    expect(page.get_by_test_id("rom-table")).to_contain_text("glove, active")
    rom = e2e_server.get(f"/api/v1/patients/{patient_id}")["range_of_motion"]
    assert rom["source"] == "glove, active" and rom["confirmed_by"]
    e2e_server.stop_live_sessions()
