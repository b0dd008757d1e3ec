"""A virtual rig on a free port for the tests, and `rig run` against it.

A lock-step rig (``--lockstep``) is served by a thread of the test's process (``rig_thread``),
built by the command's own builder from the same words (cli/rig.py ``build_virtual_rig``, the
words parsed by the command's parser): it waits in ``recvfrom`` (the GIL released) and steps
only when a command comes, while the controller waits for the sample, so the two never need
the CPU at once, and the process's start (the interpreter, NumPy, Numba, the kernels) is paid
once. A wall-clock rig is a process of its own, as a real one is: its clock sleeps then spins,
and in the loop's interpreter it would take the GIL from the loop it paces. The entry point's
own cases keep their processes: test_rig_faults.py's SIGTERM test runs `rig virtual
--lockstep` and `rig run` as two processes end to end, as on a test day (the rig's first line
on stdout, its log on stderr as a process prints it, its clean exit on SIGTERM), and
test_rig_cli.py feeds both commands bad input.

`rig run` and the batch `run` are called in the test's process (tests/cli_call.py: the
kernels load once, not once per command)."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from cli_call import CliResult, cli_in_process
from loaded_host import LOCKSTEP_SAFETY

CLI = [sys.executable, "-m", "shaketable.cli.main"]
STOP_GUARD_S = 120.0  # a guard: a lock-step rig sees its stop within its 0.2 s receive timeout


class RigThread:
    """A lock-step virtual rig served by a thread of this process (``rig_thread``): ``port``
    where it listens; ``check()`` raises what its thread died of."""

    def __init__(self, rig) -> None:
        self.rig = rig
        self.port: int = rig.address[1]
        self.died: BaseException | None = None
        self.thread = threading.Thread(target=self._serve, name=f"virtual rig :{self.port}",
                                       daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        try:
            self.rig.serve()
        except BaseException as exc:  # the test's to raise (check, stop)
            self.died = exc

    def check(self) -> None:
        """Raise the exception the rig's thread died of, if it did."""
        if self.died is not None:
            raise RuntimeError(f"the virtual rig's thread died: {self.died!r}") from self.died

    def stop(self) -> None:
        """Stop the rig and join its thread; raise what it died of, or that it did not stop."""
        self.rig.stop()
        self.thread.join(STOP_GUARD_S)
        self.check()
        if self.thread.is_alive():
            raise RuntimeError(f"the virtual rig's thread did not stop in {STOP_GUARD_S:g} s")


@contextmanager
def rig_thread(*args: str, log: Path | None = None) -> Iterator[RigThread]:
    """A lock-step rig built from the words of ``shaketable rig virtual --port 0 ARGS``,
    served by a thread of this process; stopped and joined afterwards, and what its thread
    died of raised in the test (after the test's own error, if it had one: a dead rig is
    the likely cause). ``log``: a file for its log, written line by line as a process's
    stderr is; else the log is kept in memory."""
    import typer

    from shaketable.cli.rig import app, build_virtual_rig

    if "--lockstep" not in args:
        raise ValueError("a wall-clock rig is a process of its own: virtual_rig() starts one")
    words = ["--port", "0", *args]
    ctx = typer.main.get_command(app).commands["virtual"].make_context("virtual", words)
    log_file = open(log, "w", buffering=1) if log is not None else io.StringIO()  # noqa: SIM115
    try:
        rig = RigThread(build_virtual_rig(**ctx.params, log=log_file))
        try:
            yield rig
        finally:
            rig.stop()
    finally:
        log_file.close()


@contextmanager
def virtual_rig(*args: str, timeout_s: float = 120.0, log: Path | None = None
                ) -> Iterator[int]:
    """Yield the port of a virtual rig started with ``args``; stop it afterwards. With
    ``--lockstep`` a thread of this process (``rig_thread``), else a process. ``log``: a file
    for the rig's log (its stderr), read after the rig stopped."""
    if "--lockstep" in args:
        with rig_thread(*args, log=log) as rig:
            yield rig.port
        return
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
