"""``shaketable warmup``: compile every closed-loop kernel now, not in the middle of a test day.

The loop is compiled once per variant (estimator family x controller; runner.loop_variant), in
this one process: the kernels every variant calls (the twin, the filters) are compiled once and
loaded after. Not in parallel processes: two processes adding signatures of one kernel to
Numba's cache at once can leave its index naming the other's code (numba issue 4807).
"""

from __future__ import annotations

import sys
import time

import typer


def _compile_variant(family: str, controller: str) -> tuple[str, float]:
    """A one-second run of ``controller`` with ``family``'s plain filter: compiles its loop."""
    from types import SimpleNamespace

    import numpy as np

    from shaketable._numba_cache import mark_compiled
    from shaketable.estimators.dispatch import FAMILY_EXAMPLE
    from shaketable.experiment.config import load_config
    from shaketable.experiment.runner import loop_variant, simulate

    start = time.perf_counter()
    t = np.arange(0.0, 1.0, 1e-3)
    x = 1e-3 * np.sin(2 * np.pi * t) ** 2
    ref = SimpleNamespace(x_m=x, v_m_s=np.gradient(x, 1e-3),
                          a_m_s2=np.gradient(np.gradient(x, 1e-3), 1e-3))
    estimator = FAMILY_EXAMPLE[family]
    simulate(ref, load_config(), controller=controller, estimator=estimator)
    mark_compiled(loop_variant(controller, estimator, False))
    return family, time.perf_counter() - start


def warmup(
    quiet: bool = typer.Option(False, "--quiet", help="Print nothing but errors."),
) -> None:
    """Compile the loop of every estimator family with every controller, so that later runs
    start at once."""
    from shaketable.estimators.dispatch import FAMILY_DTYPES
    from shaketable.experiment.runner import CONTROLLERS

    start = time.perf_counter()
    variants = [(f, c) for f in FAMILY_DTYPES for c in CONTROLLERS]
    for done, (family, controller) in enumerate(variants, 1):
        _compile_variant(family, controller)
        if quiet:
            continue
        elapsed = time.perf_counter() - start
        bar = "#" * (20 * done // len(variants))
        sys.stderr.write(f"\rwarmup [{bar:<20}] {done}/{len(variants)} loops, {elapsed:.0f} s")
        if controller == CONTROLLERS[-1]:
            sys.stderr.write(f"\rloop with estimator family {family}: ready "
                             f"({len(CONTROLLERS)} controllers, {elapsed:.1f} s)" + " " * 10
                             + "\n")
