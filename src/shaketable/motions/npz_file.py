"""An ``.npz`` file written whole or not at all: the on-disk caches of records and references
are read by processes that may start while another writes."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np


def save_whole(path: Path, **arrays: np.ndarray) -> None:
    """Write ``arrays`` to ``path`` (``np.savez``) through a temporary file in its folder,
    moved into place when complete; a reader sees the old file or the new one, never a part.
    Raises OSError when the folder cannot be written (the caches then skip it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
