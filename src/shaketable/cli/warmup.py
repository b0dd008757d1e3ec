"""``shaketable warmup``: compile every closed-loop kernel now, not in the middle of a test day.

The loop is compiled once per variant (estimator family x controller; runner.loop_variant). The
variants compile in parallel worker processes, one per core; they share the on-disk cache, so
the kernels every variant calls (the twin, the filters) are compiled once and loaded after.
"""

from __future__ import annotations

import os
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
    jobs: int = typer.Option(0, "--jobs", min=0,
                             help="Worker processes (0: one per core)."),
) -> None:
    """Compile the loop of every estimator family with every controller, in parallel, so
    that later runs start at once."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from shaketable._numba_cache import configure
    from shaketable.estimators.dispatch import FAMILY_DTYPES
    from shaketable.experiment.runner import CONTROLLERS

    configure()  # the workers inherit the cache folder
    variants = [(f, c) for f in FAMILY_DTYPES for c in CONTROLLERS]
    workers = jobs or os.cpu_count() or 1
    start = time.perf_counter()
    left = {f: len(CONTROLLERS) for f in FAMILY_DTYPES}
    done = 0
    with ProcessPoolExecutor(max_workers=workers,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_compile_variant, f, c) for f, c in variants]
        for fut in as_completed(futures):
            family, _ = fut.result()
            done += 1
            left[family] -= 1
            if quiet:
                continue
            elapsed = time.perf_counter() - start
            bar = "#" * (20 * done // len(variants))
            sys.stderr.write(f"\rwarmup [{bar:<20}] {done}/{len(variants)} loops, "
                             f"{elapsed:.0f} s")
            if left[family] == 0:
                sys.stderr.write(f"\rloop with estimator family {family}: ready "
                                 f"({len(CONTROLLERS)} controllers, {elapsed:.1f} s)"
                                 + " " * 10 + "\n")
    if not quiet:
        sys.stderr.write(f"{len(variants)} loops compiled in {time.perf_counter() - start:.1f} s "
                         f"({workers} processes)\n")
