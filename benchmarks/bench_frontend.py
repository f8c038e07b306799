"""The dashboard in a real Chromium: bundle size, first load, and whether the live plots
keep up with the stream (5 fingers x 4 plotted series x 30 s, telemetry at 60 Hz).

Starts a pamdash server (SQLite in a temporary folder, the simulated glove), opens the
built dashboard (``make frontend`` first) in Debian's Chromium through playwright, and
measures in the page with the Performance API:

* bundle: every file of ``frontend/dist``, raw and gzip-compressed;
* first load: navigation timing (DOMContentLoaded, load) and first contentful paint of
  the login page with an empty cache, and the wall time until its form is usable;
* live: a passive session on the simulated glove; once the 30 s window is full, for
  ``--measure`` seconds, the animation frames per second, the time of each redraw
  (``performance.measure("pamdash:draw")``), long tasks, and the samples' arrival:
  rate, and each sample's delay relative to the least-delayed one (a page that falls
  behind the stream shows a delay that grows).

Run: ``.venv/bin/python benchmarks/bench_frontend.py [--measure 20] [--json]``.
"""

from __future__ import annotations

import argparse
import gzip
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
from playwright.sync_api import Browser, sync_playwright

from backend.app import FRONTEND_DIST, create_app
from pamcore.parameters import table2_arrays
from tests.api_helpers import PASSWORD, prepare
from tests.e2e.conftest import CHROMIUM, CHROMIUM_ARGS
from tests.live_server import running

WINDOW_S = 30.0
TELEMETRY_HZ = 60.0

PERF_INIT = """
window.__PAMDASH_PERF__ = true;
window.__longTasks = [];
try {
  new PerformanceObserver((l) => {
    for (const e of l.getEntries()) window.__longTasks.push(e.duration);
  }).observe({ type: "longtask", buffered: true });
} catch (e) {}
"""


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))
    return ordered[k]


def bundle() -> dict[str, Any]:
    files = []
    for path in sorted(FRONTEND_DIST.rglob("*")):
        if path.is_file():
            raw = path.read_bytes()
            files.append(
                {
                    "file": str(path.relative_to(FRONTEND_DIST)),
                    "bytes": len(raw),
                    "gzip_bytes": len(gzip.compress(raw, 9)),
                }
            )
    return {
        "files": files,
        "total_bytes": sum(f["bytes"] for f in files),
        "total_gzip_bytes": sum(f["gzip_bytes"] for f in files),
    }


def first_load(browser: Browser, base: str, runs: int) -> dict[str, Any]:
    results = []
    for _ in range(runs):
        ctx = browser.new_context()  # an empty cache every time
        page = ctx.new_page()
        t0 = time.perf_counter()
        page.goto(base + "/")
        page.get_by_label("Username").wait_for()
        wall_ms = (time.perf_counter() - t0) * 1000
        timing = page.evaluate(
            """() => {
              const n = performance.getEntriesByType("navigation")[0];
              const fcp = performance.getEntriesByName("first-contentful-paint")[0];
              return {dcl: n.domContentLoadedEventEnd, load: n.loadEventEnd,
                      fcp: fcp ? fcp.startTime : null,
                      bytes: performance.getEntriesByType("resource")
                        .reduce((s, r) => s + (r.transferSize || 0), n.transferSize || 0)};
            }"""
        )
        results.append({**timing, "wall_to_form_ms": wall_ms})
        ctx.close()

    def med(key: str) -> float:
        return float(statistics.median(r[key] for r in results if r[key] is not None))

    return {
        "runs": runs,
        "dom_content_loaded_ms": med("dcl"),
        "load_ms": med("load"),
        "first_contentful_paint_ms": med("fcp"),
        "wall_to_login_form_ms": med("wall_to_form_ms"),
        "transferred_bytes": med("bytes"),
        "all": results,
    }


RESET = """() => {
  const p = window.__pamdashPerf; p.frames = 0; p.draws = 0; p.lag = []; p.lagMax = 0;
  performance.clearMeasures("pamdash:draw"); window.__longTasks = [];
  const live = window.__pamdashLive; live.arrivals.length = 0;
  window.__benchStart = performance.now();
  window.__benchReconnects = live.info.get().reconnects;
}"""

COLLECT = """() => {
  const p = window.__pamdashPerf, live = window.__pamdashLive;
  const elapsed = (performance.now() - window.__benchStart) / 1000;
  return {
    elapsed_s: elapsed, frames: p.frames, draws: p.draws, lag_ms: p.lag,
    draw_ms: performance.getEntriesByName("pamdash:draw").map((e) => e.duration),
    long_tasks_ms: window.__longTasks, arrivals: live.arrivals,
    points_per_series: live.ring.length,
    reconnects: live.info.get().reconnects - window.__benchReconnects,
    stream: live.info.get().stream, status: live.info.get().status,
  };
}"""


