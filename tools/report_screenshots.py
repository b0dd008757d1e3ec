"""Screenshots of reports' first screen, as a reader opens them: headless Chromium at
1400 x 1000 (the images of docs/evaluation.md and docs/campaigns.md).

    python tools/report_screenshots.py REPORT.html OUT.png [REPORT.html OUT.png ...]

e.g. ``python tools/report_screenshots.py /tmp/cmp/report.html docs/img/compare-report.png
/tmp/camp/report.html docs/img/campaign-report.png``. Needs Debian's chromium (apt-get install
chromium) and the playwright package; no browser is downloaded.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

VIEWPORT = {"width": 1400, "height": 1000}
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium() -> str | None:
    """Debian's chromium on the PATH, or None."""
    return shutil.which("chromium")


def screenshot(pages: list[tuple[Path, Path]]) -> None:
    """Each report's first screen to its PNG."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium(), args=ARGS)
        page = browser.new_page(viewport=VIEWPORT)
        for report, png in pages:
            page.goto(report.resolve().as_uri())
            png.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(png))
            print(png)
        browser.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", metavar="REPORT.html OUT.png")
    a = ap.parse_args()
    if len(a.pairs) % 2:
        ap.error(f"{len(a.pairs)} paths: expected pairs of REPORT.html OUT.png")
    pages = [(Path(r), Path(p)) for r, p in zip(a.pairs[::2], a.pairs[1::2], strict=True)]
    for report, _ in pages:
        if not report.is_file():
            print(f"error: report {report} does not exist: give the report.html of a compare "
                  "or campaign folder", file=sys.stderr)
            raise SystemExit(2)
    if chromium() is None:
        print("error: no chromium on the PATH: install chromium: apt-get install chromium",
              file=sys.stderr)
        raise SystemExit(2)
    screenshot(pages)


if __name__ == "__main__":
    main()
