"""Fixtures of the dashboard tests: fake run folders, a dashboard process, headless Chromium."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

CLI = [sys.executable, "-m", "shaketable.cli.main"]
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
# A live run that a loaded CI machine does not stop by itself before the test aborts it: the
# interlocks that a stock kernel's millisecond stalls trip (docs/real-time.md) relaxed, and the
# pretest's timing budget (a loaded host refuses to arm otherwise); the others as shipped.
RELAXED = """[safety]
missed_deadlines_in_row = 100000
rig_timeout_s = 0.2
max_tracking_error_m = 0.1
timing_budget_s = 0.05
"""
# A tiny valid PNG (1 x 1 pixel), so a figure is there to show.
PNG = bytes.fromhex("89504e470d0a1a0a0000000d4948445200000001000000010806000000"
                    "1f15c4890000000d49444154789c6360000002000154a24f5d0000000049454e44ae426082")


def make_run(root: Path, name: str, rmse: float, *, partial: bool = False, n: int = 3000,
             peak_at: int | None = None, phase: bool = False) -> Path:
    d = root / name
    d.mkdir(parents=True)
    metrics = {"motion": "kobe", "controller": name.split("-")[0], "estimator": "aukf",
               "rmse_displacement_mm": rmse, "rmse_velocity_mm_s": 10 * rmse,
               "partial": partial, "safety_stop": "velocity: 0.3 m/s" if partial else None,
               "steps": n, "timing": {"p99_lateness_us": 12.5, "missed_deadlines": 0},
               "adapted_R": [1e-8, 2e-7, 0.01]}
    (d / "metrics.json").write_text(json.dumps(metrics))
    t = np.arange(n) * 1e-3
    x = 0.01 * np.sin(2 * np.pi * t) * rmse
    if peak_at is not None:
        x[peak_at] = 0.5
    with h5py.File(d / "signals.h5", "w") as h5:
        h5["t_s"] = t
        h5["x_m"] = x
        h5["x_ref_m"] = 0.01 * np.sin(2 * np.pi * t)
        if phase:
            h5["phase"] = np.where(t < 0.5, 0, 1)
    (d / "tracking.png").write_bytes(PNG)
    return d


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


class Dashboard:
    def __init__(self, proc: subprocess.Popen, url: str) -> None:
        self.proc, self.url = proc, url

    def get(self, path: str):
        import httpx

        return httpx.get(self.url + path, timeout=30)

    def post(self, path: str, body: dict | None = None):
        import httpx

        return httpx.post(self.url + path, json=body or {}, timeout=30)

    def wait_state(self, states: tuple[str, ...], timeout_s: float) -> dict:
        deadline = time.monotonic() + timeout_s
        st = {}
        while time.monotonic() < deadline:
            st = self.get("/api/live").json()
            if st["state"] in states:
                return st
            time.sleep(0.2)
        raise AssertionError(f"live state {st.get('state')!r}, waited for {states}: {st}")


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
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed at /usr/bin/chromium "
                    "(apt-get install chromium; .ci/run does it)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright (pip) is needed for the browser tests")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()
