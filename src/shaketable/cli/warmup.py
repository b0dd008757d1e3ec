"""``shaketable warmup``: compile every closed-loop kernel now, not in the middle of a test day.

The loop is compiled once per variant (estimator family, runner.loop_variant; the controller is
a run-time choice inside it), in this one process: the kernels every variant calls (the twin)
are compiled once and loaded after. Not in parallel processes: two processes adding signatures
of one kernel to Numba's cache at once can leave its index naming the other's code (numba issue
4807).
"""

from __future__ import annotations

import sys
import time

import typer


def _compile_variant(family: str) -> tuple[str, float]:
    """A one-second FSMC run with ``family``'s plain filter: compiles its loop."""
    from types import SimpleNamespace

    import numpy as np

    from shaketable._numba_cache import mark_compiled
    from shaketable.estimators.dispatch import FAMILY_EXAMPLE
    from shaketable.sim.config import load_config
    from shaketable.sim.runner import loop_variant, simulate

    start = time.perf_counter()
    t = np.arange(0.0, 1.0, 1e-3)
    x = 1e-3 * np.sin(2 * np.pi * t) ** 2
    ref = SimpleNamespace(x_m=x, v_m_s=np.gradient(x, 1e-3),
                          a_m_s2=np.gradient(np.gradient(x, 1e-3), 1e-3))
    estimator = FAMILY_EXAMPLE[family]
    simulate(ref, load_config(), controller="fsmc", estimator=estimator)
    mark_compiled(loop_variant(estimator, False))
    return family, time.perf_counter() - start


def warmup(
    quiet: bool = typer.Option(False, "--quiet", help="Print nothing but errors."),
) -> None:
    """Compile the loop of every estimator family, so that later runs start at once."""
    from shaketable.estimators.dispatch import FAMILY_DTYPES

    start = time.perf_counter()
    families = list(FAMILY_DTYPES)
    for done, family in enumerate(families, 1):
        _compile_variant(family)
        if quiet:
            continue
        elapsed = time.perf_counter() - start
        bar = "#" * (20 * done // len(families))
        sys.stderr.write(f"\rwarmup [{bar:<20}] {done}/{len(families)} loops, {elapsed:.0f} s")
        sys.stderr.write(f"\rloop with estimator family {family}: ready ({elapsed:.1f} s)"
                         + " " * 20 + "\n")
