"""Where a `shaketable run` spends its time, phase by phase and kernel by kernel.

    python benchmarks/first_run_anatomy.py [--empty] [--] [run options]
    python benchmarks/first_run_anatomy.py --empty                    # the quickstart, first run
    python benchmarks/first_run_anatomy.py -- --controller fsmc --estimator aukf \\
        --duration 40 --no-plot                                       # with the caches as they are

The run is `shaketable run` itself, in a child process timed from outside (interpreter start
to exit); the child times its phases by wrapping the functions the command calls, and records
Numba's compile events (self seconds per kernel: less the nested compiles) and its CPU time,
its own (``cpu_s``: on a quiet machine, the critical path) and its helper processes'
(``helper_cpu_s``: the twin compiled alongside, on the other core). ``--empty`` gives
the child a fresh XDG_CACHE_HOME: an empty Numba cache and no cached record set, a first run
after an install. The results folder goes to a temporary folder. Prints one JSON object.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from shaketable.bench.cold import _install_compile_recorder, self_times
records = _install_compile_recorder()
phases = {}

def timed(module, name, label):
    import importlib
    mod = importlib.import_module(module)
    f = getattr(mod, name, None)
    if f is None:  # an older checkout without this step
        return
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            phases[label] = phases.get(label, 0.0) + time.perf_counter() - t
    setattr(mod, name, wrapper)

timed("shaketable.sim.reference", "prepare_reference", "reference")
timed("shaketable.sim.runner", "compile_split", "compile_alongside")
timed("shaketable.sim.runner", "simulate", "simulate")
timed("shaketable.service.simulated", "run_summary", "metrics")
timed("shaketable.output.files", "write_beside_signals", "write (config, metrics, figure)")
timed("shaketable.figures.plots", "tracking_figure", "figure")
t1 = time.perf_counter()
sys.argv = ["shaketable", "run", *sys.argv[2:], "--out", sys.argv[1]]
from shaketable.cli.main import main
try:
    main()
except SystemExit as e:
    code = e.code
else:
    code = 0
st = self_times(records)
top = sorted(st.items(), key=lambda kv: -kv[1]["self_s"])[:15]
sys.stderr.flush()
import resource
me, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
print(json.dumps({"exit": code, "child_s": time.perf_counter() - t0,
                  "cpu_s": me.ru_utime + me.ru_stime,
                  "helper_cpu_s": kids.ru_utime + kids.ru_stime,
                  "recorder_import_s": t1 - t0, "phases_s": phases,
                  "compile_self_s": sum(v["self_s"] for v in st.values()),
                  "kernels": len(st), "compilations": sum(v["compiles"] for v in st.values()),
                  "top_self_s": {k: round(v["self_s"], 2) for k, v in top}}))
"""


def main() -> None:
    args = sys.argv[1:]
    empty = "--empty" in args
    args = [a for a in args if a != "--empty"]
    if args[:1] == ["--"]:
        args = args[1:]
    with tempfile.TemporaryDirectory(prefix="first-run-") as tmp:
        env = dict(os.environ)
        if empty:
            env["XDG_CACHE_HOME"] = os.path.join(tmp, "xdg")
            env.pop("NUMBA_CACHE_DIR", None)
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", CHILD, os.path.join(tmp, "run"), *args],
                           env=env, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"error: the run failed (exit {p.returncode}): "
                 f"{(p.stderr.strip().splitlines() or ['(no output)'])[-1]}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["wall_s"] = wall
    out["load_avg_1"] = os.getloadavg()[0]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
