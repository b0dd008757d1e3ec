"""The warm 40 s FSMC + AUKF run of this checkout against an earlier commit's, on this machine now.

    python benchmarks/warm_ratio.py [--ref 5e496b2] [--rounds 3] [--runs 5]

A speed bound written as "within 1.5 x of today's figure" means the figure of that day's code on
the machine of the day. This machine's speed varies by 30 % over a day, so the reference code is
checked out (``git worktree``, into a temporary folder), and both are timed in the same minutes,
alternating, each in its own process with its own Numba cache (the first run of each process
compiles or loads the loop and is not timed). Prints the best and the median of each round.
The default reference is the commit the realistic-twin issue measured its 0.32 s on.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import inspect, sys, time
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate
cfg = load_config()
ref = prepare_reference("kobe", cfg, duration_s=40.0).reference
kw = dict(controller="fsmc", estimator="aukf")
twin = sys.argv[1]
if "twin" in inspect.signature(simulate).parameters:
    kw["twin"] = twin
simulate(ref, cfg, **kw)
walls = []
for _ in range(int(sys.argv[2])):
    t0 = time.perf_counter()
    simulate(ref, cfg, **kw)
    walls.append(time.perf_counter() - t0)
walls.sort()
print(f"{walls[0]:.3f} {walls[len(walls) // 2]:.3f}")
"""


def _time(src: Path, cache: Path, twin: str, runs: int) -> tuple[float, float]:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache))
    out = subprocess.run([sys.executable, "-c", CHILD, twin, str(runs)], env=env, check=True,
                         capture_output=True, text=True, cwd=src.parent).stdout.split()
    return float(out[0]), float(out[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default="5e496b2", help="the reference commit")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=5, help="timed warm runs per process")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="warm-ratio-") as tmp:
        old = Path(tmp) / "ref"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(old),
                        args.ref], check=True)
        try:
            for r in range(args.rounds):
                o = _time(old / "src", Path(tmp) / "cache-ref", "ideal", args.runs)
                n = _time(ROOT / "src", Path(tmp) / "cache-now", "realistic", args.runs)
                i = _time(ROOT / "src", Path(tmp) / "cache-now", "ideal", args.runs)
                print(f"round {r + 1}: {args.ref} best {o[0]:.3f} s (median {o[1]:.3f}); "
                      f"now, realistic {n[0]:.3f} s ({n[0] / o[0]:.2f} x), "
                      f"ideal {i[0]:.3f} s ({i[0] / o[0]:.2f} x)", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)],
                           check=False)


if __name__ == "__main__":
    main()
