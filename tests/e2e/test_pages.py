"""Logging in and out, patients, the schedule, bad input; in a real Chromium."""

from __future__ import annotations

import re
from datetime import date, datetime, timedelta

from playwright.sync_api import Browser, Page, Request, expect

from tests.e2e.conftest import ROOT, THERAPIST, E2EServer, log_in, screenshot


def test_log_in_then_out(page: Page) -> None:
    page.goto("/")
    # The form checks before it sends.
    page.get_by_role("button", name="Log in").click()
    expect(page.get_by_text("enter your username")).to_be_visible()
    page.get_by_label("Username").fill(THERAPIST)
    page.get_by_label("Password").fill("not the password")
    page.get_by_role("button", name="Log in").click()
    expect(page.get_by_test_id("form-message")).to_contain_text("wrong username or password")
    log_in(page)
    expect(page.get_by_test_id("who")).to_contain_text("Eve Therapist")
    # The emergency stop is the first control on the page, for the keyboard too.
    page.reload()
    page.get_by_test_id("who").wait_for()
    page.keyboard.press("Tab")
    expect(page.get_by_test_id("estop")).to_be_focused()
    page.get_by_test_id("logout").click()
    expect(page.get_by_test_id("login-notice")).to_contain_text("logged out")
    # The cookie is gone with the login: a reload stays logged out.
    page.reload()
    expect(page.get_by_label("Username")).to_be_visible()


def test_create_a_patient_with_validation_and_no_markup(page: Page) -> None:
    log_in(page)
    posts: list[Request] = []
    page.on("request", lambda r: posts.append(r) if r.method == "POST" else None)
    page.get_by_role("link", name="Patients").click()
    page.get_by_role("button", name="Add a patient").click()
    form = page.get_by_test_id("patient-form")
    form.get_by_label("Patient code").fill("x")
    form.get_by_label("Index").fill("10")
    form.get_by_role("button", name="Add the patient").click()
    expect(form.get_by_text("3–32 letters")).to_have_count(2)  # the hint and the error
    expect(form.get_by_text("must be between 20 and 150 mm")).to_be_visible()
    expect(form.get_by_text("choose the affected side")).to_be_visible()
    assert not [r for r in posts if "/patients" in r.url], "an invalid form was sent"

    form.get_by_label("Patient code").fill("E2E-NEW-7")
    form.get_by_label("Affected side").select_option("left")
    form.get_by_label("Index").fill("76,5")  # a decimal comma is fine
    payload = '<img src=x onerror="window.__pwned=1"><script>window.__pwned=2</script>'
    form.get_by_label("Notes").fill(payload)
    form.get_by_role("button", name="Add the patient").click()
    expect(page.get_by_test_id("patient-code")).to_have_text("E2E-NEW-7")
    # What a user types is text, never markup.
    expect(page.locator(".notes")).to_have_text(payload)
    assert page.evaluate("window.__pwned") is None
    expect(page.get_by_text("Index 77 mm")).to_be_visible()

    # A taken code is refused by the server (409) and shown beside the field.
    page.get_by_role("link", name="Patients").click()
    page.get_by_role("button", name="Add a patient").click()
    form = page.get_by_test_id("patient-form")
    form.get_by_label("Patient code").fill("E2E-NEW-7")
    form.get_by_label("Affected side").select_option("right")
    form.get_by_role("button", name="Add the patient").click()
    expect(form.get_by_role("alert").filter(has_text="is taken")).to_be_visible()

    # The list, and the search by part of the code.
    page.get_by_role("button", name="Close the form").click()
    page.get_by_label("Search by code").fill("NEW-7")
    page.get_by_role("button", name="Search").click()
    table = page.get_by_test_id("patients-table")
    expect(table.get_by_role("link", name="E2E-NEW-7")).to_be_visible()
    expect(table.get_by_role("link", name="E2E-001")).to_have_count(0)
    page.get_by_label("Search by code").fill("<b>zzz</b>")
    page.get_by_role("button", name="Search").click()
    expect(page.get_by_text("No patient's code contains “<b>zzz</b>”.")).to_be_visible()


