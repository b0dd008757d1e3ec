"""Keep Numba's on-disk cache consistent with the package's sources.

Numba invalidates a cached kernel only when the file of the kernel itself changes, not when a
kernel it calls (in another module) does, so an edited controller could silently run stale code
inside the cached loop. The cache therefore goes in a folder named by a fingerprint of the contents
of every source file of the package: any change gives a fresh cache, a mere touch or checkout
does not. A user's own NUMBA_CACHE_DIR wins.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
from pathlib import Path

# Folders whose code never runs inside (nor is baked into) a compiled kernel: editing them must
# not throw the compiled loop away. Everything else counts, constants modules included, since
# Numba freezes the globals a kernel reads.
_NO_KERNELS = frozenset({"cli", "report"})


def configure() -> None:
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    pkg = Path(__file__).resolve().parent
    h = hashlib.sha1()
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg)
        if rel.parts[0] in _NO_KERNELS:
            continue
        h.update(str(rel).encode())
        h.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    cache = base / "shaketable" / "numba" / h.hexdigest()[:16]
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError:  # read-only home: fall back to Numba's default placement
        return
    os.environ["NUMBA_CACHE_DIR"] = str(cache)
    _prune(cache.parent, keep=cache, n_keep=4)
    if "numba" in sys.modules:
        from numba.core import config

        config.reload_config()


def _prune(root: Path, keep: Path, n_keep: int) -> None:
    """Drop all but the ``n_keep`` most recently used caches (old sources' kernels)."""
    import shutil

    try:
        dirs = sorted((d for d in root.iterdir() if d.is_dir() and d != keep),
                      key=lambda d: d.stat().st_mtime, reverse=True)
    except OSError:
        return
    for d in dirs[n_keep - 1:]:
        shutil.rmtree(d, ignore_errors=True)


def _family_stamp(family: str) -> Path | None:
    root = os.environ.get("NUMBA_CACHE_DIR")
    return Path(root) / f"shaketable-loop-{family}.compiled" if root else None


def loop_is_compiled(family: str) -> bool:
    """Whether the closed loop of estimator ``family`` (none, ekf, ukf) is in the cache.

    Told by the stamp :func:`mark_compiled` leaves after a run; with Numba's default cache
    placement there is nothing cheap to look at, and the answer is True.
    """
    stamp = _family_stamp(family)
    return stamp is None or stamp.exists()


def mark_compiled(family: str) -> None:
    stamp = _family_stamp(family)
    if stamp is not None:
        with contextlib.suppress(OSError):
            stamp.touch()
