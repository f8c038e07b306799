"""Mirror mode from live sources, chosen in the page: a real LSL outlet in this process
(the healthy hand's five finger angles, found by the server over loopback), and a second
simulated glove on another station, read for its sensors only."""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterator

import numpy as np
import pytest
from playwright.sync_api import Page, expect

from tests.e2e.conftest import START_TIMEOUT_MS, E2EServer, bearer, log_in, screenshot
from tests.e2e.test_console import _run_id, assert_plots_move
from tests.mirror_helpers import streaming_grasps


@pytest.fixture
def healthy_hand() -> Iterator[str]:
    """A grasp to 1.4 rad every 4 s, over LSL; the stream's name."""
    with streaming_grasps("pamdash-e2e", 4.0, 1.4) as name:
        yield name


def _choose_mirror(page: Page, e2e_server: E2EServer, kind: str) -> None:
    page.goto(f"/#/console/{e2e_server.station_id}")
    form = page.get_by_test_id("start-form")
    form.get_by_label("Patient", exact=True).select_option(label=e2e_server.patient_code)
    form.get_by_label("Mirror").check()
    form.get_by_label("Where the healthy hand's angles come from").select_option(kind)


def _offered(page: Page, label: str, value: str) -> None:
    """Look again for live sources until ``value`` is offered, then choose it."""
    form = page.get_by_test_id("start-form")
    select = form.get_by_label(label, exact=True)
    option = select.locator(f'option[value="{value}"]')
    deadline = time.monotonic() + 20.0
    while option.count() == 0:
        assert time.monotonic() < deadline, f"{value!r} never offered as {label!r}"
        form.get_by_role("button", name="Look again").click()
        page.wait_for_timeout(1000)
    select.select_option(value)


def _runs_to_completion(page: Page, e2e_server: E2EServer, name: str) -> dict[str, object]:
    """Start the chosen session; it runs (the plots move), ends by itself after its
    duration, and is stored with per-finger statistics like a passive session."""
    form = page.get_by_test_id("start-form")
    form.get_by_label("Duration (s)").fill("12")
    form.get_by_test_id("start").click()
    expect(page.get_by_test_id("run-status")).to_have_text("RUNNING", timeout=START_TIMEOUT_MS)
    expect(page.get_by_test_id("live-plots")).to_contain_text("healthy hand (mapped)")
    assert_plots_move(page)
    screenshot(page, name)
    run_id = _run_id(page)
    expect(page.get_by_test_id("run-status")).not_to_have_text("RUNNING", timeout=30_000)
    run: dict[str, object] = e2e_server.get(f"/api/v1/sessions/{run_id}")
    events = e2e_server.get(f"/api/v1/sessions/{run_id}/events")
    assert run["status"] == "completed", (run, events)
    assert run["mode"] == "mirror"
    assert not [e for e in events if e["latched"]], events
    expect(page.get_by_test_id("ended-panel")).to_be_visible()
    stats = run["statistics"]
    assert isinstance(stats, list) and len(stats) == 5, stats
    return run


def test_mirror_mode_from_a_live_lsl_stream(
    page: Page, e2e_server: E2EServer, healthy_hand: str
) -> None:
    log_in(page)
    _choose_mirror(page, e2e_server, "lsl")
    form = page.get_by_test_id("start-form")
    form.get_by_test_id("start").click()
    expect(page.get_by_test_id("error-start-source")).to_contain_text("choose an LSL stream")
    _offered(page, "LSL stream", healthy_hand)
    run = _runs_to_completion(page, e2e_server, "console-mirror-lsl")
    assert healthy_hand in str(run["settings"]), run["settings"]
    samples = e2e_server.get(f"/api/v1/sessions/{run['id']}/samples")
    desired = np.array(samples["desired_rad"], dtype=float)
    measured = np.array(samples["measured_rad"], dtype=float)
    # The grasps reached the loop, mapped into the patient's range, and the index followed.
    assert float(np.nanmax(desired[:, 1])) > 0.8
    assert float(np.nanmax(measured[:, 1])) > 0.6 * float(np.nanmax(desired[:, 1]))


def test_mirror_mode_from_a_second_glove(page: Page, e2e_server: E2EServer) -> None:
    admin = bearer(e2e_server.http, "admin", e2e_server.admin_password)
    name = f"Healthy hand {uuid.uuid4().hex[:4]}"
    r = e2e_server.http.post(
        "/api/v1/stations",
        headers=admin,
        json={"name": name, "location": "bed A"},
    )
    assert r.status_code == 201, r.text
    healthy_station = r.json()["id"]
    try:
        log_in(page)
        _choose_mirror(page, e2e_server, "glove")
        _offered(page, "Station of the healthy hand's glove", str(healthy_station))
        choice = page.get_by_test_id("start-form").get_by_label(
            "Station of the healthy hand's glove"
        )
        expect(choice.locator("option:checked")).to_have_text(name)  # by its name
        # The console's own station cannot be the healthy hand's too.
        expect(choice.locator(f'option[value="{e2e_server.station_id}"]')).to_have_count(0)
        run = _runs_to_completion(page, e2e_server, "console-mirror-glove")
        assert f"'station_id': {healthy_station}" in str(run["settings"]), run["settings"]
    finally:
        r = e2e_server.http.patch(
            f"/api/v1/stations/{healthy_station}", headers=admin, json={"active": False}
        )
        assert r.status_code == 200, r.text