def test_record_a_range_of_motion_in_degrees(page: Page, e2e_server: E2EServer) -> None:
    log_in(page)
    page.goto(f"/#/patients/{e2e_server.patient_id}")
    page.get_by_role("button", name="Record a measurement").click()
    form = page.get_by_test_id("rom-form")
    form.get_by_label("Thumb flexion, degrees").fill("200")
    form.get_by_role("button", name="Record the range of motion").click()
    expect(form.get_by_text("must be between 0 and 143.2 °")).to_be_visible()
    form.get_by_label("Thumb flexion, degrees").fill("88")
    form.get_by_label("Method").select_option("goniometer, passive")
    form.get_by_label("Measured on").fill("2020-01-01")  # before the newest: refused
    form.get_by_role("button", name="Record the range of motion").click()
    expect(form.get_by_test_id("error-rom-date")).to_contain_text("before the newest")
    expect(form.get_by_label("Thumb flexion, degrees")).to_have_value("88")  # nothing lost
    form.get_by_label("Measured on").fill(date.today().isoformat())
    form.get_by_label("at").fill(datetime.now().strftime("%H:%M"))
    form.get_by_role("button", name="Record the range of motion").click()
    expect(page.get_by_test_id("rom-table").locator("tbody tr").first).to_contain_text("88.0°")
    expect(page.get_by_test_id("rom-table")).to_contain_text("goniometer, passive")
    rom = e2e_server.get(f"/api/v1/patients/{e2e_server.patient_id}")["range_of_motion"]
    assert abs(rom["flexion_rad"][0] - 88 / 57.29577951308232) < 1e-9  # stored in rad
    assert rom["source"] == "goniometer, passive"


def _book(page: Page, code: str, day: date, time: str, minutes: int) -> None:
    form = page.get_by_test_id("booking-form")
    form.get_by_label("Patient", exact=True).select_option(label=code)
    form.get_by_label("Date").fill(day.isoformat())
    form.get_by_label("Start").fill(time)
    form.get_by_label("Duration (min)").fill(str(minutes))
    form.get_by_label("Cycle period (s)").fill("4")
    form.get_by_label("Repetitions").fill("2")
    form.get_by_role("button", name="Book").click()


def test_book_see_a_clash_refused_reschedule_and_cancel(page: Page, e2e_server: E2EServer) -> None:
    r = e2e_server.http.post(
        "/api/v1/patients",
        headers=e2e_server.headers,
        json={
            "code": "E2E-BOOK-2",
            "affected_side": "left",
            "finger_lengths_mm": [60.0, 75.0, 80.0, 75.0, 60.0],
        },
    )
    assert r.status_code == 201, r.text
    day = date.today() + timedelta(days=2)
    log_in(page)
    page.get_by_role("link", name="Schedule").click()
    # One format whatever the browser's locale: a day in another is refused, by field.
    _book(page, e2e_server.patient_code, day, "10:00 AM", 30)
    booking = page.get_by_test_id("booking-form")
    expect(booking.get_by_label("Date")).to_have_attribute("placeholder", "YYYY-MM-DD")
    expect(booking.get_by_test_id("error-book-time")).to_contain_text("HH:MM on the 24-hour clock")
    booking.get_by_label("Date").fill(day.strftime("%m/%d/%Y"))
    booking.get_by_role("button", name="Book").click()
    expect(booking.get_by_test_id("error-book-date")).to_contain_text("the date as YYYY-MM-DD")
    _book(page, e2e_server.patient_code, day, "10:00", 30)
    schedule = page.get_by_test_id("schedule")
    first = schedule.locator("article.booking").filter(has_text="10:00–10:30")
    expect(first).to_contain_text(e2e_server.patient_code)
    expect(page.get_by_role("heading", name=re.compile(day.isoformat()))).to_be_visible()

    # Another patient on the same station, overlapping: refused, and shown, not dropped.
    _book(page, "E2E-BOOK-2", day, "10:15", 30)
    expect(page.get_by_test_id("form-message")).to_contain_text(
        "the station is already booked at that time"
    )
    expect(page.get_by_test_id("clash")).to_contain_text("10:00–10:30")
    expect(first.get_by_text("clash")).to_be_visible()
    screenshot(page, "schedule-clash")

    # Back-to-back is not a clash.
    _book(page, "E2E-BOOK-2", day, "10:30", 30)
    expect(schedule.locator("article.booking").filter(has_text="10:30–11:00")).to_contain_text(
        "E2E-BOOK-2"
    )

    # Reschedule onto the other booking: refused; then to a free slot.
    first.get_by_role("button", name="Reschedule").click()
    first.get_by_label("Start").fill("10:45")
    first.get_by_role("button", name="Move").click()
    expect(first.get_by_test_id("clash")).to_be_visible()
    first.get_by_label("Start").fill("08:00")
    first.get_by_role("button", name="Move").click()
    moved = schedule.locator("article.booking").filter(has_text="08:00–08:30")
    expect(moved).to_contain_text(e2e_server.patient_code)

    # The week, per patient; then cancel (it stays on record, out of the schedule).
    page.get_by_role("button", name="Week").click()
    page.get_by_role("button", name="Per patient").click()
    row = page.get_by_test_id("schedule").get_by_role("row").filter(has_text="E2E-BOOK-2")
    expect(row.get_by_text("10:30–11:00")).to_be_visible()
    screenshot(page, "schedule-week")
    page.get_by_role("button", name="Day", exact=True).click()
    moved = page.get_by_test_id("schedule").locator("article.booking").filter(has_text="08:00")
    moved.get_by_role("button", name="Cancel").click()
    expect(page.get_by_test_id("schedule").get_by_text("08:00–08:30")).to_have_count(0)
    bookings = e2e_server.get("/api/v1/bookings", include_cancelled="true")
    assert any(b["status"] == "cancelled" for b in bookings)


