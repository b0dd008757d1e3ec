"""Flat float64 arrays with constant indices against Numba records, for the kernels' layouts.

A generated kernel reads an 80-entry parameter set (one 3-vector among them) and updates a
16-entry state once per step, (a) from flat arrays indexed by module-level integer constants
(what ``shaketable.slots.Layout`` gives the kernels), (b) from Numba records (``p.f0``, a
structured scalar). Each variant runs in a fresh process (``python THIS index`` or ``record``):
compile time of the first call, then the best of five 1,000,000-step batches. Both variants
compute the same sum (printed), so neither is a no-op.

    python benchmarks/layout_records_vs_index.py          # five rounds, interleaved
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

NF, NS = 80, 16


def _source(mode: str) -> str:
    lines = []
    for i in range(NS):
        terms = " + ".join(f"{{p}}{j}{{q}}" for j in range(i * 5 % 77, i * 5 % 77 + 5) if j < 77)
        lines.append(f"    {{s}}{i}{{t}} = 0.999 * {{s}}{i}{{t}} + 1e-6 * ({terms}) * u")
    lines += ["    acc = 0.0", "    for i in range(3):", "        acc += {vec}[i]",
              "    return acc + {s}0{t}"]
    body = "\n".join(lines)
    if mode == "index":
        return "def step(p, s, u):\n" + body.format(p="p[I", q="]", s="s[J", t="]",
                                                      vec="p[77:80]")
    return "def step(p, s, u):\n" + body.format(p="p.f", q="", s="s.s", t="", vec="p.v")


def one(mode: str) -> str:
    from numba import njit

    ns: dict = {f"I{i}": i for i in range(NF)} | {f"J{i}": i for i in range(NS)}
    exec(_source(mode), ns)
    step = njit(ns["step"])

    @njit
    def run(p, s, n):
        tot = 0.0
        for k in range(n):
            tot += step(p, s, 1.0 + k * 1e-9)
        return tot

    flat = np.linspace(1.0, 2.0, NF)
    if mode == "index":
        args = (flat, np.zeros(NS))
    else:
        pa = np.zeros(1, np.dtype([(f"f{i}", "f8") for i in range(77)] + [("v", "f8", (3,))]))
        for i in range(77):
            pa[0][f"f{i}"] = flat[i]
        pa[0]["v"][:] = flat[77:]
        sa = np.zeros(1, np.dtype([(f"s{i}", "f8") for i in range(NS)]))
        args = (pa[0], sa[0])
    t1 = time.perf_counter()
    run(*args, 1)
    compile_s = time.perf_counter() - t1
    n = 1_000_000
    best = min(_timed(run, args, n) for _ in range(5))
    r = run(*args, n)
    return f"{mode}: compile {compile_s:.2f} s, run {best / n * 1e9:.1f} ns/step, sum {r:.9g}"


def _timed(run, args, n: int) -> float:
    t0 = time.perf_counter()
    run(*args, n)
    return time.perf_counter() - t0


if __name__ == "__main__":
    if len(sys.argv) > 1:
        print(one(sys.argv[1]))
    else:
        for _ in range(5):
            for mode in ("index", "record"):
                out = subprocess.run([sys.executable, __file__, mode], capture_output=True,
                                     text=True, check=True)
                print(out.stdout.strip(), flush=True)
