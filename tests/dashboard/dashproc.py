"""Helpers of the dashboard tests (imported by name: a conftest.py is not a module to import
from, the suite has more than one)."""

from __future__ import annotations

import base64
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np

CLI = [sys.executable, "-m", "shaketable.cli.main"]
CHROMIUM_ENV = ("SHAKETABLE_CHROMIUM", "PLAYWRIGHT_CHROMIUM_EXECUTABLE_PATH")
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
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


def find_chromium() -> tuple[str | None, str]:
    """The browser to drive, as Playwright users name one: the path in SHAKETABLE_CHROMIUM or
    PLAYWRIGHT_CHROMIUM_EXECUTABLE_PATH, else the first Chromium on PATH. Returns (path or
    None, why none)."""
    for var in CHROMIUM_ENV:
        value = os.environ.get(var)
        if value:
            if Path(value).is_file():
                return value, ""
            return None, f"{var}={value} is not a file; point it at a Chromium executable"
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found, ""
    return None, (f"no Chromium on PATH ({', '.join(CHROMIUM_NAMES)}) and neither of "
                  f"{' nor '.join(CHROMIUM_ENV)} set; apt-get install chromium (.ci/run does "
                  "it), or set SHAKETABLE_CHROMIUM to a Chromium executable")


class Dashboard:
    def __init__(self, proc: subprocess.Popen, url: str) -> None:
        self.proc, self.url = proc, url

    def get(self, path: str):
        import httpx

        return httpx.get(self.url + path, timeout=120)  # a guard

    def post(self, path: str, body: dict | None = None):
        import httpx

        return httpx.post(self.url + path, json=body or {}, timeout=120)  # a guard

    def wait_state(self, states: tuple[str, ...], timeout_s: float) -> dict:
        deadline = time.monotonic() + timeout_s
        st = {}
        while time.monotonic() < deadline:
            st = self.get("/api/live").json()
            if st["state"] in states:
                return st
            time.sleep(0.2)
        raise AssertionError(f"live state {st.get('state')!r}, waited for {states}: {st}")


def stalled_client(host: str, port: int) -> socket.socket:
    """A websocket client that completes the handshake and never reads again."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # fills in a fraction of a second
    s.connect((host, port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET /ws/live?rate=60 HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
               f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
               "Sec-WebSocket-Version: 13\r\n\r\n").encode())
    s.recv(1024)  # the 101 answer; nothing after it is ever read
    return s
