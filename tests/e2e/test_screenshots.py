"""Every page of the dashboard as docs/frontend.md shows it: one tour through the pages a
therapist and an admin open, each checked for being ready before its picture is taken.

``make screenshots`` runs it with ``PAMDASH_UPDATE_FIGURES=1``, which writes the pictures
to docs/figures/ (``page-*.png``, and the README's ``dashboard.png``); otherwise they go to
test-artifacts/ only, and the tour is a test that every page renders without an error.
"""

from __future__ import annotations

import re

from playwright.sync_api import Page, expect

from tests.e2e.conftest import SCREENSHOT_TIMEOUT_MS, E2EServer, log_in, screenshot
from tests.e2e.test_console import _start_passive, assert_plots_move, show_hand


def _shot(page: Page, name: str) -> None:
    screenshot(page, f"page-{name}", figure=f"page-{name}.png", full_page=False)


def test_every_page_as_the_docs_show_it(page: Page, e2e_server: E2EServer) -> None:
    page.goto("/")
    expect(page.get_by_role("button", name="Log in")).to_be_visible()
    _shot(page, "login")

    log_in(page)
    # The patient's station by its number: another test may have added one listed first.
    _start_passive(page, e2e_server.patient_code, reps=2, station=e2e_server.station_id)
    assert_plots_move(page)
    show_hand(page)
    expect(page.get_by_test_id("glove-indicator")).to_have_attribute(
        "data-level", re.compile("^(pressurised|vented)$")
    )
    page.wait_for_timeout(1500)  # a little more of the trajectory in the picture
    screenshot(page, "console-running", figure="dashboard.png", full_page=False)
    expect(page.get_by_test_id("ended-panel")).to_contain_text("completed", timeout=45_000)
    # Followed with a patient timeout: on a loaded machine the console's renderer (the 3D
    # hand in software GL) has kept a click on the link waiting more than 15 s.
    summary = page.get_by_test_id("open-summary").get_attribute("href")
    assert summary is not None and summary.startswith("#/sessions/")
    page.goto(f"/{summary}", timeout=SCREENSHOT_TIMEOUT_MS)
    expect(page.get_by_test_id("summary-stats").locator('td[data-col="rmse"]').first).to_have_text(
        re.compile(r"^\d+\.\d\d°$")
    )
    expect(page.get_by_test_id("summary-plot-index").locator("canvas")).to_have_count(1)
    _shot(page, "session-summary")

    page.get_by_role("link", name="Patients").click()
    expect(page.get_by_test_id("patients-table")).to_be_visible()
    _shot(page, "patients")
    page.goto(f"/#/patients/{e2e_server.patient_id}")
    expect(page.get_by_test_id("rom-table")).to_be_visible()
    expect(page.get_by_test_id("history-table")).to_be_visible()
    _shot(page, "patient")
    page.goto("/#/schedule?view=week")
    expect(page.get_by_test_id("schedule")).to_be_visible()
    _shot(page, "schedule")
    page.get_by_test_id("logout").click()

    log_in(page, "admin", e2e_server.admin_password)
    page.get_by_role("link", name="Accounts").click()
    expect(page.get_by_test_id("accounts-table")).to_be_visible()
    _shot(page, "accounts")
    page.get_by_role("link", name="Audit log").click()
    expect(page.get_by_test_id("audit-table").locator("tbody tr").first).to_be_visible()
    _shot(page, "audit-log")
