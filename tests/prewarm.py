"""Compile the kernels the suite runs, once, before pytest-xdist's workers start.

Numba's on-disk cache is not safe when two processes write the first entries of one kernel at
once (numba issue 4807): each reads the index, adds its own signature under the same data
file's name, and the last writer wins the index while the other's data may win the file. The
kernels with more than one signature are those compiled once per loop variant (the loop, the
controller step, the filters' linear algebra); compiled here first (by ``shaketable warmup``'s
code, which compiles the variants in parallel processes, each into a private copy of the
cache merged in after), the workers and the command lines they start only ever load them.
``python tests/prewarm.py`` runs it by hand.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def _twins_and_tap() -> None:
    """The virtual rig's twins (both, with and without the structure) and the dashboard's
    tap: kernels no loop variant compiles."""
    from shaketable.dashboard.tap import TapWriter
    from shaketable.experiment.config import load_config
    from shaketable.rig.twin_session import TwinOptions, TwinSession

    cfg = load_config()
    for twin in ("ideal", "realistic"):
        for structure in (False, True):
            session = TwinSession(cfg, TwinOptions(twin, structure), 10)
            session.idle_sample()
            session.start_run()
            session.step(session.off)
    with tempfile.TemporaryDirectory() as tmp:
        TapWriter(Path(tmp) / "tap", 16).warm()


def prewarm(progress=lambda text: None) -> float:
    """Compile (or load) every loop variant with the rig path's kernels, the virtual rig's
    twins and the tap; ``progress`` gets a line after each loop. Returns the seconds taken."""
    from shaketable.cli.warmup import variants, warm

    start = time.perf_counter()
    todo = variants()
    count = [0]

    def done(family: str, faulted: bool) -> None:
        count[0] += 1
        progress(f"  {count[0]}/{len(todo)} loops ready ({family}"
                 f"{' with faults' if faulted else ''}, {time.perf_counter() - start:.0f} s)")

    warm(todo, jobs=2, done=done, meanwhile=_twins_and_tap)
    return time.perf_counter() - start


if __name__ == "__main__":
    seconds = prewarm(lambda text: sys.stderr.write(text + "\n"))
    sys.stderr.write(f"kernels ready ({seconds:.1f} s)\n")