def test_idle_logoff_warns_first(page: Page) -> None:
    page.clock.install()
    log_in(page)
    # 15 min idle timeout (the server's default): the warning a minute before.
    page.clock.run_for("14:10")
    expect(page.get_by_test_id("banner-idle")).to_contain_text("logged off in")
    page.get_by_role("button", name="Stay logged in").click()
    expect(page.get_by_test_id("banner-idle")).to_have_count(0)
    page.clock.run_for("15:05")
    expect(page.get_by_test_id("login-notice")).to_contain_text(
        "logged off after 15 min without activity"
    )


def test_a_lost_server_shows_a_banner_and_recovers(page: Page) -> None:
    log_in(page)
    expect(page.get_by_test_id("banner-offline")).to_have_count(0)
    page.route("**/api/v1/**", lambda route: route.abort("connectionrefused"))
    expect(page.get_by_test_id("banner-offline")).to_be_visible()
    page.unroute("**/api/v1/**")
    expect(page.get_by_test_id("banner-offline")).to_have_count(0)


def test_an_admin_sees_the_same_dashboard(page: Page, e2e_server: E2EServer) -> None:
    log_in(page, "admin", e2e_server.admin_password)
    expect(page.get_by_test_id("who")).to_contain_text("(admin)")
    page.get_by_role("link", name="Patients").click()
    expect(
        page.get_by_test_id("patients-table").get_by_role("link", name="E2E-001")
    ).to_be_visible()


def test_an_admin_creates_a_therapist_and_assigns_a_patient(
    page: Page, browser: Browser, e2e_server: E2EServer
) -> None:
    """Accounts in the dashboard: a new therapist sees no patient and is told why; the
    admin assigns one (from the accounts page and the patient's page), and they see it."""
    log_in(page, "admin", e2e_server.admin_password)
    page.get_by_role("link", name="Accounts").click()
    form = page.get_by_test_id("new-account")
    form.get_by_label("Username").fill("Bad Name")
    form.get_by_test_id("create-account").click()
    expect(form.get_by_test_id("error-username")).to_be_visible()
    expect(form.get_by_test_id("error-full_name")).to_be_visible()
    form.get_by_label("Username").fill("e2e.newcomer")
    form.get_by_label("Full name").fill("New Comer")
    form.get_by_test_id("create-account").click()
    password = page.get_by_test_id("new-password").inner_text()
    assert len(password) >= 12
    expect(page.get_by_test_id("account-e2e.newcomer")).to_contain_text("therapist")
    form.get_by_label("Username").fill("e2e.newcomer")  # taken: the server's 409, typed kept
    form.get_by_label("Full name").fill("Someone Else")
    form.get_by_test_id("create-account").click()
    expect(form.get_by_test_id("form-message")).to_contain_text("taken")
    expect(form.get_by_label("Full name")).to_have_value("Someone Else")
    screenshot(page, "accounts")

    newcomer = browser.new_context(base_url=e2e_server.base, locale="en-GB")
    try:
        other = newcomer.new_page()
        log_in(other, "e2e.newcomer", password)
        other.get_by_role("link", name="Patients").click()
        expect(other.get_by_test_id("patients-empty")).to_contain_text("assigned to you")
        expect(other.get_by_role("link", name="Accounts")).to_have_count(0)

        page.get_by_role(
            "checkbox", name=f"{e2e_server.patient_code} assigned to e2e.newcomer"
        ).check()
        expect(page.get_by_test_id("assign-message")).to_contain_text("now assigned")
        other.reload()
        link = other.get_by_test_id("patients-table").get_by_role(
            "link", name=e2e_server.patient_code
        )
        link.click()
        expect(other.get_by_test_id("assigned-therapists")).to_contain_text("Assigned to you")

        # Unassigned again, from the patient's side.
        page.goto(f"/#/patients/{e2e_server.patient_id}")
        page.get_by_test_id("assigned-therapists").get_by_label(re.compile("^New Comer")).uncheck()
        expect(page.get_by_test_id("assigned-therapists")).to_contain_text("Saved")
        patient = e2e_server.get(f"/api/v1/patients/{e2e_server.patient_id}")
        assert len(patient["therapist_ids"]) == 1, "only the e2e therapist, who created it"
    finally:
        newcomer.close()


