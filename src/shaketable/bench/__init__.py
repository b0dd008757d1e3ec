"""``shaketable bench``: speed of every hot path, side by side with the libraries people would
use instead (FilterPy, scikit-fuzzy), and the cold and warm wall time of a 40 s closed loop.

:func:`run_bench` does, in order (docs/benchmarks.md explains why each step is where it is):

1. a 40 s FSMC + AUKF run in a fresh process with an empty Numba cache (a new temporary
   NUMBA_CACHE_DIR): import, reference, compilation of the whole loop, the run;
2. the same with that cache now warm (a user's second ``shaketable run``);
3. everything else in a third process that uses the same cache, so that none of the in-process
   figures pays a recompile of the loop: per-step medians of the plant, each estimator, each
   controller, the fuzzy inference, the paper's five configurations, the peers, and the warm
   40 s run (a run after a first one in the same process).

Per-step figures are medians over many batches timed from Python around compiled loops, after
a warm-up, in microseconds. The machines are shared: expect a few percent of noise.
"""

from __future__ import annotations

import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from importlib import metadata
from typing import Any

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)
from shaketable.bench.cold import BenchError, cold_run, first_use, self_times

__all__ = ["RATIOS", "TARGETS", "BenchError", "machine_info", "run_bench"]

#: The speed targets: key -> (limit, unit). Step figures in us, runs in s.
TARGETS: dict[str, tuple[float, str]] = {
    "ukf": (10.0, "us"),
    "aukf": (10.0, "us"),
    "fuzzy": (2.0, "us"),
    "fsmc+aukf": (15.0, "us"),
    "run_40s_warm_s": (1.0, "s"),
    # after the loop is compiled (`shaketable warmup`), a 40 s run in a fresh process
    "run_40s_cold_s": (2.0, "s"),
    "run_40s_cold_nocache_s": (10.0, "s"),
    # as after an install: the README's `shaketable run`, and `shaketable warmup`
    "quickstart_first_s": (10.0, "s"),
    "warmup_first_s": (30.0, "s"),
}

#: ratio name -> (peer key in peers_us, our key in step_us).
RATIOS: dict[str, tuple[str, str]] = {
    "filterpy_ukf/ukf": ("filterpy_ukf", "ukf"),
    "filterpy_ukf/aukf": ("filterpy_ukf", "aukf"),
    "filterpy_ekf/ekf": ("filterpy_ekf", "ekf"),
    "filterpy_ekf/aekf": ("filterpy_ekf", "aekf"),
    "skfuzzy/fuzzy": ("skfuzzy", "fuzzy"),
    "skfuzzy/fsmc": ("skfuzzy", "fsmc"),
    "filterpy_ukf+skfuzzy/fsmc+aukf": ("filterpy_ukf+skfuzzy", "fsmc+aukf"),
}


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    """CPU, cores, load (the machines are shared), Python and the relevant library versions."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "load_avg_1_5_15": load,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "numba": _version("numba"),
        "llvmlite": _version("llvmlite"),
        "scipy": _version("scipy"),
        "filterpy": _version("filterpy"),
        "skfuzzy": _version("scikit-fuzzy"),
        "shaketable": _version("shaketable"),
    }


def _measure_child(cache_dir: str, quick: bool, verbose: bool) -> dict[str, Any]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    cmd = [sys.executable, "-m", "shaketable.bench.measure"]
    cmd += ["--quick"] if quick else []
    cmd += ["--verbose"] if verbose else []
    # stderr passes through when verbose (progress lines); otherwise it is kept for errors.
    proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE,
                          stderr=None if verbose else subprocess.PIPE, text=True, check=False)
    if proc.returncode != 0:
        err = (proc.stderr or "").strip().splitlines() or ["(see the output above)"]
        raise BenchError(f"measurement child failed (exit {proc.returncode}): {err[-1]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _targets(res: dict[str, Any]) -> dict[str, dict[str, Any]]:
    out = {}
    for key, (limit, unit) in TARGETS.items():
        value = res["step_us"].get(key) if unit == "us" else res.get(key)
        out[key] = {"target": limit, "unit": unit, "value": value,
                    "met": None if value is None else bool(value <= limit)}
    return out


def run_bench(quick: bool = False, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Measure everything; returns the ``shaketable bench --json`` object."""
    say = log or (lambda s: None)
    # A quick run is a smoke test: it uses the package's own Numba cache (compiling into it
    # what is missing, for later runs to use) and leaves the empty-cache start unmeasured, the
    # one figure that costs a whole compile of the loop.
    own_cache = not quick or "NUMBA_CACHE_DIR" not in os.environ
    cache = (tempfile.mkdtemp(prefix="shaketable-bench-numba-") if own_cache
             else os.environ["NUMBA_CACHE_DIR"])
    nocache: dict[str, Any] | None = None
    try:
        if own_cache:
            say("cold 40 s run, empty Numba cache (compiles the whole loop; ~60 s)")
            nocache = cold_run(cache, profile=True)
        say("cold 40 s run, warm Numba cache")
        warm_cache = cold_run(cache)
        say("per-step medians, peers and warm run (in a child using the same cache)")
        res = _measure_child(cache, quick, verbose=log is not None)
        first: dict[str, float | None] = {"quickstart_first_s": None, "warmup_first_s": None}
        if not quick:
            say("the quickstart's `shaketable run` as after an install (empty caches)")
            first["quickstart_first_s"] = first_use(["run"])
            say("`shaketable warmup` as after an install (empty caches)")
            first["warmup_first_s"] = first_use(["warmup"])
    finally:
        if own_cache:
            shutil.rmtree(cache, ignore_errors=True)

    compile_records = nocache.pop("compile", []) if nocache is not None else []
    per_kernel = self_times(compile_records)
    top = sorted(per_kernel.items(), key=lambda kv: -kv[1]["self_s"])[:15]
    out: dict[str, Any] = {
        "step_us": res["step_us"],
        "peers_us": res["peers_us"],
        "ratios": {},
        "run_40s_cold_s": warm_cache["wall_s"],
        "run_40s_cold_nocache_s": nocache["wall_s"] if nocache is not None else None,
        "run_40s_warm_s": res["run_40s_warm_s"],
        **first,
        "run_steps": res["run_steps"],
        "cold_phases_s": {"nocache": nocache, "cache": warm_cache},
        "compile_s": {
            "total": sum(r["s"] for r in compile_records if r["depth"] == 0),
            "kernels_compiled": len(compile_records),
            "top_self": {k: round(v["self_s"], 3) for k, v in top},
            "compiles": {k: int(v["compiles"]) for k, v in top},
        },
        "quick": quick,
        "notes": list(res.get("notes", [])) + (
            [] if nocache is not None else
            ["quick: the empty-cache start was not measured (run without --quick)"]) + (
            [] if not quick else
            ["quick: the first quickstart and warmup were not measured (run without --quick)"]),
        "machine": machine_info(),
    }
    if res.get("run_safety_stop"):
        out["notes"].append(f"the 40 s run stopped early: {res['run_safety_stop']}")
    for name, (peer, ours) in RATIOS.items():
        p, o = out["peers_us"].get(peer), out["step_us"].get(ours)
        out["ratios"][name] = (p / o if p is not None and o and math.isfinite(p / o)
                               else None)
    out["targets"] = _targets(out)
    return out
