"""Clinical scales on the patient's page, in a real Chromium: a Fugl-Meyer and a Modified
Ashworth entered through their forms (checked before sending), then their trends."""

from __future__ import annotations

from datetime import date

from playwright.sync_api import Browser, Page, expect

from backend.scales.definitions import FUGL_MEYER_HAND, FUGL_MEYER_WRIST
from tests.e2e.conftest import E2EServer, log_in, screenshot
from tests.e2e.test_pages import _axe_violations

SCALE_LABELS = (
    "Fugl-Meyer, wrist and hand",
    "Action Research Arm Test",
    "Box and Block Test",
    "Modified Ashworth, finger flexors",
)


def test_enter_a_fugl_meyer_and_an_ashworth_and_see_their_trends(
    page: Page, e2e_server: E2EServer
) -> None:
    http, headers = e2e_server.http, e2e_server.headers
    r = http.post(
        "/api/v1/patients",
        headers=headers,
        json={
            "code": "E2E-SCALES",
            "affected_side": "left",
            "finger_lengths_mm": [60.0, 75.0, 80.0, 75.0, 60.0],
        },
    )
    assert r.status_code == 201, r.text
    patient = r.json()["id"]
    earlier = {  # six weeks before: 0 + 3 × 1 + 4 × 2 = 11 of 24
        "assessed_at": "2026-11-02T09:00:00+00:00",
        "wrist": {i.key: 0 for i in FUGL_MEYER_WRIST},
        "hand": {i.key: 1 for i in FUGL_MEYER_HAND[:3]} | {i.key: 2 for i in FUGL_MEYER_HAND[3:]},
    }
    r = http.post(f"/api/v1/patients/{patient}/scales/fugl-meyer", headers=headers, json=earlier)
    assert r.status_code == 201, r.text

    log_in(page)
    page.goto(f"/#/patients/{patient}")
    card = page.get_by_test_id("scales-card")
    card.get_by_test_id("scale-choice").select_option(label="Fugl-Meyer, wrist and hand")
    form = page.get_by_test_id("scale-form-fugl-meyer")
    form.get_by_label("Wrist circumduction").select_option("2")
    form.get_by_role("button", name="Enter the Fugl-Meyer").click()
    # Every item must be scored: the form says so beside each one left out, sends nothing.
    expect(form.get_by_text("score it 0, 1 or 2")).to_have_count(11)
    for item in FUGL_MEYER_WRIST + FUGL_MEYER_HAND:
        form.get_by_label(item.label, exact=True).select_option(
            "1" if item in FUGL_MEYER_WRIST else "2"
        )
    form.get_by_label("Assessed on").fill(date.today().isoformat())
    form.get_by_label("at", exact=True).fill("00:01")
    form.get_by_label("Notes (one line)").fill("after a week of passive sessions")
    form.get_by_role("button", name="Enter the Fugl-Meyer").click()
    expect(form).to_be_hidden()
    table = page.get_by_test_id("scales-table")
    expect(table.locator("tbody tr").first).to_contain_text("19 of 24")
    expect(table).to_contain_text("after a week of passive sessions")

    card.get_by_test_id("scale-choice").select_option(label="Modified Ashworth, finger flexors")
    form = page.get_by_test_id("scale-form-modified-ashworth")
    form.get_by_role("button", name="Enter the Modified Ashworth").click()
    expect(form.get_by_text("grade at least one finger")).to_be_visible()
    form.get_by_label("Thumb").select_option("1+")
    form.get_by_label("Index").select_option("2")
    form.get_by_label("Little").select_option("0")
    form.get_by_role("button", name="Enter the Modified Ashworth").click()
    expect(form).to_be_hidden()
    expect(table.locator("tbody tr").first).to_contain_text("thumb 1+, index 2, middle –")

    # The trends, in Progress: a chart per scale and what changed.
    fm_trend = page.get_by_test_id("scale-trend-fugl-meyer")
    expect(fm_trend.locator("canvas")).to_have_count(1)
    expect(page.get_by_test_id("scale-trend-text-fugl-meyer")).to_contain_text("2 assessments")
    expect(page.get_by_test_id("scale-trend-text-fugl-meyer")).to_contain_text(
        "11 of 24 → 19 of 24"
    )
    expect(page.get_by_test_id("scale-trend-text-modified-ashworth")).to_contain_text(
        "One assessment"
    )
    expect(page.get_by_test_id("scale-trend-modified-ashworth").locator("canvas")).to_have_count(1)
    page.get_by_test_id("scale-trends").scroll_into_view_if_needed()
    screenshot(page, "scales-trends")

    stored = e2e_server.get(f"/api/v1/patients/{patient}/scales")
    assert [s["scale"] for s in stored] == ["fugl-meyer", "fugl-meyer", "modified-ashworth"]
    assert stored[1]["wrist_total"] == 5 and stored[1]["hand_total"] == 14
    assert stored[2]["fingers"] == {
        "thumb": "1+",
        "index": "2",
        "middle": None,
        "ring": None,
        "little": "0",
    }

    # Retracting one asks why, then it is gone.
    table.locator("tbody tr").first.get_by_role("button", name="Retract").click()
    table.get_by_role("button", name="Retract", exact=True).first.click()
    expect(table.get_by_text("say why")).to_be_visible()
    table.get_by_label("Why retract it?").fill("grades belong to the other hand")
    table.get_by_role("button", name="Retract", exact=True).first.click()
    expect(table.locator("tbody tr")).to_have_count(2)
    assert len(e2e_server.get(f"/api/v1/patients/{patient}/scales")) == 2


def test_the_scales_card_and_its_forms_pass_axe_core(
    browser: Browser, e2e_server: E2EServer
) -> None:
    """No serious or critical axe-core violation with entries listed, their trends drawn
    and each form open (the CSP bypassed in this context only, to inject axe)."""
    patient = e2e_server.patient_id
    for scale, body in (
        ("arat", {"total": 20}),
        ("box-and-block", {"affected_blocks": 4, "unaffected_blocks": 58}),
    ):
        r = e2e_server.http.post(
            f"/api/v1/patients/{patient}/scales/{scale}", headers=e2e_server.headers, json=body
        )
        assert r.status_code == 201, r.text
    context = browser.new_context(base_url=e2e_server.base, locale="en-GB", bypass_csp=True)
    try:
        page = context.new_page()
        log_in(page)
        page.goto(f"/#/patients/{patient}")
        page.get_by_test_id("scale-trend-box-and-block").wait_for()
        for label in SCALE_LABELS:
            page.get_by_test_id("scale-choice").select_option(label=label)
            page.locator("[data-testid^=scale-form-]").get_by_role("button").click()  # errors shown
            assert _axe_violations(page) == [], label
    finally:
        context.close()