def test_a_plan_is_prescribed_on_the_patients_page_and_booked_from(
    page: Page, e2e_server: E2EServer
) -> None:
    log_in(page)
    page.goto(f"/#/patients/{e2e_server.patient_id}")
    page.get_by_role("button", name="New plan").click()
    form = page.get_by_test_id("plan-form")
    form.get_by_label("Plan", exact=True).fill("Passive, 4 weeks")
    form.get_by_label("Sessions per week").fill("0")
    form.get_by_label("Peak flexion (°)").fill("35")
    form.get_by_label("Cycle period (s)").fill("6")
    form.get_by_label("Repetitions").fill("8")
    form.get_by_test_id("plan-save").click()
    expect(form.get_by_test_id("error-plan-per-week")).to_contain_text("1 to 21")
    expect(form.get_by_label("Plan", exact=True)).to_have_value("Passive, 4 weeks")  # kept
    form.get_by_label("Sessions per week").fill("5")
    form.get_by_test_id("plan-save").click()
    plans = page.get_by_test_id("plans-table")
    expect(plans).to_contain_text("peak 35.0° · 6 s × 8")
    plan = e2e_server.get(f"/api/v1/patients/{e2e_server.patient_id}/plans")[-1]
    assert plan["sessions_per_week"] == 5
    assert abs(plan["parameters"]["peak_rad"] - 35 / 57.29577951308232) < 1e-9

    plans.get_by_role("link", name="Book from this plan").last.click()
    booking = page.get_by_test_id("booking-form")
    expect(booking.get_by_test_id("booking-from-plan")).to_contain_text("Passive, 4 weeks")
    expect(booking.get_by_label("Peak flexion (°)")).to_have_value("35")
    expect(booking.get_by_label("Repetitions")).to_have_value("8")
    day = date.today() + timedelta(days=5)
    booking.get_by_label("Patient", exact=True).select_option(label=e2e_server.patient_code)
    booking.get_by_label("Date").fill(day.isoformat())
    booking.get_by_label("Start").fill("14:00")
    booking.get_by_label("Duration (min)").fill("30")
    booking.get_by_role("button", name="Book").click()
    expect(
        page.get_by_test_id("schedule").locator("article.booking").filter(has_text="14:00–14:30")
    ).to_contain_text("peak 35.0°")
    screenshot(page, "schedule-from-plan")


AXE = ROOT / "frontend" / "node_modules" / "axe-core" / "axe.min.js"


def _axe_violations(page: Page) -> list[str]:
    """Serious and critical accessibility violations axe-core finds on the page now."""
    page.add_script_tag(path=str(AXE))
    found = page.evaluate(
        """async () => {
            const r = await axe.run(document);
            return {
                checked: r.passes.length,
                violations: r.violations
                    .filter((v) => v.impact === "serious" || v.impact === "critical")
                    .map((v) => `${v.id} (${v.impact}): ${v.nodes.length}× ${v.help}: `
                         + v.nodes.slice(0, 3).map((n) => n.target.join(" ")).join(" | ")),
            };
        }"""
    )
    assert found["checked"] > 10, "axe-core checked nothing: not injected?"
    return [str(v) for v in found["violations"]]


def test_every_page_passes_axe_core(browser: Browser, e2e_server: E2EServer) -> None:
    """axe-core (the npm package, injected here): no serious or critical violation on the
    login page and on every page a therapist or an admin opens. The page's Content
    Security Policy forbids inline scripts, so this context alone bypasses it to inject
    axe; the page itself is served as always."""
    context = browser.new_context(base_url=e2e_server.base, locale="en-GB", bypass_csp=True)
    try:
        _check_every_page(context.new_page(), e2e_server)
    finally:
        context.close()


def _check_every_page(page: Page, e2e_server: E2EServer) -> None:
    page.goto("/")
    page.get_by_label("Username").wait_for()
    problems = {"login": _axe_violations(page)}
    log_in(page, "admin", e2e_server.admin_password)
    for name, route, ready in (
        ("console", "/#/console", "start-form"),
        ("patients", "/#/patients", "patients-table"),
        ("patient", f"/#/patients/{e2e_server.patient_id}", "rom-table"),
        ("schedule", "/#/schedule", "booking-form"),
        ("accounts", "/#/accounts", "accounts-table"),
        ("audit log", "/#/audit", "audit-table"),
    ):
        page.goto(route)
        page.get_by_test_id(ready).wait_for()
        problems[name] = _axe_violations(page)
    assert all(not v for v in problems.values()), problems
