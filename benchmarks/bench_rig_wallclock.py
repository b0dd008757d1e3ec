"""What the wall-clock rig path achieves on this machine: the figures the tests no longer assert.

    python benchmarks/bench_rig_wallclock.py            # one round, a table
    python benchmarks/bench_rig_wallclock.py --runs 5   # five rounds, each figure's range
    python benchmarks/bench_rig_wallclock.py --json     # one JSON object per round

A round: (1) `rig run` against `rig virtual` at 1 kHz losing 5 % of the datagrams, with the
relaxed interlocks of docs/real-time.md (missed_deadlines_in_row 200, rig_timeout_s 0.2, the
rig's watchdog 200 ms); (2) the same without losses under the shipped interlocks; (3) the rig's
own 10 ms drive watchdog against a controller that arms and falls silent (in rig ticks and
in the rig's time stamps); (4) the live camera on a rendered 1.5 s video polled every 1 ms
(frames delivered, the longest `latest()` call). On a quiet machine; the figures move with the
load (`uptime` is printed beside them), which is why no test asserts them (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

CLI = [sys.executable, "-m", "shaketable.cli.main"]
RELAXED = ("[safety]\nmissed_deadlines_in_row = 200\nrig_timeout_s = 0.2\n"
           "timing_budget_s = 0.5\n")
RUN = ["--duration", "2", "--controller", "pid", "--estimator", "none"]


@contextmanager
def virtual_rig(*args: str):
    p = subprocess.Popen([*CLI, "rig", "virtual", "--port", "0", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        m = re.search(r"udp://[\d.]+:(\d+)", p.stdout.readline())
        if not m:
            raise RuntimeError(f"virtual rig did not start: {p.stderr.read()}")
        yield int(m.group(1))
    finally:
        p.terminate()
        p.wait(30)


def rig_run(port: int, out: Path, *args: str) -> dict:
    p = subprocess.run([*CLI, "rig", "run", "--rig", f"udp://127.0.0.1:{port}", "--json",
                        "--no-plot", "--out", str(out), *RUN, *args],
                       capture_output=True, text=True, timeout=600)
    got = json.loads(p.stdout) if p.stdout.strip().startswith("{") else {}
    return {"exit": p.returncode, "error": p.stderr.strip().splitlines()[-1:] if p.returncode
            else [], **got}


def _run_figures(got: dict) -> dict:
    link, timing, pre = got.get("link") or {}, got.get("timing") or {}, got.get("pretest") or {}
    spanned = link.get("samples_received", 0) + link.get("samples_missing", 0)
    return {
        "exit": got["exit"], "stop": got.get("safety_stop") or (got["error"] or [None])[0],
        "pretest_samples_used": pre.get("samples"), "pretest_cycles": pre.get("cycles"),
        "pretest_samples_arrived": pre.get("samples_arrived"),
        "pretest_samples_sent": pre.get("samples_sent"),
        "p99_lateness_us": timing.get("p99_lateness_us"),
        "max_lateness_us": timing.get("max_lateness_us"),
        "missed_deadlines": timing.get("missed_deadlines"),
        "gaps_pct": 100 * link.get("samples_missing", 0) / spanned if spanned else None,
        "stale_pct": 100 * link.get("samples_stale", 0) / spanned if spanned else None,
    }


def lost_datagrams(tmp: Path) -> dict:
    cfg = tmp / "relaxed.toml"
    cfg.write_text(RELAXED)
    with virtual_rig("--twin", "ideal", "--drop-pct", "5", "--watchdog-ms", "200") as port:
        return _run_figures(rig_run(port, tmp / "lost", "--config", str(cfg)))


def shipped_interlocks(tmp: Path) -> dict:
    with virtual_rig("--twin", "ideal") as port:
        return _run_figures(rig_run(port, tmp / "shipped"))


def rig_watchdog() -> dict:
    from shaketable.rig import protocol as p
    from shaketable.sim.datagram import ST_WATCHDOG

    with virtual_rig("--twin", "ideal", "--watchdog-ms", "10", "--no-realtime") as port:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(30.0)
        s.connect(("127.0.0.1", port))
        s.send(p.pack_hello(p.Hello(77, 3000)))
        s.recv(2048)
        s.recv(2048)
        sent_ns = time.monotonic_ns()
        s.send(p.pack_arm(77, 1))
        first = None
        for _ in range(3000):
            smp = p.unpack_sample(s.recv(2048))
            if smp.run_step == p.NONE_U32:
                continue
            first = first or smp
            if smp.status & ST_WATCHDOG:
                s.send(p.pack_bye(77))
                return {"trip_step": smp.run_step,
                        "trip_after_arm_ms": (smp.t_ns - sent_ns) / 1e6,
                        "trip_after_sample0_ms": (smp.t_ns - first.t_ns) / 1e6}
    return {"trip_step": None}


def live_camera(tmp: Path) -> dict:
    from shaketable.rig.live_camera import LiveCamera
    from shaketable.vision.render import ImagerParams
    from shaketable.vision.video import render_video

    t = np.arange(0, 1.5, 1e-3)
    cam = ImagerParams()
    rv = render_video(tmp / "v.avi", t, 0.02 * np.sin(2 * np.pi * t), cam,
                      np.random.default_rng(1))
    delivered, longest = 0, 0.0
    with LiveCamera(str(rv.path), (40.0, 30.0), exposure_s=cam.exposure_s) as lc:
        while lc.running:
            c0 = time.perf_counter()
            _, _, i = lc.latest_frame()
            longest = max(longest, time.perf_counter() - c0)
            delivered += i >= 0
            time.sleep(1e-3)
    return {"frames": int(rv.t_s.size), "delivered_pct": 100 * delivered / rv.t_s.size,
            "longest_latest_ms": longest * 1e3}


def one_round() -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-rig-") as d:
        tmp = Path(d)
        return {"load_1min": os.getloadavg()[0], "lost_datagrams": lost_datagrams(tmp),
                "shipped_interlocks": shipped_interlocks(tmp), "rig_watchdog": rig_watchdog(),
                "live_camera": live_camera(tmp)}


def _span(values: list) -> str:
    nums = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
            and math.isfinite(v)]
    if len(nums) != len(values):
        return ", ".join(str(v) for v in values)
    lo, hi = min(nums), max(nums)
    return f"{lo:.4g}" if lo == hi else f"{lo:.4g} .. {hi:.4g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=1, help="rounds (default 1)")
    ap.add_argument("--json", action="store_true", help="one JSON object per round")
    a = ap.parse_args()
    if a.runs < 1:
        ap.error(f"--runs {a.runs}: expected 1 or more")
    rounds = []
    for _ in range(a.runs):
        rounds.append(one_round())
        if a.json:
            print(json.dumps(rounds[-1]), flush=True)
    if a.json:
        return
    print(f"{a.runs} round(s), 1-minute load {_span([r['load_1min'] for r in rounds])}")
    for part in ("lost_datagrams", "shipped_interlocks", "rig_watchdog", "live_camera"):
        print(part)
        for key in rounds[0][part]:
            print(f"  {key:<26} {_span([r[part].get(key) for r in rounds])}")


if __name__ == "__main__":
    main()
