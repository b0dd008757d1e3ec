"""What a short run compiles: Numba's compile events of one 0.5 s run, self seconds per kernel.

    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/compile_profile.py pid none realistic

With an empty cache (as above) everything the run's loop needs is compiled here; the output is
the number of kernels and compilations, the total self time and the twelve costliest kernels.
"""

from __future__ import annotations

import sys
import time
from types import SimpleNamespace

import numpy as np

from shaketable.bench.cold import _install_compile_recorder, self_times


def main(controller: str, estimator: str, twin: str) -> None:
    records = _install_compile_recorder()
    from shaketable.sim.config import load_config
    from shaketable.sim.runner import simulate

    t = np.arange(0.0, 0.5, 1e-3)
    x = 1e-3 * np.sin(2 * np.pi * t) ** 2
    ref = SimpleNamespace(x_m=x, v_m_s=np.gradient(x, 1e-3),
                          a_m_s2=np.gradient(np.gradient(x, 1e-3), 1e-3))
    t0 = time.perf_counter()
    simulate(ref, load_config(), controller=controller, estimator=estimator, twin=twin)
    wall = time.perf_counter() - t0
    st = self_times(records)
    total = sum(v["self_s"] for v in st.values())
    print(f"{controller}+{estimator} {twin}: simulate {wall:.1f} s, compile self total "
          f"{total:.1f} s, {len(st)} kernels, {sum(v['compiles'] for v in st.values())} "
          "compilations")
    for name, v in sorted(st.items(), key=lambda kv: -kv[1]["self_s"])[:12]:
        print(f"  {v['self_s']:6.2f} s  {name}")


if __name__ == "__main__":
    main(*(sys.argv[1:4] if len(sys.argv) >= 4 else ("pid", "none", "realistic")))
