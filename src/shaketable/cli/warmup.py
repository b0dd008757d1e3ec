"""``shaketable warmup``: compile every closed-loop kernel now, not in the middle of a test day."""

from __future__ import annotations

import sys
import time

import typer


def warmup(
    quiet: bool = typer.Option(False, "--quiet", help="Print nothing but errors."),
) -> None:
    """Run a one-second job of each estimator family so that later runs start at once."""
    from types import SimpleNamespace

    import numpy as np

    from shaketable._numba_cache import mark_compiled
    from shaketable.estimators.dispatch import FAMILY_DTYPES, FAMILY_EXAMPLE
    from shaketable.experiment.config import load_config
    from shaketable.experiment.runner import simulate

    cfg = load_config()
    t = np.arange(0.0, 1.0, 1e-3)
    x = 1e-3 * np.sin(2 * np.pi * t) ** 2
    ref = SimpleNamespace(x_m=x, v_m_s=np.gradient(x, 1e-3),
                          a_m_s2=np.gradient(np.gradient(x, 1e-3), 1e-3))
    for family in FAMILY_DTYPES:  # each family's plain filter compiles the family's loop
        start = time.perf_counter()
        simulate(ref, cfg, controller="fsmc", estimator=FAMILY_EXAMPLE[family])
        mark_compiled(family)
        if not quiet:
            sys.stderr.write(f"loop with estimator family {family}: ready "
                             f"({time.perf_counter() - start:.1f} s)\n")