def summarise(out: dict[str, Any], hand: bool) -> dict[str, Any]:
    arrivals = out.pop("arrivals")
    t_s = arrivals[0::2]
    at_ms = arrivals[1::2]
    offsets = [a - t * 1000 for t, a in zip(t_s, at_ms, strict=True)]
    base_offset = min(offsets) if offsets else 0.0
    delay = [o - base_offset for o in offsets]
    half = len(delay) // 2
    draw_ms = out.pop("draw_ms")
    lag_ms = out.pop("lag_ms")
    return {
        "hand": hand,
        "measured_s": out["elapsed_s"],
        "frames_per_s": out["frames"] / out["elapsed_s"],
        "redraws_per_s": out["draws"] / out["elapsed_s"],
        "samples_per_s": len(t_s) / out["elapsed_s"],
        "points_per_series": out["points_per_series"],
        "charts": 10,
        "series_plotted": 25,
        "draw_ms": {
            "p50": percentile(draw_ms, 50),
            "p95": percentile(draw_ms, 95),
            "p99": percentile(draw_ms, 99),
            "max": max(draw_ms, default=float("nan")),
        },
        "sample_to_draw_ms": {"p50": percentile(lag_ms, 50), "p99": percentile(lag_ms, 99)},
        "arrival_delay_ms": {
            "p50": percentile(delay, 50),
            "p99": percentile(delay, 99),
            "first_half_p50": percentile(delay[:half], 50),
            "second_half_p50": percentile(delay[half:], 50),
        },
        "long_tasks": len(out["long_tasks_ms"]),
        "long_task_max_ms": max(out["long_tasks_ms"], default=0.0),
        "reconnects": out["reconnects"],
        "stream": out["stream"],
    }


def synthetic(browser: Browser, base: str, measure_s: float) -> dict[str, Any]:
    """The plots alone: the page's own LiveSession fed 60 Hz in the page (#/bench)."""
    ctx = browser.new_context(viewport={"width": 1366, "height": 1000})
    ctx.add_init_script(PERF_INIT)
    page = ctx.new_page()
    page.goto(f"{base}/#/bench?hz={TELEMETRY_HZ:g}")
    page.wait_for_function("() => window.__pamdashLive?.ring.length > 1700", timeout=30_000)
    page.wait_for_timeout(1000)
    page.evaluate(RESET)
    page.wait_for_timeout(measure_s * 1000)
    out: dict[str, Any] = page.evaluate(COLLECT)
    ctx.close()
    return summarise(out, hand=False)


