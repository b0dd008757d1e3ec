"""Every speed figure of docs/benchmarks.md, as ``shaketable bench`` measures them.

    python benchmarks/bench_all.py                 # rich table (targets, peers, ratios)
    python benchmarks/bench_all.py --json          # the same JSON object as `shaketable bench`
    python benchmarks/bench_all.py --quick         # few repetitions (smoke test)
    python benchmarks/bench_all.py --compile       # + every kernel's empty-cache compile time

Peers (FilterPy, scikit-fuzzy) need the bench extra: pip install -e '.[bench]'.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

try:
    import shaketable  # noqa: F401
except ImportError:  # source checkout without install
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from shaketable.bench import run_bench
from shaketable.bench.cold import cold_run, self_times
from shaketable.cli.bench import render


def compile_listing() -> None:
    """One more empty-cache cold run, every compiled kernel with its self and inclusive time."""
    with tempfile.TemporaryDirectory(prefix="shaketable-bench-numba-") as d:
        res = cold_run(d, profile=True)
    per = self_times(res["compile"])
    print(f"\nempty-cache cold run: {res['wall_s']:.1f} s wall (import {res['import_s']:.2f} s, "
          f"reference {res['reference_s']:.2f} s, compile + run {res['compile_and_run_s']:.1f} "
          "s)")
    print(f"{'kernel':<58}{'self s':>8}{'incl. s':>9}{'n':>4}")
    for k, v in sorted(per.items(), key=lambda kv: -kv[1]["self_s"]):
        if v["self_s"] >= 0.02:
            print(f"{k:<58}{v['self_s']:>8.2f}{v['inclusive_s']:>9.2f}{int(v['compiles']):>4}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quick", action="store_true", help="few repetitions")
    ap.add_argument("--compile", action="store_true", help="list per-kernel compile times")
    args = ap.parse_args()
    log = None if args.json else (lambda m: print(f"bench: {m}", file=sys.stderr, flush=True))
    res = run_bench(quick=args.quick, log=log)
    if args.json:
        print(json.dumps(res))
    else:
        render(res)
    if args.compile:
        compile_listing()


if __name__ == "__main__":
    main()
