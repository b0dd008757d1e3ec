"""The results folder of one run, or a command's one results file: checked by content (and a
folder locked) before the work."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from shaketable.errors import ConfigError
from shaketable.output.files import RUN_FILES
from shaketable.output.folders import ResultFolder, check_file_target, starts_with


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


def check_file(out: Path, option: str, example: str, header: str | None = None) -> Path:
    """The results file ``out`` (a command's one output, not a folder), checked now.

    Parameters
    ----------
    out : Path
        The file to write (through :func:`~shaketable.output.folders.atomic_file`: under a
        temporary name, moved into place whole).
    option : str
        The option that named it, for the error messages.
    example : str
        A file name to suggest when a folder is given.
    header : str, optional
        The first line of every file this command writes: an existing file is replaced only
        when it starts with it. Without it (a video) an existing file is never replaced.

    Returns
    -------
    Path
        ``out`` made absolute; a folder, a file not this command's, or one that cannot be
        replaced is refused with a :class:`~shaketable.errors.ConfigError` naming ``option``.
    """
    if header is None and os.path.lexists(out):
        raise ConfigError(f"{option} {str(out)!r} exists: expected a new file name (a video is "
                          f"never written over: it may be a recording); give another {option} "
                          "or remove it")
    return check_file_target(out, option, example,
                             ours=starts_with(header) if header is not None else None)
