"""The 3D hand's cost: ``HandScene.show`` on the server, frames drawn in the browser.

A scene (``backend.hand.scene``: palm, capsule phalanges as batched meshes, the ghost)
is moved at 60 Hz through a slow flexion sine on every finger for ``--duration``
seconds, while Debian's Chromium (headless, ``--disable-gpu``: WebGL in software, as
on a machine without a GPU) shows it as the dashboard does: through the API's proxy
(``backend.hand.proxy``, here with every browser authorised, on loopback), with
``CLINICAL_STYLE``. It prints the cost of ``show`` (p50, p99) and
the page's frames per second (``requestAnimationFrame`` callbacks counted in the page).

Run: ``.venv/bin/python benchmarks/bench_hand_view.py`` (needs ``make chromium``).
Figures go into ``docs/performance.md`` by hand, with the machine and date.
"""

from __future__ import annotations

import argparse
import platform
import threading
import time

import numpy as np
import uvicorn
from fastapi import FastAPI
from playwright.sync_api import sync_playwright
from starlette.requests import HTTPConnection

from backend.hand.proxy import hand_view_router
from backend.hand.registry import HandViews

CHROMIUM = "/usr/bin/chromium"
DISPLAY_HZ = 60.0
FRAME_COUNTER = """() => new Promise((done) => {
  let frames = 0;
  const started = performance.now();
  const tick = (now) => {
    frames += 1;
    if (now - started < SECONDS * 1000) requestAnimationFrame(tick);
    else done(frames / ((now - started) / 1000));
  };
  requestAnimationFrame(tick);
})"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds measured")
    args = parser.parse_args()
    views = HandViews(base_port=0)
    scene = views.scene(1)
    app = FastAPI()

    async def everyone(connection: HTTPConnection, station_id: int) -> int | None:
        return None

    app.include_router(hand_view_router(views, everyone), prefix="/api/v1")
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning"))
    serving = threading.Thread(target=server.run, name="proxy", daemon=True)
    serving.start()
    while not server.started:
        time.sleep(0.05)
    port = server.servers[0].sockets[0].getsockname()[1]
    costs_s: list[float] = []
    stop = threading.Event()

    def drive() -> None:
        start = time.perf_counter()
        while not stop.is_set():
            t = time.perf_counter() - start
            bend = 0.6 + 0.5 * np.sin(2 * np.pi * 0.25 * t + np.arange(5))
            before = time.perf_counter()
            scene.show(bend, bend + 0.1)
            costs_s.append(time.perf_counter() - before)
            stop.wait(1.0 / DISPLAY_HZ)

    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=CHROMIUM, args=["--headless", "--no-sandbox", "--disable-gpu"]
            )
            page = browser.new_page(viewport={"width": 480, "height": 360})
            page.goto(f"http://127.0.0.1:{port}/api/v1/stations/1/view/")
            deadline = time.monotonic() + 10.0
            while scene.viewer_count == 0 and time.monotonic() < deadline:
                time.sleep(0.1)
            driver = threading.Thread(target=drive, name="hand-driver")
            driver.start()
            time.sleep(1.0)  # past the first frames
            costs_s.clear()
            fps = page.evaluate(FRAME_COUNTER.replace("SECONDS", str(args.duration)))
            stop.set()
            driver.join()
            browser.close()
    finally:
        stop.set()
        server.should_exit = True
        serving.join()
        views.stop_all()
    cost_ms = 1000.0 * np.array(costs_s)
    print(f"machine: {platform.machine()}, Python {platform.python_version()}")
    print(
        f"show() at {DISPLAY_HZ:g} Hz, one browser watching, {cost_ms.size} calls:"
        f" p50 {np.percentile(cost_ms, 50):.3f} ms,"
        f" p99 {np.percentile(cost_ms, 99):.3f} ms"
    )
    print(f"Chromium, software WebGL, 480x360: {fps:.1f} frames/s")


if __name__ == "__main__":
    main()
