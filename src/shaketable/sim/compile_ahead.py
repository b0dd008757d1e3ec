"""A loop's first compile on two cores: the twin's kernels in a second process meanwhile.

Numba compiles in one thread, and a loop's kernels are half the twin (the rig step, its
truth: drive, plant, sensors: :data:`TWIN_SIDE`) and half the controller side (controller
step, controllers, estimator). While this process compiles the controller side a child process
compiles the twin's, into a private copy of the cache beside it (hard links: Numba replaces the
files it writes, never writes into them). When both are done the copy is merged into the cache
(``_numba_merge.merge_cache``: two processes adding signatures to one kernel's index at once
can lose one's, numba issue 4807; a kernel both halves call is compiled twice and kept once)
and the loop, compiled here, loads the twin's kernels from it. The compiled code is the same as
a single-process compile's: the same kernels for the same signatures.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

# (module, kernel, argument names of the loop's call) of the kernels the child compiles: the
# loop's calls of the twin (sim/loop.py's advance).
TWIN_SIDE = (("shaketable.sim.twin", "rig_step", ("k", "cmd", "tw", "smp")),
             ("shaketable.sim.twin", "twin_truth", ("tw", "truth")))
# A stamp beside the loops' (``_numba_cache.loop_is_compiled``): the twin's kernels are in the
# cache, so no child is needed.
TWIN_STAMP = "twin-side"

_CHILD = "from shaketable.sim.compile_ahead import _child; _child()"


def _child() -> None:
    """Compile each (module, kernel, signature) of the pickled list on stdin."""
    for module, name, sig in pickle.loads(sys.stdin.buffer.read()):
        getattr(importlib.import_module(module), name).compile(sig)


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:  # a file system without hard links
        shutil.copy2(src, dst)


def twin_compiled(root: Path) -> bool:
    """Whether the twin's kernels are in the cache ``root``: after a compile here, or after any
    loop's (every loop holds the same twin)."""
    from shaketable._numba_cache import stamp_name

    return any(root.glob(stamp_name("*")))


def loop_signatures(args: dict[str, Any]) -> list[tuple[str, str, tuple]]:
    """:data:`TWIN_SIDE` with the Numba types of the loop's arguments ``args`` (by name)."""
    from numba import typeof

    return [(module, name, tuple(typeof(args[a]) for a in names))
            for module, name, names in TWIN_SIDE]


def compile_in_parallel(twin_side: Sequence[tuple[str, str, tuple]],
                        here: Callable[[], None]) -> bool:
    """Compile ``twin_side`` (:func:`loop_signatures`) in a child process while ``here`` runs
    in this one, then merge the child's cache in. Returns False, doing nothing, where that
    cannot help: one core, or Numba's default cache placement (nothing to merge into).

    An interrupt (or any error) here ends the child and leaves the cache as it was.
    """
    from shaketable._numba_cache import mark_compiled
    from shaketable._numba_merge import cache_dir, merge_cache

    root = cache_dir()
    if root is None or (os.cpu_count() or 1) < 2 or twin_compiled(root):
        return False
    # beside the cache: hard links need the same file system
    with tempfile.TemporaryDirectory(prefix="compile-", dir=root.parent) as tmp:
        private = Path(tmp) / "cache"
        shutil.copytree(root, private, copy_function=_link_or_copy)
        err_path = Path(tmp) / "stderr"
        with open(err_path, "wb") as err:
            child = subprocess.Popen([sys.executable, "-c", _CHILD],
                                     env={**os.environ, "NUMBA_CACHE_DIR": str(private)},
                                     stdin=subprocess.PIPE, stderr=err)
        try:
            assert child.stdin is not None
            with contextlib.suppress(BrokenPipeError):  # it died: its exit code says so
                child.stdin.write(pickle.dumps(list(twin_side)))
                child.stdin.close()
            here()
            if child.wait() != 0:
                # Nothing merged: the loop compiles the twin's kernels itself.
                last = (err_path.read_text(errors="replace").strip().splitlines()
                        or ["(no output)"])[-1]
                sys.stderr.write(f"note: the twin's kernels were not compiled alongside "
                                 f"(exit {child.returncode}: {last}); compiling them here\n")
                return False
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
        merge_cache(private, root)
    mark_compiled(TWIN_STAMP)
    return True
