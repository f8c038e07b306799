"""The session console on the simulated glove: a passive session started from the
page, plots that move, statistics that fill in, the emergency stop (keyboard), the
reset, the end of the session and its summary and downloads; mirror mode from an
uploaded take."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
from playwright.sync_api import Dialog, Locator, Page, expect

from pamcore.mirror import PAPER_MARKERS
from tests.e2e.conftest import (
    START_TIMEOUT_MS,
    THERAPIST,
    E2EServer,
    bearer,
    log_in,
    screenshot,
)
from tests.mirror_helpers import grasp_take_points

FINGERS = ("thumb", "index", "middle", "ring", "little")


def _start_passive(
    page: Page,
    code: str,
    *,
    reps: int = 2,
    peak_deg: str = "40",
    station: int | None = None,
    hand: str | None = None,
) -> None:
    """Start a passive session from the console (of ``station``, else the first listed),
    with the hand model ``hand`` chosen (else the clinic's default)."""
    page.goto("/#/console" if station is None else f"/#/console/{station}")
    form = page.get_by_test_id("start-form")
    form.get_by_label("Patient", exact=True).select_option(label=code)
    form.get_by_label("Peak flexion (°)").fill(peak_deg)
    form.get_by_label("Cycle period (s)").fill("4")
    form.get_by_label("Repetitions").fill(str(reps))
    expect(form.get_by_label("Controller")).to_have_value("pamdash")  # the default
    if hand is not None:
        form.get_by_label("Patient's hand").select_option(hand)
    form.get_by_test_id("start").click()
    expect(page.get_by_test_id("run-status")).to_have_text("RUNNING", timeout=START_TIMEOUT_MS)


SOFTWARE_GL_TIMEOUT_MS = 150_000
"""How long a key may wait for a page that draws the 3D hand in software."""


def show_hand(page: Page) -> None:
    """Show the console's 3D hand: hidden at first here, where Chromium draws in software
    (it would hold up the page for seconds), saying so."""
    hand = page.get_by_role("region", name="3D hand")
    expect(hand.get_by_test_id("hand-hidden")).to_contain_text("no GPU to draw 3D on")
    hand.get_by_role("button", name="Show").click()


def _drawn(page: Page) -> int:
    value = page.get_by_test_id("live-plots").get_attribute("data-drawn-sequence")
    return int(value or -1)


def assert_plots_move(page: Page) -> None:
    """Once the first sample is drawn, new ones are drawn, frame after frame."""
    plots = page.get_by_test_id("live-plots")
    expect(plots).to_have_attribute("data-drawn-sequence", re.compile(r"^\d+$"))
    first = _drawn(page)
    page.wait_for_timeout(1500)
    second = _drawn(page)
    assert second > first >= 0, (first, second)


def _kpa(cell: Locator) -> float:
    text = cell.inner_text()
    match = re.fullmatch(r"(-?\d+\.\d) kPa", text)
    assert match, text
    return float(match.group(1))


def test_a_passive_session_live_then_emergency_stop_and_reset(
    page: Page, e2e_server: E2EServer
) -> None:
    log_in(page)
    page.goto("/#/console")
    form = page.get_by_test_id("start-form")
    # Bad input never leaves the page: a peak beyond the patient's range, a short period.
    form.get_by_label("Patient", exact=True).select_option(label=e2e_server.patient_code)
    form.get_by_label("Peak flexion (°)").fill("150")
    form.get_by_label("Cycle period (s)").fill("2")
    form.get_by_test_id("start").click()
    expect(form.get_by_text(re.compile(r"at most 8\d\.\d° \(the thumb's"))).to_be_visible()
    expect(form.get_by_text("must be between 4 and 120 s")).to_be_visible()

    _start_passive(page, e2e_server.patient_code, reps=20)
    expect(page.get_by_test_id("stream-state")).to_contain_text("live")
    expect(page.get_by_test_id("glove-state")).to_contain_text("readings arriving")
    assert_plots_move(page)
    samples = page.get_by_test_id("live-plots").get_attribute("data-drawn-samples")
    assert samples is not None and int(samples) > 30
    # The statistics fill in (degrees, Table 3's columns) for every driven finger.
    stats = page.get_by_test_id("live-stats")
    for finger in FINGERS:
        expect(stats.locator(f'tr[data-finger="{finger}"] td[data-col="rmse"]')).to_have_text(
            re.compile(r"^\d+\.\d\d°$")
        )
    expect(page.get_by_test_id("measured-index")).to_have_text(re.compile(r"^-?\d+\.\d°$"))
    show_hand(page)
    expect(page.get_by_test_id("hand-frame")).to_have_attribute(
        "src", f"/api/v1/stations/{e2e_server.station_id}/view/"
    )
    page.wait_for_timeout(1500)  # a little more of the trajectory on the screenshot
    screenshot(page, "console-running", full_page=False)

    expect(page.get_by_test_id("glove-indicator")).to_have_attribute(
        "data-level", re.compile("^(pressurised|vented)$")
    )
    # The emergency stop from the keyboard, wherever the focus is: in the 3D hand's frame
    # too (its own document, which the page listens in).
    # Chromium draws it in software here (SwiftShader), in the page's own thread: the key
    # waited 27-72 s for that thread on 2026-12-18 (the 2-core VM), which is why the
    # console hides the hand where there is no GPU (docs/safety.md).
    hand_frame = page.frame_locator('[data-testid="hand-frame"]')
    hand_frame.locator("body").press("Escape", timeout=SOFTWARE_GL_TIMEOUT_MS)
    expect(page.get_by_test_id("run-status")).to_have_text("FAULTED")
    # The glove's state from its measured pressures, in words.
    indicator = page.get_by_test_id("glove-indicator")
    expect(indicator).to_have_attribute("data-level", "faulted")
    expect(indicator).to_contain_text("vented: every chamber below 10 kPa")
    expect(page.get_by_test_id("fault-reason")).to_contain_text("emergency")
    expect(page.get_by_test_id("live-events")).to_contain_text("emergency stop")
    # On both paths: the stop line's too (the page's CSP, the line's CORS, the cookie and
    # the CSRF token all right), audited in the therapist's name.
    on_line = f"session {_run_id(page)} on station {e2e_server.station_id}: emergency-stop"
    admin = bearer(e2e_server.http, "admin", e2e_server.admin_password)
    query: dict[str, str | int] = {"username": THERAPIST, "limit": 50}
    deadline = time.monotonic() + 5.0  # written with the session's own writes
    details: list[str] = []
    while f"{on_line} (stop line)" not in details and time.monotonic() < deadline:
        time.sleep(0.1)
        r = e2e_server.http.get("/api/v1/audit", headers=admin, params=query)
        details = [e["detail"] for e in r.json()["entries"]]
    assert f"{on_line} (stop line)" in details, details
    # Vented: every valve commanded to 0 kPa at once; the chambers' measured pressure
    # falls to zero within the sensors' noise and the supply's ripple (a few kPa).
    expect(page.get_by_test_id("vent-state")).to_contain_text("Every valve is commanded to 0 kPa")
    for f in FINGERS:
        for chamber in "ab":
            expect(page.get_by_test_id(f"command-{chamber}-{f}")).to_have_text("0.0 kPa")
    page.wait_for_timeout(1000)
    pressures = [_kpa(page.get_by_test_id(f"pressure-{c}-{f}")) for c in "ab" for f in FINGERS]
    assert max(pressures) < 8.0, pressures
    screenshot(page, "console-faulted")
    # Faulted means faulted until a person resets: resume is not offered.
    expect(page.get_by_test_id("resume")).to_have_count(0)
    page.get_by_test_id("reset").click()
    expect(page.get_by_test_id("run-status")).to_have_text("PAUSED")
    page.get_by_test_id("resume").click()
    expect(page.get_by_test_id("run-status")).to_have_text("RUNNING")
    page.get_by_test_id("pause").click()
    expect(page.get_by_test_id("run-status")).to_have_text("PAUSED")

    # At a tablet's width, everything still fits, the emergency stop first.
    page.set_viewport_size({"width": 768, "height": 1024})
    page.wait_for_timeout(300)
    assert page.evaluate("document.documentElement.scrollWidth") <= 768
    expect(page.get_by_test_id("estop")).to_be_in_viewport()
    screenshot(page, "console-tablet", full_page=False)
    page.set_viewport_size({"width": 1366, "height": 1000})

    # The clinician's record during the session: pain before, a note.
    record = page.get_by_test_id("session-record")
    record.get_by_label("Pain before (0–10)").select_option("3")
    record.get_by_label("Notes").fill("tolerated the first cycles; <i>as text</i>")
    record.get_by_test_id("record-save").click()
    expect(record.get_by_test_id("record-saved")).to_contain_text("Eve Therapist")

    # Stopping asks why, in the page; the reason is the session's end reason.
    page.get_by_test_id("stop").click()
    page.get_by_test_id("stop-reason").select_option("pain")
    page.get_by_test_id("stop-detail").fill("index MCP")
    page.get_by_test_id("stop-confirm").click()
    expect(page.get_by_test_id("ended-panel")).to_contain_text("aborted")
    expect(page.get_by_test_id("ended-panel")).to_contain_text("pain (index MCP)")
    expect(page.get_by_test_id("glove-indicator")).to_contain_text("NOT MEASURED")
    run_id = _run_id(page)
    events = [e["alarm"] for e in e2e_server.get(f"/api/v1/sessions/{run_id}/events")]
    assert "emergency_stop" in events and "reset" in events
    stored = e2e_server.get(f"/api/v1/sessions/{run_id}/record")
    assert stored["pain_before_nrs"] == 3 and "<i>as text</i>" in stored["notes"]
    assert "pain (index MCP)" in e2e_server.get(f"/api/v1/sessions/{run_id}")["end_reason"]


def _download(page: Page, link: Locator, content_type: str) -> bytes:
    """GET a download link's target with the page's own cookies: 200, of the type."""
    expect(link).to_have_attribute("download", "")
    href = link.get_attribute("href")
    assert href is not None
    response = page.request.get(href)
    assert response.status == 200, (href, response.status, response.text()[:300])
    assert response.headers["content-type"].startswith(content_type), response.headers
    assert "attachment" in response.headers.get("content-disposition", "")
    return response.body()


def _run_id(page: Page) -> int:
    value = page.get_by_test_id("live-console").get_attribute("data-run")
    assert value is not None
    return int(value)


def test_a_session_to_its_end_then_its_summary_and_progress(
    page: Page, e2e_server: E2EServer
) -> None:
    log_in(page)
    # 5 × 4 s: long enough that the stream is still live after the reconnect below on a
    # loaded machine (with 2 × 4 s, CI once saw the session end while the page reconnected).
    _start_passive(page, e2e_server.patient_code, reps=5)
    expect(page.get_by_test_id("stream-state")).to_contain_text("live")
    # The server drops the page's stream (as it drops a viewer that falls behind): the
    # page says so and reconnects by itself.
    e2e_server.drop_viewers(_run_id(page))
    expect(page.get_by_test_id("stream-state")).to_contain_text("live · reconnected 1×")
    run_id = _run_id(page)
    # Then it ends by itself.
    expect(page.get_by_test_id("ended-panel")).to_contain_text("completed", timeout=45_000)
    page.get_by_test_id("open-summary").click()
    summary = page.get_by_test_id("summary")
    expect(page.get_by_test_id("summary-status")).to_have_text("completed")
    stats = page.get_by_test_id("summary-stats")
    for finger in FINGERS:
        row = stats.locator(f'tr[data-finger="{finger}"]')
        expect(row.locator('td[data-col="rmse"]')).to_have_text(re.compile(r"^\d+\.\d\d°$"))
        expect(row.locator('td[data-col="reps"]')).to_have_text(re.compile(r"^\d+$"))
    # The server counts the flexions a finger really made: 5 planned, but a finger that
    # oscillates on the twin can be counted more often (reported to the backend).
    assert int(stats.locator('tr[data-finger="index"] td[data-col="reps"]').inner_text()) >= 1
    for finger in FINGERS:
        expect(summary.get_by_test_id(f"summary-plot-{finger}").locator("canvas")).to_have_count(1)
    # The downloads: plain links, the login's cookie is their authorisation.
    pdf = _download(page, page.get_by_test_id("session-report-pdf"), "application/pdf")
    assert pdf.startswith(b"%PDF")
    csv = _download(page, page.get_by_test_id("session-samples-csv"), "text/csv")
    assert csv.split(b"\n", 1)[0].startswith(b"t_s,")
    screenshot(page, "session-summary")
    run = e2e_server.get(f"/api/v1/sessions/{run_id}")
    assert run["end_reason"] == "all repetitions done"
    index = next(s for s in run["statistics"] if s["finger"] == "index")
    shown = stats.locator('tr[data-finger="index"] td[data-col="rmse"]').inner_text()
    assert abs(float(shown.rstrip("°")) - index["rmse_rad"] * 57.29577951308232) < 0.006
    # Pain after, recorded on the summary; a reload shows what was saved.
    record = page.get_by_test_id("session-record")
    record.get_by_label("Pain after (0–10)").select_option("1")
    record.get_by_test_id("record-save").click()
    expect(record.get_by_test_id("record-saved")).to_contain_text("Saved")
    page.reload()
    expect(page.get_by_test_id("session-record").get_by_label("Pain after (0–10)")).to_have_value(
        "1"
    )

    # The patient's page: the history links here, and progress has its charts.
    page.get_by_role("link", name=f"Patient {e2e_server.patient_code}").click()
    expect(page.get_by_test_id("history-table").get_by_text("completed").first).to_be_visible()
    expect(page.get_by_test_id("progress-rmse").locator("canvas")).to_have_count(1)
    expect(page.get_by_test_id("progress-reached").locator("canvas")).to_have_count(1)
    screenshot(page, "patient-progress")
    exports = page.get_by_test_id("patient-exports")
    expect(exports.get_by_test_id("report-start")).to_have_value(re.compile(r"^\d{4}-\d\d-\d\d$"))
    assert _download(
        page, exports.get_by_test_id("patient-report-pdf"), "application/pdf"
    ).startswith(b"%PDF")
    _download(page, exports.get_by_test_id("patient-statistics-csv"), "text/csv")
    _download(page, exports.get_by_test_id("patient-fhir"), "application/fhir+json")
    # A window that ends before it starts is not offered.
    exports.get_by_test_id("report-start").fill("2030-01-02")
    exports.get_by_test_id("report-end").fill("2030-01-01")
    expect(exports.get_by_text("The first day is after the last.")).to_be_visible()
    expect(exports.get_by_test_id("patient-report-pdf")).to_have_count(0)
    exports.get_by_test_id("report-start").fill("02.01.2030")  # another locale's day
    expect(exports.get_by_role("alert")).to_contain_text("From: write the date as YYYY-MM-DD")


def _grasp_csv() -> bytes:
    """An angle CSV take: 10 s at 100 Hz of a slow grasp, every finger 0 → 1.2 rad (long
    enough that the plots are seen moving before it ends, on a loaded machine too)."""
    rows = ["time_s,thumb_rad,index_rad,middle_rad,ring_rad,little_rad"]
    for k in range(1000):
        t = k / 100
        angle = 0.6 * (1 - math.cos(math.pi * t / 10))
        rows.append(f"{t:.2f}," + ",".join([f"{angle:.4f}"] * 5))
    return ("\n".join(rows) + "\n").encode()


def test_mirror_mode_from_an_uploaded_take(
    page: Page, e2e_server: E2EServer, tmp_path: Path
) -> None:
    """Mirror mode: a file that is not a take is refused with the server's sentence; an
    angle CSV take uploads, a mirror session plays it back (the plots move, desired is
    the healthy hand), and the take can be deleted."""
    log_in(page)
    page.goto("/#/console")
    form = page.get_by_test_id("start-form")
    form.get_by_label("Patient", exact=True).select_option(label=e2e_server.patient_code)
    form.get_by_label("Mirror").check()
    kinds = form.get_by_label("Where the healthy hand's angles come from")
    expect(kinds).to_be_visible()
    expect(kinds.locator("option")).to_have_count(3)
    kinds.select_option("take")
    form.get_by_test_id("start").click()
    expect(page.get_by_test_id("error-start-source")).to_contain_text("choose a take")

    takes = form.get_by_test_id("take-manager")
    file = takes.get_by_label(re.compile("^Upload a take"))
    junk = tmp_path / "junk.csv"
    junk.write_bytes(b"not,a,take\n1,2\n")
    file.set_input_files(junk)
    takes.get_by_test_id("take-upload").click()
    refusal = page.get_by_test_id("error-take-file")
    expect(refusal).to_be_visible()
    assert len(refusal.inner_text()) > 10  # the importer's sentence, whatever it says
    assert e2e_server.get(f"/api/v1/patients/{e2e_server.patient_id}/takes") == []

    grasp = tmp_path / "grasp.csv"
    grasp.write_bytes(_grasp_csv())
    file.set_input_files(grasp)
    takes.get_by_label("Name (optional)").fill("slow grasp")
    takes.get_by_test_id("take-upload").click()
    expect(takes.get_by_test_id("take-message")).to_contain_text("slow grasp")
    expect(form.get_by_label("Take", exact=True)).to_have_value(
        re.compile(r"^\d+$")
    )  # the new take is chosen
    # The mirror settings: which hand is the healthy one, and the smoothing.
    form.get_by_text("Mirror settings").click()
    expect(form.get_by_test_id("healthy-side")).to_contain_text("Healthy hand: left")
    form.get_by_label("Smoothing (Hz)").fill("30")
    form.get_by_test_id("start").click()
    expect(form.get_by_test_id("error-start-cutoff")).to_contain_text("between 0.5 and 10 Hz")
    form.get_by_label("Smoothing (Hz)").fill("3")
    form.get_by_test_id("start").click()
    expect(page.get_by_test_id("run-status")).to_have_text("RUNNING", timeout=START_TIMEOUT_MS)
    expect(page.get_by_test_id("live-plots")).to_contain_text("healthy hand (mapped)")
    assert_plots_move(page)
    run_id = _run_id(page)  # before the screenshot, which can outlast the 10 s take
    screenshot(page, "console-mirror")
    # Played back once: 10 s, then it ends by itself.
    expect(page.get_by_test_id("run-status")).not_to_have_text("RUNNING", timeout=30_000)
    run = e2e_server.get(f"/api/v1/sessions/{run_id}")
    events = e2e_server.get(f"/api/v1/sessions/{run_id}/events")
    assert run["status"] == "completed", (run, events)
    expect(page.get_by_test_id("ended-panel")).to_be_visible()
    assert run["mode"] == "mirror"
    assert "take" in str(run["settings"]), run["settings"]
    assert run["settings"]["parameters"]["cutoff_hz"] == 3, run["settings"]
    assert run["end_reason"] == "the take played to its end"  # not "all repetitions done"

    # Delete the take again.
    page.get_by_role("button", name="New session").click()
    form = page.get_by_test_id("start-form")
    form.get_by_label("Patient", exact=True).select_option(label=e2e_server.patient_code)
    form.get_by_label("Mirror").check()
    form.get_by_label("Where the healthy hand's angles come from").select_option("take")
    form.get_by_label("Take", exact=True).select_option(label="slow grasp (10 s)")
    dialogs: list[str] = []

    def native_dialog(dialog: Dialog) -> None:
        dialogs.append(dialog.message)
        dialog.dismiss()

    page.on("dialog", native_dialog)
    form.get_by_test_id("take-delete").click()
    # The ended session has left the header's live count (the page learns it by polling).
    expect(page.get_by_text(re.compile(r"\d+ sessions? live"))).to_have_count(0, timeout=20_000)
    # Asked in the page, not in a native dialog: Escape still reaches the emergency stop.
    page.keyboard.press("Escape")
    expect(page.get_by_test_id("estop-result")).to_have_text("Nothing is running.")
    form.get_by_test_id("take-delete-keep").click()
    assert len(e2e_server.get(f"/api/v1/patients/{e2e_server.patient_id}/takes")) == 1
    form.get_by_test_id("take-delete").click()
    form.get_by_test_id("take-delete-confirm").click()
    expect(form.get_by_test_id("take-message")).to_contain_text("Deleted")
    assert dialogs == []
    assert e2e_server.get(f"/api/v1/patients/{e2e_server.patient_id}/takes") == []

    # A marker take with a filled gap and an occlusion: the page says what the import
    # found and did, in the server's words, not only its length.
    points, _ = grasp_take_points(3.0, 100.0)
    points[40:45, PAPER_MARKERS.names.index("MIDDLE_PIP"), 2] = np.nan  # 0.05 s: filled
    points[100:200, PAPER_MARKERS.names.index("THUMB_DIP")] = np.nan  # 1 s: left as a gap
    head = ",".join(["time_s"] + [f"{m}_{a}" for m in PAPER_MARKERS.names for a in "xyz"])
    rows = [
        ",".join([f"{k / 100:.4f}"] + ["" if np.isnan(v) else f"{v:.4f}" for v in p.ravel()])
        for k, p in enumerate(points)
    ]
    gappy = tmp_path / "gappy.csv"
    gappy.write_text("\n".join([head, *rows]) + "\n")
    takes.get_by_label(re.compile("^Upload a take")).set_input_files(gappy)
    takes.get_by_label("Name (optional)").fill("gappy")
    takes.get_by_test_id("take-upload").click()
    report = takes.get_by_test_id("take-report")
    expect(report).to_contain_text("THUMB_DIP occluded")
    expect(report).to_contain_text("What the import did")
    form.get_by_test_id("take-delete").click()
    form.get_by_test_id("take-delete-confirm").click()
    expect(takes.get_by_test_id("take-report")).to_have_count(0)
    assert e2e_server.get(f"/api/v1/patients/{e2e_server.patient_id}/takes") == []


def test_the_hand_is_identified_first_then_shown_in_the_summary(
    page: Page, e2e_server: E2EServer
) -> None:
    log_in(page)
    _start_passive(
        page, e2e_server.patient_code, reps=1, station=e2e_server.station_id, hand="identify"
    )
    banner = page.get_by_test_id("identifying")
    expect(banner).to_contain_text(
        re.compile(r"Identifying the patient's hand .* \d+ % done"), timeout=20_000
    )
    # The 13 s protocol, then the prescribed movement; the loop's periods are real time but
    # a loaded machine delays what the page is sent.
    expect(banner).to_be_hidden(timeout=60_000)
    expect(page.get_by_test_id("run-status")).to_have_text("COMPLETED", timeout=30_000)
    page.get_by_test_id("open-summary").click()
    hand = page.get_by_test_id("hand-model")
    expect(hand).to_contain_text("identified at this session's start")
    expect(hand.locator("tbody tr")).to_have_count(5)
    expect(hand).not_to_contain_text("not determined")
