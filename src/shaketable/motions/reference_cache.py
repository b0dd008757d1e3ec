"""Processed references kept on disk, so that a run of a record it played before does not
process it again.

Processing a record (motions/processing.py: resampling, band-pass, integration, end
correction) imports ``scipy.signal``, ``scipy.interpolate`` and ``scipy.integrate`` and takes
seconds for a 40 s record; its result depends only on the record's samples and metadata, the
crop and rate asked for, and the processing's code. All of those, with the versions of NumPy and
SciPy that computed it, name the cached file
(``$XDG_CACHE_HOME/shaketable/references/<digest>.npz``), so an edited record, another crop,
an edited processing module or another SciPy gets its own file and a stale one is never read.

A file that cannot be read is ignored and rewritten; one that cannot be written (read-only home)
is skipped; a reference whose metadata would not come back from JSON unchanged is not kept.
The folder keeps the most recently used :data:`KEEP` files.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np

from shaketable.motions.npz_file import save_whole
from shaketable.motions.processing import Reference, process
from shaketable.motions.readers import GroundMotion

FORMAT_VERSION = 1
KEEP = 64
_ARRAYS = ("t_s", "x_m", "v_m_s", "a_m_s2")
# the modules whose code makes a reference from a record's samples
_CODE = ("motions/processing.py", "units.py")
_PACKAGE = Path(__file__).resolve().parent.parent


def folder() -> Path:
    """Where the references are kept."""
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "shaketable" / "references"


def key(gm: GroundMotion, rate_hz: float, start_s: float, duration_s: float | None) -> str:
    """The digest that names the reference of ``gm`` processed with these settings."""
    h = hashlib.sha1(f"f{FORMAT_VERSION}".encode())
    for rel in _CODE:
        h.update((_PACKAGE / rel).read_bytes())
    for dist in ("numpy", "scipy"):
        h.update(metadata.version(dist).encode())
    h.update(json.dumps([gm.name, gm.source, repr(float(gm.dt_s)), gm.metadata, repr(rate_hz),
                         repr(start_s), repr(duration_s)], sort_keys=True, default=repr).encode())
    h.update(np.ascontiguousarray(gm.accel_m_s2, dtype=np.float64).tobytes())
    return h.hexdigest()[:24]


def _read(path: Path) -> Reference | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            head = json.loads(str(z["head"]))
            arrays = {k: np.array(z[k], dtype=np.float64) for k in _ARRAYS}
        return Reference(**arrays, dt_s=head["dt_s"], name=head["name"],
                         metadata=head["metadata"])
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile):
        return None


def _write(path: Path, ref: Reference) -> None:
    head = {"dt_s": ref.dt_s, "name": ref.name, "metadata": ref.metadata}
    text = json.dumps(head)
    if json.loads(text) != head:
        return
    with contextlib.suppress(OSError):
        save_whole(path, head=np.array(text), **{k: getattr(ref, k) for k in _ARRAYS})
        _prune(path.parent)


def _prune(where: Path) -> None:
    with contextlib.suppress(OSError):
        files = sorted(where.glob("*.npz"), key=lambda p: p.stat().st_mtime, reverse=True)
        for old in files[KEEP:]:
            with contextlib.suppress(OSError):
                old.unlink()


def processed(gm: GroundMotion, rate_hz: float, start_s: float = 0.0,
              duration_s: float | None = None) -> Reference:
    """``process(gm, rate_hz, start_s=start_s, duration_s=duration_s)``, from the cache when
    it holds it (then in milliseconds, without importing SciPy).

    Parameters
    ----------
    gm : GroundMotion
        The record.
    rate_hz : float
        The reference's sample rate.
    start_s : float
        Start of the crop, in the record's time.
    duration_s : float, optional
        Length of the crop.

    Returns
    -------
    Reference
        Equal, array for array and key for key, to what :func:`process` returns.
    """
    path = folder() / f"{key(gm, rate_hz, start_s, duration_s)}.npz"
    if path.is_file():
        ref = _read(path)
        if ref is not None:
            with contextlib.suppress(OSError):
                os.utime(path)  # recently used: kept by the pruning
            return ref
    ref = process(gm, rate_hz, start_s=start_s, duration_s=duration_s)
    _write(path, ref)
    return ref
