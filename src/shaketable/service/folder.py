"""The results folder of one run: checked by content and locked before the run."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from shaketable.output.files import RUN_FILES
from shaketable.output.folders import ResultFolder


def open_folder(out: Path, extra: Iterable[str] = (), option: str = "--out") -> ResultFolder:
    """The results folder ``out``, checked now, before any work.

    Parameters
    ----------
    out : Path
        The folder the run's results go to (a new one, or one holding a previous run).
    extra : iterable of str
        Files a run of this kind writes besides :data:`~shaketable.output.files.RUN_FILES`.
    option : str
        The option that named ``out``, for the error messages.

    Returns
    -------
    ResultFolder
        Enter it (``with``) to lock it for the run; a file, a foreign folder or a busy one is
        refused with a :class:`~shaketable.errors.ConfigError` naming ``option``.
    """
    return ResultFolder(out, option, known=RUN_FILES | frozenset(extra))
