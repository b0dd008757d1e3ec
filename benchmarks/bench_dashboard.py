"""What the live dashboard costs the 1 kHz loop, and how fast the page updates.

Four real-time runs of the same record against a virtual rig (each its own fresh rig):

- ``no dashboard``: ``shaketable rig run`` as before, no ring;
- ``dashboard, no page``: started by ``shaketable dashboard`` (the loop fills the ring),
  nobody reading;
- ``dashboard + browser``: a headless Chromium page on the live view, reading and drawing;
- ``dashboard + stalled reader``: a websocket client that connects, then never reads again
  (its socket buffers fill and the server's sends to it block).

For each: the loop's own timing from the run's metrics.json (wake lateness, compute, missed
deadlines, samples lost); for the browser run also the page's frames received and drawn per
second (its ``window.dash`` counters). Timing on a shared, non-real-time host is noisy: compare
the rows of one invocation, and repeat (``--repeat``).

    python benchmarks/bench_dashboard.py --duration 10 [--repeat 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = [sys.executable, "-m", "shaketable.cli.main"]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
# The interlocks a stock kernel's stalls trip, relaxed so every run records its whole length
# (as docs/real-time.md measures); the tracking limit too (fsmc on the realistic twin reaches
# it on kobe now and then, which would end runs at different lengths), and the pretest's
# timing budget (a loaded host refuses to arm otherwise).
RELAXED = """[safety]
missed_deadlines_in_row = 100000
rig_timeout_s = 0.2
max_tracking_error_m = 0.1
timing_budget_s = 0.05
"""
KEYS = ("p50_lateness_us", "p99_lateness_us", "max_lateness_us", "missed_deadlines",
        "cycles", "p50_compute_us", "p99_compute_us", "max_compute_us")


def _virtual_rig() -> tuple[subprocess.Popen, int]:
    p = subprocess.Popen([*CLI, "rig", "virtual", "--port", "0", "--watchdog-ms", "200"],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = p.stdout.readline()
    m = re.search(r"udp://[\d.]+:(\d+)", line)
    if not m:
        p.kill()
        raise RuntimeError(f"virtual rig: {line!r}")
    return p, int(m.group(1))


def run_plain(work: Path, cfg: Path, a: argparse.Namespace) -> dict:
    rig, port = _virtual_rig()
    try:
        p = subprocess.run([*CLI, "rig", "run", "--rig", f"udp://127.0.0.1:{port}",
                            "--motion", a.motion, "--duration", str(a.duration),
                            "--controller", "fsmc", "--estimator", "aukf", "--config",
                            str(cfg), "--json", "--no-plot", "--out", str(work / "plain")],
                           capture_output=True, text=True, timeout=600)
    finally:
        rig.terminate()
        rig.wait(10)
    if not p.stdout.strip().startswith("{"):
        err = [ln for ln in p.stderr.splitlines() if ln.strip()]
        return {"failed": f"exit {p.returncode}: {err[-1] if err else ''}"}
    return json.loads(p.stdout)


class Dash:
    def __init__(self, runs: Path) -> None:
        self.p = subprocess.Popen([*CLI, "dashboard", "--port", "0", "--runs", str(runs)],
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        m = re.search(r"http://([\d.]+):(\d+)/", self.p.stdout.readline())
        if not m:
            self.p.kill()
            raise RuntimeError("dashboard did not start")
        self.host, self.port = m.group(1), int(m.group(2))
        self.url = f"http://{self.host}:{self.port}"

    def api(self, path: str, body: dict | None = None) -> dict:
        import urllib.request

        req = urllib.request.Request(self.url + path, method="POST" if body is not None
                                     else "GET", data=json.dumps(body).encode() if body
                                     is not None else None,
                                     headers={"content-type": "application/json"})
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.loads(r.read())

    def wait_done(self, timeout_s: float = 600) -> dict:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            st = self.api("/api/live")
            if st["state"] in ("done", "failed"):
                return st
            time.sleep(0.5)
        raise RuntimeError("live run did not end")

    def wait_running(self) -> None:
        while self.api("/api/live")["state"] == "starting":
            time.sleep(0.2)

    def close(self) -> None:
        self.p.terminate()
        try:
            self.p.wait(30)
        except subprocess.TimeoutExpired:
            self.p.kill()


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


def run_dash(work: Path, cfg: Path, a: argparse.Namespace, mode: str) -> dict:
    runs = work / f"runs-{mode}"
    runs.mkdir()
    d = Dash(runs)
    page_stats: dict = {}
    pw = browser = stalled = None
    try:
        # A copy under the runs folder: the dashboard takes a config from there only.
        shutil.copy(cfg, runs / cfg.name)
        opts = {"source": "virtual", "motion": a.motion, "duration_s": a.duration,
                "config": str(runs / cfg.name), "watchdog_ms": 200, "name": "run"}
        if mode == "replay":
            # The page alone, with no real-time processes spinning on the CPUs: a finished
            # run played at real-time pace.
            shutil.copytree(work.parent / "browser-0" / "runs-browser" / "run", runs / "done")
            opts = {"source": "replay", "replay": "done", "name": "run"}
        if mode in ("browser", "replay"):
            from playwright.sync_api import sync_playwright

            pw = sync_playwright().start()
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.goto(d.url + "/")
            page.wait_for_function("document.getElementById('conn').textContent === "
                                   "'connected'")
        if mode == "stalled":
            stalled = stalled_client(d.host, d.port)
        d.api("/api/live/start", opts)
        d.wait_running()
        if mode in ("browser", "replay"):
            page.wait_for_function("window.dash.framesReceived >= 1", timeout=300_000)
            t0, f0 = time.monotonic(), page.evaluate(
                "[window.dash.framesReceived, window.dash.framesDrawn]")
            samples = []
            while d.api("/api/live")["state"] == "running":
                time.sleep(2.1)
                samples.append(page.evaluate("[window.dash.fpsReceived, "
                                             "window.dash.fpsDrawn]"))
            t1, f1 = time.monotonic(), page.evaluate(
                "[window.dash.framesReceived, window.dash.framesDrawn, "
                "window.dash.rowsReceived]")
            page_stats = {
                "frames_per_s_received": (f1[0] - f0[0]) / (t1 - t0),
                "frames_per_s_drawn": (f1[1] - f0[1]) / (t1 - t0),
                "rows_received": f1[2],
                "fps_samples_received_drawn": samples,
            }
        st = d.wait_done()
    finally:
        if stalled is not None:
            stalled.close()
        if browser is not None:
            browser.close()
        if pw is not None:
            pw.stop()
        d.close()
    s = st["summary"] or {"failed": f"{st['state']}: {st['message']}"}
    s["page"] = page_stats
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--motion", default="kobe")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cfg = work / "relaxed.toml"
        cfg.write_text(RELAXED)
        for rep in range(a.repeat):
            for mode in ("plain", "nopage", "browser", "stalled", "replay"):
                w = work / f"{mode}-{rep}"
                w.mkdir()
                load = os.getloadavg()[0]
                s = run_plain(w, cfg, a) if mode == "plain" else run_dash(w, cfg, a, mode)
                t = s.get("timing", {})
                row = {"mode": mode, "load1": load, **{k: t.get(k) for k in KEYS},
                       "samples_missing": s.get("link", {}).get("samples_missing"),
                       "safety_stop": s.get("safety_stop"), "page": s.get("page", {}),
                       "failed": s.get("failed")}
                rows.append(row)
                print(json.dumps(row), flush=True)
    names = {"replay": "replay of a finished run, page only", "plain": "no dashboard",
             "nopage": "dashboard, no page",
             "browser": "dashboard + browser", "stalled": "dashboard + stalled reader"}
    print("\n| run | load | cycles | lateness p50 / p99 / max (µs) | compute p50 / p99 / max (µs)"
          " | missed deadlines | samples lost |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        if r["cycles"] is None:
            if r["mode"] != "replay":
                print(f"| {names[r['mode']]} | {r['load1']:.1f} | {r['failed']} |")
            continue
        print(f"| {names[r['mode']]} | {r['load1']:.1f} | {r['cycles']} | "
              f"{r['p50_lateness_us']:.2f} / {r['p99_lateness_us']:.1f} / "
              f"{r['max_lateness_us']:.0f} | {r['p50_compute_us']:.0f} / "
              f"{r['p99_compute_us']:.0f} / {r['max_compute_us']:.0f} | "
              f"{r['missed_deadlines']} | {r['samples_missing']} |")
    for r in rows:
        if r["page"]:
            p = r["page"]
            print(f"\npage ({names[r['mode']]}): {p['frames_per_s_received']:.1f} frames/s "
                  "received, "
                  f"{p['frames_per_s_drawn']:.1f} drawn, {p['rows_received']} rows")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
