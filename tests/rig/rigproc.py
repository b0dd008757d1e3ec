"""Start `shaketable rig virtual` as a subprocess on a free port; run `rig run` against it.

`rig run` and the batch `run` are called in the test's process (tests/cli_call.py: the
kernels load once, not once per command); the rig is a process of its own, as a real one is.
The real entry point's cases (its errors, SIGTERM, its exit) start `rig run` in a subprocess
themselves (test_rig_cli.py, test_rig_faults.py)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from cli_call import CliResult, cli_in_process
from loaded_host import LOCKSTEP_SAFETY

CLI = [sys.executable, "-m", "shaketable.cli.main"]


@contextmanager
def virtual_rig(*args: str, timeout_s: float = 120.0, log: Path | None = None):
    """Yield the port of a virtual rig started with ``args``; stop it afterwards. ``log``: a
    file for the rig's log (its stderr), read after the rig stopped."""
    err = open(log, "w") if log is not None else subprocess.PIPE  # noqa: SIM115
    p = subprocess.Popen([*CLI, "rig", "virtual", "--port", "0", *args],
                         stdout=subprocess.PIPE, stderr=err, text=True)
    try:
        port = None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:  # poll its first line, never a fixed sleep
            line = p.stdout.readline()
            if not line:
                if p.poll() is not None:
                    why = p.stderr.read() if log is None else Path(log).read_text()
                    raise RuntimeError(f"virtual rig exited: {why}")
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
            p.wait(120)  # a guard: a busy host may take seconds to run its exit
        except subprocess.TimeoutExpired:
            p.kill()
        if log is not None:
            err.close()


def rig_session_stats(log_text: str) -> dict[str, int]:
    """The counters of the rig's first session-end line (rig/virtual.py ``_end_session``)."""
    m = re.search(r"ended \((.*?)\): (\d+) samples sent, (\d+) dropped out, (\d+) commands "
                  r"dropped in, (\d+) late/stale commands", log_text)
    assert m, f"no session-end line in the rig's log: {log_text[-2000:]}"
    return {"why": m.group(1), "sent": int(m.group(2)), "dropped_out": int(m.group(3)),
            "dropped_in": int(m.group(4)), "late_commands": int(m.group(5))}


def lockstep_guard(folder: Path) -> Path:
    """A configuration file in ``folder`` with the lock-step guard (tests/loaded_host.py)."""
    path = folder / "lockstep-guard.toml"
    path.write_text(LOCKSTEP_SAFETY)
    return path


def rig_run(port: int, out: Path, *args: str, own_process: bool = False
            ) -> tuple[CliResult, dict | None]:
    """``rig run`` against the rig at ``port``, in this process (``own_process``: in a fresh
    one, as on a test day); with ``LOCKSTEP_SAFETY`` unless ``args`` give a ``--config``."""
    if "--config" not in args:
        args = (*args, "--config", str(lockstep_guard(out.parent)))
    argv = ("rig", "run", "--rig", f"udp://127.0.0.1:{port}", "--json", "--no-plot",
            "--out", str(out), *args)
    if own_process:
        q = subprocess.run([*CLI, *argv], capture_output=True, text=True, timeout=300)
        p = CliResult(q.returncode, q.stdout, q.stderr)
    else:
        p = cli_in_process(*argv)
    data = json.loads(p.stdout) if p.stdout.strip().startswith("{") else None
    return p, data


def batch_run(out: Path, *args: str) -> dict:
    """``run`` (the batch simulation), in this process."""
    p = cli_in_process("run", "--json", "--no-plot", "--out", str(out), *args)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)
