"""Fixtures of the dashboard tests: fake run folders, a dashboard process, headless Chromium."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from dashproc import CHROMIUM_ARGS, CLI, Dashboard, find_chromium, make_run


@pytest.fixture
def runs_dir(tmp_path: Path) -> Path:
    root = tmp_path / "runs"
    root.mkdir()
    make_run(root, "pid-a", 3.0)
    make_run(root, "fsmc-b", 1.0, peak_at=1234)
    make_run(root, "smc-c", 2.0, partial=True)
    (root / ".pid-a.tmp-123").mkdir()  # an unfinished copy: never listed
    (root / ".pid-a.tmp-123" / "metrics.json").write_text("{}")
    camp = root / "campaign1"
    camp.mkdir()
    (camp / "report.md").write_text("# Campaign\n\nok\n")
    return root


@pytest.fixture
def dashboard(runs_dir: Path):
    p = subprocess.Popen([*CLI, "dashboard", "--port", "0", "--runs", str(runs_dir)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        m = re.search(r"http://[\d.]+:\d+/", line)
        if not m:
            p.kill()
            raise RuntimeError(f"dashboard did not start: {line!r} {p.stderr.read()}")
        yield Dashboard(p, m.group(0).rstrip("/"))
    finally:
        p.terminate()
        try:
            p.wait(30)
        except subprocess.TimeoutExpired:
            p.kill()


@pytest.fixture(scope="module")
def browser():
    chromium, why = find_chromium()
    if chromium is None:
        pytest.skip(why)
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright (pip) is needed for the browser tests")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        yield b
        b.close()
