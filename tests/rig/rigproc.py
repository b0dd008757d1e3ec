"""Start `shaketable rig virtual` as a subprocess on a free port; run `rig run` against it."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

CLI = [sys.executable, "-m", "shaketable.cli.main"]


@contextmanager
def virtual_rig(*args: str, timeout_s: float = 120.0):
    """Yield the port of a virtual rig started with ``args``; stop it afterwards."""
    p = subprocess.Popen([*CLI, "rig", "virtual", "--port", "0", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:  # poll its first line, never a fixed sleep
            line = p.stdout.readline()
            if not line:
                if p.poll() is not None:
                    raise RuntimeError(f"virtual rig exited: {p.stderr.read()}")
                continue
            m = re.search(r"udp://[\d.]+:(\d+)", line)
            if m:
                port = int(m.group(1))
                break
        assert port is not None, "virtual rig did not say where it listens"
        yield port
    finally:
        p.terminate()
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()


def rig_run(port: int, out: Path, *args: str, timeout_s: float = 300.0
            ) -> tuple[subprocess.CompletedProcess, dict | None]:
    p = subprocess.run([*CLI, "rig", "run", "--rig", f"udp://127.0.0.1:{port}", "--json",
                        "--no-plot", "--out", str(out), *args],
                       capture_output=True, text=True, timeout=timeout_s)
    data = json.loads(p.stdout) if p.stdout.strip().startswith("{") else None
    return p, data


def batch_run(out: Path, *args: str) -> dict:
    p = subprocess.run([*CLI, "run", "--json", "--no-plot", "--out", str(out), *args],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)
