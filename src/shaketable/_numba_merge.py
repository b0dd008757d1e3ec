"""Merge Numba cache folders: what parallel warmup processes compiled, into the shared cache.

Not in ``_numba_cache`` on purpose: that module is imported by every kernel package, so it is
part of the cache's fingerprint, and editing it would throw every compiled kernel away.
"""

from __future__ import annotations

import os
from pathlib import Path

from shaketable import _numba_cache


def cache_dir() -> Path | None:
    """The folder Numba caches the kernels in (None: Numba's default placement)."""
    _numba_cache.configure()
    root = os.environ.get("NUMBA_CACHE_DIR")
    return Path(root) if root else None


def _read_index(path: Path) -> tuple[str, object, dict]:
    """(Numba version, source stamp, {key: data file name}) of a cache index file, in the
    format of numba.core.caching.IndexDataCacheFile: the version pickled, then the rest."""
    import pickle

    with open(path, "rb") as f:
        version = pickle.load(f)
        stamp, overloads = pickle.loads(f.read())
    return version, stamp, overloads


def _write_atomically(path: Path, data: bytes) -> None:
    tmp = path.with_name(f"{path.name}.tmp.{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def merge_cache(src: Path, dst: Path) -> int:
    """Add to the cache folder ``dst`` the compiled kernels of ``src`` that it lacks; return
    how many. For a warmup compiling in parallel processes, each in a private copy of ``dst``
    (one index per kernel holds all its signatures, and two processes adding signatures to
    one index at once can lose one's, numba issue 4807); merged by this one process after
    they ended, before any other process uses ``dst``.

    An entry is copied under the next free data-file number of ``dst``'s index; an index of
    other sources or another Numba (a stale one) is replaced, as Numba itself does.
    """
    import pickle

    from numba.core.serialize import dumps

    added = 0
    for index in sorted(src.rglob("*.nbi")):
        target = dst / index.relative_to(src)
        version, stamp, overloads = _read_index(index)
        have: dict = {}
        if target.exists():
            t_version, t_stamp, t_overloads = _read_index(target)
            if (t_version, t_stamp) == (version, stamp):
                have = dict(t_overloads)
        new = [key for key in overloads if key not in have]
        if not new:
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        base = index.name[:-len(".nbi")]
        used = set(have.values())
        number = 1
        for key in new:
            while f"{base}.{number}.nbc" in used:
                number += 1
            name = f"{base}.{number}.nbc"
            _write_atomically(target.parent / name, (index.parent / overloads[key]).read_bytes())
            have[key] = name
            used.add(name)
            added += 1
        # the index last: it never names a data file not yet written
        _write_atomically(target, pickle.dumps(version, protocol=-1) + dumps((stamp, have)))
    for stamp_file in src.glob("shaketable-loop-*.compiled"):
        (dst / stamp_file.name).touch()
    return added
