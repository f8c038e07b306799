"""The browser suite: a real pamdash server (uvicorn in a thread, SQLite, the simulated
glove) serving the built dashboard, driven by Debian's Chromium through playwright.

The dashboard must be built first (``make frontend``; ``make test`` does it) and
Chromium installed (``make chromium``). Screenshots go to ``test-artifacts/``; with
``PAMDASH_UPDATE_FIGURES=1`` (``make screenshots``) the pages' pictures in docs/frontend.md
and the README's ``docs/figures/dashboard.png`` are replaced too.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi import FastAPI
from playwright.sync_api import (
    Browser,
    BrowserContext,
    Page,
    Playwright,
    expect,
    sync_playwright,
)

from backend.app import FRONTEND_DIST, create_app
from hardware.process import START_TIMEOUT_S
from pamcore.parameters import table2_arrays
from tests.api_helpers import PASSWORD, prepare
from tests.live_server import running

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"
FIGURES = ROOT / "docs" / "figures"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    # Quieter on a machine without a network: nothing to update, sync or sign in to.
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
THERAPIST = "e2e.therapist"
TIMEOUT_MS = 15_000
SCREENSHOT_TIMEOUT_MS = 60_000
START_TIMEOUT_MS = int(1000 * START_TIMEOUT_S)
"""How long a session may take to be running: as long as the server waits for its loop
process (a fresh checkout's first one also compiles and caches the twin's kernels)."""
# Two cores shared with the server, its control-loop process and Chromium: be patient.
expect.set_options(timeout=10_000)


@dataclass
class E2EServer:
    app: FastAPI
    base: str
    http: httpx.Client
    admin_password: str
    station_id: int
    patient_id: int
    patient_code: str
    headers: dict[str, str]

    def get(self, path: str, **params: Any) -> Any:
        r = self.http.get(path, headers=self.headers, params=params)
        assert r.status_code == 200, r.text
        return r.json()

    def drop_viewers(self, run_id: int) -> None:
        """Drop the session's live viewers as the server drops one that falls behind
        (close code 1013): the page must say so and reconnect by itself."""
        channel = self.app.state.sessions.runner(run_id).telemetry

        def drop() -> None:
            for viewer in list(channel._viewers):
                viewer.dropped = True
                channel.leave(viewer)
                while not viewer.queue.empty():
                    viewer.queue.get_nowait()
                viewer.queue.put_nowait(None)

        channel._loop.call_soon_threadsafe(drop)

    def stop_live_sessions(self, timeout_s: float = 20.0) -> None:
        """Whatever a test left running ends here, so the next one finds the station free
        (a session ending by itself at that moment may still be finishing: wait)."""
        deadline = time.monotonic() + timeout_s
        while True:
            live = [st["run_id"] for st in self.get("/api/v1/stations") if st["run_id"]]
            if not live:
                return
            assert time.monotonic() < deadline, f"sessions {live} did not end"
            for run_id in live:
                self.http.post(f"/api/v1/sessions/{run_id}/stop", headers=self.headers)
            time.sleep(0.2)


def bearer(http: httpx.Client, username: str, password: str) -> dict[str, str]:
    r = http.post("/api/v1/auth/token", json={"username": username, "password": password})
    assert r.status_code == 200, r.text
    return {"Authorization": f"Bearer {r.json()['access_token']}"}


@pytest.fixture(scope="package")
def e2e_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[E2EServer]:
    if not (FRONTEND_DIST / "index.html").is_file():
        pytest.fail("the dashboard is not built: run `make frontend` (make test does)")
    data = tmp_path_factory.mktemp("e2e")
    # Nobody watches a session between two steps of a test longer than this.
    settings, admin_password, station_id = prepare(
        f"sqlite:///{data / 'pamdash.db'}",
        data,
        unattended_pause_s=600.0,
        stop_line=True,  # the page's emergency stop takes both paths
        stop_port=0,
        settle_heap=True,  # as a clinic's server
    )
    app = create_app(settings)
    with running(app) as base, httpx.Client(base_url=base, timeout=30) as http:
        admin = bearer(http, "admin", admin_password)
        r = http.post(
            "/api/v1/users",
            headers=admin,
            json={
                "username": THERAPIST,
                "full_name": "Eve Therapist",
                "role": "therapist",
                "password": PASSWORD,
            },
        )
        assert r.status_code == 201, r.text
        headers = bearer(http, THERAPIST, PASSWORD)
        r = http.post(
            "/api/v1/patients",
            headers=headers,
            json={
                "code": "E2E-001",
                "affected_side": "right",
                "finger_lengths_mm": [62.0, 78.0, 84.0, 78.0, 62.0],
            },
        )
        assert r.status_code == 201, r.text
        patient_id = r.json()["id"]
        flexion, extension = table2_arrays()
        r = http.post(
            f"/api/v1/patients/{patient_id}/range-of-motion",
            headers=headers,
            json={"flexion_rad": flexion.tolist(), "extension_rad": extension.tolist()},
        )
        assert r.status_code == 201, r.text
        server = E2EServer(
            app, base, http, admin_password, station_id, patient_id, "E2E-001", headers
        )
        yield server
        server.stop_live_sessions()


@pytest.fixture(scope="package")
def playwright_instance() -> Iterator[Playwright]:
    if not Path(CHROMIUM).is_file():
        pytest.fail(f"{CHROMIUM} is missing: run `make chromium` (make test does)")
    with sync_playwright() as p:
        yield p


@pytest.fixture(scope="package")
def browser(playwright_instance: Playwright) -> Iterator[Browser]:
    b = playwright_instance.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
    yield b
    b.close()


@pytest.fixture
def context(browser: Browser, e2e_server: E2EServer) -> Iterator[BrowserContext]:
    ctx = browser.new_context(
        base_url=e2e_server.base, viewport={"width": 1366, "height": 1000}, locale="en-GB"
    )
    ctx.set_default_timeout(TIMEOUT_MS)
    yield ctx
    ctx.close()
    e2e_server.stop_live_sessions()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Any:
    report = yield
    if report.when == "call":
        item.stash[_FAILED] = report.failed
    return report


_FAILED = pytest.StashKey[bool]()


@pytest.fixture
def page(context: BrowserContext, request: pytest.FixtureRequest) -> Iterator[Page]:
    p = context.new_page()
    errors: list[str] = []
    p.on("pageerror", lambda exc: errors.append(str(exc)))
    yield p
    if request.node.stash.get(_FAILED, False):
        # What the page showed when the test failed, for CI's artefacts.
        screenshot(p, f"failed-{request.node.name}")
    assert not errors, f"the page threw: {errors}"


def log_in(page: Page, username: str = THERAPIST, password: str = PASSWORD) -> None:
    page.goto("/")
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(password)
    page.get_by_role("button", name="Log in").click()
    page.get_by_test_id("who").wait_for()


def screenshot(page: Page, name: str, *, figure: str | None = None, full_page: bool = True) -> Path:
    """Save a screenshot into test-artifacts/ (and docs/figures/ when asked to)."""
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    # A screenshot waits for a frame that includes the 3D hand, drawn in software here; on
    # a machine loaded by other suites that frame has taken more than the default 15 s
    # (with the boxes the hand used to be too). A picture is a record, not a check.
    page.screenshot(path=str(path), full_page=full_page, timeout=SCREENSHOT_TIMEOUT_MS)
    if figure is not None and os.environ.get("PAMDASH_UPDATE_FIGURES") == "1":
        shutil.copyfile(path, FIGURES / figure)
    return path
