"""Screenshots of the dashboard for docs/dashboard.md: the live view during a virtual-rig run,
and the runs view (sorted table, an overlay of two runs, one run opened).

    python tools/dashboard_screenshots.py --runs DIR [--out docs/img]

DIR should hold a few run folders (``shaketable run`` / ``rig run`` results); the live run is
written there too. Needs Debian's chromium at /usr/bin/chromium and the playwright package.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

CLI = [sys.executable, "-m", "shaketable.cli.main"]
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
RELAXED = """[safety]
missed_deadlines_in_row = 100000
rig_timeout_s = 0.2
max_tracking_error_m = 0.1
timing_budget_s = 0.05
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=Path("docs/img"))
    ap.add_argument("--live-seconds", type=float, default=8.0)
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright

    a.out.mkdir(parents=True, exist_ok=True)
    # Under the runs folder: the dashboard takes a config from there or the package's data only.
    cfg = a.runs / "relaxed-screenshots.toml"
    cfg.write_text(RELAXED)
    dash = subprocess.Popen([*CLI, "dashboard", "--port", "0", "--runs", str(a.runs)],
                            stdout=subprocess.PIPE, text=True)
    try:
        url = re.search(r"http://[\d.:]+/", dash.stdout.readline()).group(0)
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            page = b.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(url)
            page.wait_for_function("document.getElementById('conn').textContent === "
                                   "'connected'")
            page.evaluate("""(cfg) => fetch('/api/live/start', {method: 'POST',
                headers: {'content-type': 'application/json'},
                body: JSON.stringify({source: 'virtual', duration_s: 30, watchdog_ms: 200,
                                      config: cfg, name: 'live-screenshot'})})""", str(cfg))
            while page.evaluate("window.dash.framesReceived") < 1:
                st = page.evaluate("window.dash.lastStatus")
                if st and st["state"] == "failed":
                    raise SystemExit(f"the live run failed: {st['message']}")
                time.sleep(0.5)
            time.sleep(a.live_seconds)
            page.screenshot(path=str(a.out / "dashboard-live.png"), full_page=True)
            page.once("dialog", lambda d: d.accept())
            page.click("#abort")
            page.wait_for_function("document.getElementById('live-state').textContent === "
                                   "'done'", timeout=120_000)
            page.screenshot(path=str(a.out / "dashboard-live-aborted.png"), full_page=True)
            page.click("#tab-runs")
            page.wait_for_function("window.dash.runsLoaded >= 1")
            page.click("th[data-key='rmse_displacement_mm']")
            boxes = page.locator("input[data-select]:not([disabled])")
            for i in range(min(3, boxes.count())):
                boxes.nth(i).check()
            page.click("#overlay")
            page.wait_for_function("window.dash.overlaySeries >= 2")
            page.locator("a[data-open]").first.click()
            page.wait_for_timeout(1500)
            page.screenshot(path=str(a.out / "dashboard-runs.png"), full_page=True)
            b.close()
    finally:
        dash.terminate()
        dash.wait(30)
        cfg.unlink(missing_ok=True)
    print(f"wrote {a.out}/dashboard-live.png, dashboard-live-aborted.png, dashboard-runs.png")


if __name__ == "__main__":
    main()
