"""Active training from the console: parameters checked beside their fields, then the
biofeedback (the cue, the target and the patient's own movement per finger, the count of
successful repetitions, the assistance per repetition plotted as it is scored)."""

from __future__ import annotations

import re

from playwright.sync_api import Page, expect

from tests.e2e.conftest import START_TIMEOUT_MS, E2EServer, log_in, screenshot
from tests.e2e.test_console import _run_id


def test_an_active_session_shows_its_biofeedback(page: Page, e2e_server: E2EServer) -> None:
    log_in(page)
    page.goto(f"/#/console/{e2e_server.station_id}")
    form = page.get_by_test_id("start-form")
    form.get_by_label("Patient", exact=True).select_option(label=e2e_server.patient_code)
    form.get_by_label("Active (assist as needed)").check()
    form.get_by_label("Target flexion (°)").fill("200")
    form.get_by_label("Time to reach it (s)").fill("1")
    form.get_by_test_id("start").click()
    expect(page.get_by_text("at most", exact=False).first).to_be_visible()
    form.get_by_label("Target flexion (°)").fill("45")
    form.get_by_label("Time to reach it (s)").fill("2")
    form.get_by_label("Repetitions").fill("3")
    form.get_by_label("Hold the grasp (s)").fill("0.5")
    form.get_by_test_id("start").click()
    expect(page.get_by_test_id("run-status")).to_have_text("RUNNING", timeout=START_TIMEOUT_MS)
    feedback = page.get_by_test_id("active-feedback")
    # Its first sample: the first session of a fresh checkout's run also compiles the
    # twin's kernels (numba's cache is empty), seconds on this machine.
    expect(feedback).to_be_visible(timeout=45_000)
    expect(page.get_by_test_id("active-cue")).to_have_text("Close your hand")
    for finger in ("thumb", "index", "middle", "ring", "little"):
        expect(page.get_by_test_id(f"bar-{finger}")).to_contain_text("target 45°")
    # The simulated patient cannot move: after the wait the glove starts the movement, and
    # the repetition is scored (fully assisted) and plotted.
    expect(feedback).to_have_attribute("data-phase", "moving", timeout=20_000)
    expect(page.get_by_test_id("assist-plot")).to_be_visible(timeout=20_000)
    # Scored: one repetition or more by now (the count may run ahead of this check).
    expect(page.get_by_test_id("active-successes")).to_contain_text(
        re.compile(r"reached of [123] \(3 planned\)")
    )
    value = page.get_by_test_id("bar-index").locator(".bar-value")
    expect(value).not_to_have_text("–")
    screenshot(page, "console-active")
    run_id = _run_id(page)
    reps = e2e_server.get(f"/api/v1/sessions/{run_id}/repetitions")
    assert {r["initiated_by"] for r in reps} == {"glove"} and all(
        r["assistance"] == 1.0 for r in reps
    )
    page.get_by_test_id("stop").click()
    page.get_by_test_id("stop-confirm").click()
    expect(page.get_by_test_id("ended-panel")).to_be_visible(timeout=20_000)