def live(
    browser: Browser, base: str, patient_id: int, measure_s: float, hand: bool
) -> dict[str, Any]:
    ctx = browser.new_context(viewport={"width": 1366, "height": 1000})
    ctx.add_init_script(PERF_INIT)
    # Chosen either way: unchosen, the console hides it where WebGL is drawn in software.
    shown = "shown" if hand else "hidden"
    ctx.add_init_script(f"localStorage.setItem('pamdash.hand', '{shown}')")
    page = ctx.new_page()
    page.goto(base + "/")
    page.get_by_label("Username").fill("bench.therapist")
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Log in").click()
    form = page.get_by_test_id("start-form")
    form.get_by_label("Patient", exact=True).select_option(str(patient_id))
    form.get_by_label("Peak flexion (°)").fill("60")
    form.get_by_label("Cycle period (s)").fill("10")
    reps = int((WINDOW_S + 5 + measure_s + 5) / 10) + 1
    form.get_by_label("Repetitions").fill(str(reps))
    form.get_by_test_id("start").click()
    page.get_by_test_id("live-plots").wait_for(timeout=30_000)
    # Wait for the window to fill (30 s of samples on every plot).
    page.wait_for_function(
        f"() => (window.__pamdashLive?.ring.length ?? 0) >= {int(WINDOW_S * TELEMETRY_HZ * 0.95)}",
        timeout=60_000,
        polling=500,
    )
    page.evaluate(RESET)
    page.wait_for_timeout(measure_s * 1000)
    out: dict[str, Any] = page.evaluate(COLLECT)
    page.screenshot(path=str(Path(tempfile.gettempdir()) / "bench_frontend_console.png"))
    ctx.close()
    return summarise(out, hand)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--measure", type=float, default=20.0, help="seconds of live timing")
    parser.add_argument("--loads", type=int, default=5, help="first loads to time")
    parser.add_argument("--json", action="store_true")
    parser.add_argument(
        "--no-hand", action="store_true", help="hide the 3D hand (viser draws in software here)"
    )
    args = parser.parse_args()
    if not (FRONTEND_DIST / "index.html").is_file():
        raise SystemExit("bench_frontend: build the dashboard first (make frontend)")
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp)
        settings, admin_password, _station = prepare(
            f"sqlite:///{data / 'pamdash.db'}",
            data,
            unattended_pause_s=600.0,
            telemetry_hz=TELEMETRY_HZ,
        )
        with running(create_app(settings)) as base, httpx.Client(base_url=base) as http:
            admin = http.post(
                "/api/v1/auth/token", json={"username": "admin", "password": admin_password}
            ).json()
            auth = {"Authorization": f"Bearer {admin['access_token']}"}
            http.post(
                "/api/v1/users",
                headers=auth,
                json={
                    "username": "bench.therapist",
                    "full_name": "Bench Therapist",
                    "role": "therapist",
                    "password": PASSWORD,
                },
            ).raise_for_status()
            tok = http.post(
                "/api/v1/auth/token", json={"username": "bench.therapist", "password": PASSWORD}
            ).json()
            therapist = {"Authorization": f"Bearer {tok['access_token']}"}
            patient = http.post(
                "/api/v1/patients",
                headers=therapist,
                json={
                    "code": "BENCH-1",
                    "affected_side": "right",
                    "finger_lengths_mm": [62.0, 78.0, 84.0, 78.0, 62.0],
                },
            ).json()
            flexion, extension = table2_arrays()
            http.post(
                f"/api/v1/patients/{patient['id']}/range-of-motion",
                headers=therapist,
                json={"flexion_rad": flexion.tolist(), "extension_rad": extension.tolist()},
            ).raise_for_status()
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                result: dict[str, Any] = {
                    "bundle": bundle(),
                    "first_load": first_load(browser, base, args.loads),
                    "synthetic": synthetic(browser, base, args.measure),
                    "live": live(browser, base, patient["id"], args.measure, not args.no_hand),
                    "chromium": browser.version,
                }
                browser.close()
            for st in http.get("/api/v1/stations", headers=therapist).json():
                if st["run_id"]:
                    http.post(f"/api/v1/sessions/{st['run_id']}/stop", headers=therapist)
    if args.json:
        print(json.dumps(result, indent=1))
        return
    b, f, lv = result["bundle"], result["first_load"], result["live"]
    print(f"Chromium {result['chromium']}, headless, --disable-gpu")
    print(f"bundle: {b['total_bytes'] / 1024:.1f} KiB, {b['total_gzip_bytes'] / 1024:.1f} KiB gzip")
    for file in b["files"]:
        print(f"  {file['file']}: {file['bytes'] / 1024:.1f} KiB ({file['gzip_bytes'] / 1024:.1f})")
    print(
        f"first load (median of {f['runs']}, empty cache): DOMContentLoaded "
        f"{f['dom_content_loaded_ms']:.0f} ms, load {f['load_ms']:.0f} ms, first paint "
        f"{f['first_contentful_paint_ms']:.0f} ms, login form usable after "
        f"{f['wall_to_login_form_ms']:.0f} ms"
    )
    for name, what in (
        ("synthetic 60 Hz stream in the page, plots alone", result["synthetic"]),
        (
            f"real session, telemetry {TELEMETRY_HZ:g} Hz, "
            f"{'with' if lv['hand'] else 'without'} the 3D hand",
            lv,
        ),
    ):
        d, a = what["draw_ms"], what["arrival_delay_ms"]
        print(
            f"{name} ({what['measured_s']:.1f} s, {what['charts']} charts, "
            f"{what['points_per_series']} points per series): {what['frames_per_s']:.1f} "
            f"frames/s, {what['redraws_per_s']:.1f} redraws/s, {what['samples_per_s']:.1f} "
            "samples/s"
        )
        print(
            f"  redraw of all charts: p50 {d['p50']:.2f} ms, p95 {d['p95']:.2f}, "
            f"p99 {d['p99']:.2f}, max {d['max']:.2f}"
        )
        print(
            f"  sample arrival delay (relative): p50 {a['p50']:.1f} ms, p99 {a['p99']:.1f}; "
            f"first half p50 {a['first_half_p50']:.1f}, second half {a['second_half_p50']:.1f}"
        )
        print(
            f"  sample to screen: p50 {what['sample_to_draw_ms']['p50']:.1f} ms, p99 "
            f"{what['sample_to_draw_ms']['p99']:.1f}; long tasks {what['long_tasks']} (max "
            f"{what['long_task_max_ms']:.0f} ms); reconnects {what['reconnects']}"
        )


if __name__ == "__main__":
    main()
