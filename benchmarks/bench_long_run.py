"""Peak memory and write time of a long ``shaketable run`` (docs/benchmarks.md, "Long runs").

    python benchmarks/bench_long_run.py --minutes 30 [--src PATH/src] [--keep DIR]

Plays the Imperial Valley Delta record (100 s) slowed down to last ``--minutes`` (PID, no
estimator, the default plot) in a child process, with ``--src`` first on its path (another
checkout, to compare before and after), and prints one JSON object: the steps, the loop's wall
time, the time from the loop's end to the command's end (the write: metrics, plot, signals.h5
for an in-memory run, the move into place), the whole command's wall and CPU time, the peak
resident memory, and the size of signals.h5. The machines are shared: CPU times are steadier
than wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

RECORD = "imperial-valley-h-dlt262"
RECORD_S = 99.92  # its duration (9,992 points at 0.01 s)

CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
import shaketable.sim.runner as runner
marks = {}
simulate = runner.simulate
def timed(*a, **k):
    marks["loop_start"], marks["loop_start_cpu"] = time.perf_counter(), time.process_time()
    try:
        return simulate(*a, **k)
    finally:
        marks["loop_end"], marks["loop_end_cpu"] = time.perf_counter(), time.process_time()
runner.simulate = timed
from shaketable.cli.main import main
code = 0
try:
    main(sys.argv[2:])
except SystemExit as exc:
    code = exc.code or 0
t1 = time.perf_counter()
ru = resource.getrusage(resource.RUSAGE_SELF)
json.dump({"exit": code, "loop_s": marks["loop_end"] - marks["loop_start"],
           "after_loop_s": t1 - marks["loop_end"], "command_s": t1 - t0,
           "loop_cpu_s": marks["loop_end_cpu"] - marks["loop_start_cpu"],
           "after_loop_cpu_s": time.process_time() - marks["loop_end_cpu"],
           "cpu_s": ru.ru_utime + ru.ru_stime, "max_rss_mb": ru.ru_maxrss / 1024},
          open(sys.argv[1], "w"))
"""


def measure(minutes: float, src: Path | None, out: Path) -> dict:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")]).rstrip(":")
    report = out.parent / (out.name + ".json")
    args = ["run", "--motion", RECORD, "--time-scale", f"{RECORD_S / (60 * minutes):.6g}",
            "--out", str(out)]
    p = subprocess.run([sys.executable, "-c", CHILD, str(report), *args], env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        raise SystemExit(f"error: the run failed ({p.returncode}): {p.stderr.strip()[-500:]}")
    data = json.loads(report.read_text())
    metrics = json.loads((out / "metrics.json").read_text())
    data.update(steps=metrics["steps"], signals_h5_mb=(out / "signals.h5").stat().st_size / 1e6,
                src=str(src) if src else "installed", minutes=minutes,
                said=[line for line in p.stderr.splitlines() if line.startswith("signals.h5")])
    return data


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--src", type=Path, default=None, help="a checkout's src folder to run")
    ap.add_argument("--keep", type=Path, default=None, help="keep the results folder here")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = a.keep or Path(tmp) / "run"
        sys.stdout.write(json.dumps(measure(a.minutes, a.src, out)) + "\n")


if __name__ == "__main__":
    main()
