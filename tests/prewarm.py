"""Compile the kernels the suite runs, once, before pytest-xdist's workers start.

Numba's on-disk cache is not safe when two processes write the first entries of one kernel at
once (numba issue 4807): each reads the index, adds its own signature under the same data
file's name, and the last writer wins the index while the other's data may win the file. The
kernels with more than one signature are those compiled once per estimator family (the loop,
the controller step of the rig path); compiled here first, the workers and the command lines
they start only ever load them. ``python tests/prewarm.py`` runs it by hand.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def prewarm() -> float:
    """Compile (or load) every family's batch loop, the rig path's kernels and the virtual
    rig's twins; return the seconds it took."""
    start = time.perf_counter()
    from shaketable.cli.warmup import warmup
    from shaketable.estimators.dispatch import FAMILY_EXAMPLE
    from shaketable.rig.rtloop import warm_kernels
    from shaketable.rig.tap import TapWriter
    from shaketable.sim.config import load_config
    from shaketable.sim.twin_session import TwinOptions, TwinSession

    warmup(quiet=True)
    cfg = load_config()
    for estimator in FAMILY_EXAMPLE.values():
        warm_kernels(cfg, "fsmc", estimator, "model")
    for twin in ("ideal", "realistic"):
        for structure in (False, True):
            session = TwinSession(cfg, TwinOptions(twin, structure), 10)
            session.idle_sample()
            session.start_run()
            session.step(session.off)
    with tempfile.TemporaryDirectory() as tmp:
        TapWriter(Path(tmp) / "tap", 16).warm()
    return time.perf_counter() - start


if __name__ == "__main__":
    sys.stderr.write(f"kernels ready ({prewarm():.1f} s)\n")
