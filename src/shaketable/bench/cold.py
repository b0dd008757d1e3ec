"""The 40 s closed loop in a fresh process, and where a cold start's time goes.

:func:`cold_run` starts ``python -c CHILD`` and times it from outside (interpreter start-up,
imports, reference preparation, Numba compilation or cache loading, the run); the child
reports its own phases. :func:`compile_profile` lists, per kernel, the time Numba spent
compiling it (Numba's ``numba:compile`` events; nested, so a caller's figure includes its
callees'), which is what the cold-start figure is made of.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from typing import Any

from shaketable.errors import ShaketableError


class BenchError(ShaketableError):
    """A benchmark child process failed."""


# The child: what `shaketable run --motion kobe --duration 40 --controller fsmc --estimator aukf`
# does, less writing the results folder. Phases are timed inside; the parent times the whole.
CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
PROFILE = "--profile" in sys.argv
if PROFILE:
    from shaketable.bench.cold import _install_compile_recorder
    records = _install_compile_recorder()
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate
t1 = time.perf_counter()
cfg = load_config()
prep = prepare_reference("kobe", cfg, duration_s=40.0)
t2 = time.perf_counter()
# as `shaketable run` does with an empty cache: the twin's kernels compiled alongside
res = simulate(prep.reference, cfg, controller="fsmc", estimator="aukf", compile_alongside=True)
t3 = time.perf_counter()
out = {"import_s": t1 - t0, "reference_s": t2 - t1, "compile_and_run_s": t3 - t2,
       "run_s": res.meta["wall_time_s"], "steps": res.meta["steps"]}
if PROFILE:
    out["compile"] = records
sys.stdout.write(json.dumps(out) + "\n")
"""


def _install_compile_recorder() -> list[dict[str, Any]]:
    """Record every Numba compilation: kernel, seconds (inclusive of callees), depth."""
    from numba.core import event

    records: list[dict[str, Any]] = []
    stack: list[tuple[str, float]] = []

    class _Listener(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            f = ev.data["dispatcher"].py_func
            stack.append((f"{f.__module__}.{f.__qualname__}", time.perf_counter()))

        def on_end(self, ev: event.Event) -> None:
            name, t = stack.pop()
            records.append({"kernel": name, "s": time.perf_counter() - t, "depth": len(stack)})

    event.register("numba:compile", _Listener())
    return records


def _timed(cmd: list[str], env: dict[str, str], timeout_s: float, what: str,
           cwd: str | None = None) -> tuple[subprocess.CompletedProcess, float]:
    """Run ``cmd`` to its end and time it from outside; a timeout or a failure is a
    BenchError naming ``what`` (and the child's last line)."""
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True,
                              timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        raise BenchError(f"{what} exceeded {timeout_s:.0f} s; is the machine overloaded? "
                         "rerun later") from None
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise BenchError(f"{what} failed (exit {proc.returncode}): {last}")
    return proc, wall


def cold_run(cache_dir: str, profile: bool = False, timeout_s: float = 600.0) -> dict[str, Any]:
    """One fresh-process 40 s FSMC + AUKF run with NUMBA_CACHE_DIR = ``cache_dir``.

    Returns the child's phases plus ``wall_s``, the whole process's wall time.
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    cmd = [sys.executable, "-c", CHILD] + (["--profile"] if profile else [])
    proc, wall = _timed(cmd, env, timeout_s, "cold-run child")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["wall_s"] = wall
    return out


def self_times(records: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per kernel: inclusive seconds, self seconds (less nested compiles), compilations."""
    # Events end innermost first; a record's children are the deeper records just before it.
    out: dict[str, dict[str, float]] = {}
    child_sum: dict[int, float] = {}
    for r in records:
        d = r["depth"]
        own = r["s"] - child_sum.pop(d + 1, 0.0)
        child_sum[d] = child_sum.get(d, 0.0) + r["s"]
        e = out.setdefault(r["kernel"], {"inclusive_s": 0.0, "self_s": 0.0, "compiles": 0})
        e["inclusive_s"] += r["s"]
        e["self_s"] += own
        e["compiles"] += 1
    return out


def first_use(args: list[str], timeout_s: float = 900.0) -> float:
    """Wall seconds of ``shaketable ARGS`` as after an install: a fresh process with a fresh
    ``XDG_CACHE_HOME`` (no compiled kernel, no cached record or reference, no font cache) and
    no NUMBA_CACHE_DIR of the caller's, run in an empty folder that receives its outputs."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    with tempfile.TemporaryDirectory(prefix="shaketable-bench-first-") as tmp:
        env["XDG_CACHE_HOME"] = os.path.join(tmp, "cache")
        cmd = [sys.executable, "-m", "shaketable.cli.main", *args]
        return _timed(cmd, env, timeout_s, f"`shaketable {' '.join(args)}`", cwd=tmp)[1]
