"""The 3D hand's cost: ``HandScene.show`` on the server, frames drawn in the browser.

A scene (``backend.hand_view``: palm, capsule phalanges as batched meshes, the ghost)
is moved at 60 Hz through a slow flexion sine on every finger for ``--duration``
seconds, while Debian's Chromium (headless, ``--disable-gpu``: WebGL in software, as
on a machine without a GPU) shows viser's page as the dashboard does, with
``backend.hand_proxy.CLINICAL_STYLE``. It prints the cost of ``show`` (p50, p99) and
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
from playwright.sync_api import sync_playwright

from backend.hand.proxy import CLINICAL_STYLE
from backend.hand.scene import HandScene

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
    scene = HandScene("127.0.0.1", 0)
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
            page.goto(f"http://127.0.0.1:{scene.port}/")
            page.add_style_tag(content=CLINICAL_STYLE.removeprefix("<style data-pamdash>")
                               .removesuffix("</style>"))  # fmt: skip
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
        scene.stop()
    cost_ms = 1000.0 * np.array(costs_s)
    print(f"machine: {platform.machine()}, Python {platform.python_version()}")
    print(f"show() at {DISPLAY_HZ:g} Hz, one browser watching, {cost_ms.size} calls:"
          f" p50 {np.percentile(cost_ms, 50):.3f} ms,"
          f" p99 {np.percentile(cost_ms, 99):.3f} ms")  # fmt: skip
    print(f"Chromium, software WebGL, 480x360: {fps:.1f} frames/s")


if __name__ == "__main__":
    main()
