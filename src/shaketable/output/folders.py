"""Result folders and files that are never half-written, and a lock per folder.

A command that writes results (``run``, ``compare``, ``vision measure``) checks its output
location before any work (:func:`check_folder_target`, :func:`check_file_target`), then:

- locks the folder for the whole command (``.NAME.lock`` beside it, ``fcntl.flock``), so that a
  second run into the same folder stops at once with a clear message instead of racing;
- writes everything into a temporary sibling ``.NAME.tmp-<pid>``;
- moves it into place whole: with ``renameat2(RENAME_EXCHANGE)`` when the kernel has it (one
  atomic step: at every instant the name holds either the previous folder or the new one), else
  by moving the previous folder aside first (``.NAME.old-<pid>``, put back by the next run if a
  crash hit between the two renames).

Signals (SIGINT, SIGTERM) during the write are deferred to checkpoints between files, so that
no library's clean-up code is interrupted half-way (Python would print "Exception ignored" and
go on writing): a signal before the move abandons the temporary folder and leaves the previous
one untouched; a signal during the move waits the few microseconds until it is done.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import fnmatch
import os
import re
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from shaketable.errors import ConfigError, RunInterruptedError
from shaketable.signals import install_signal_handlers

__all__ = [
    "MARKER",
    "FolderInUseError",
    "ResultFolder",
    "WriteInterruptedError",
    "atomic_file",
    "check_file_target",
    "check_folder_target",
    "checkpoint",
    "install_signal_handlers",
    "is_results_folder",
    "signals_held",
    "starts_with",
    "test_pause",
]


class FolderInUseError(ConfigError):
    """Another shaketable process holds the folder's lock."""


class WriteInterruptedError(RunInterruptedError):
    """A signal arrived while results were being written; nothing was moved into place.

    Not a KeyboardInterrupt: click would turn that into a silent exit code 130; this one is
    printed as one line and leaves with 130.
    """


# ---------------------------------------------------------------------------------------------
# signals


_pending: list[int] = []  # signals received while deferred, checked by checkpoint()
_deferring = False


def _defer(signum: int, frame: object) -> None:
    _pending.append(signum)


@contextlib.contextmanager
def _deferred_signals() -> Iterator[None]:
    """SIGINT/SIGTERM only recorded, not raised, inside; :func:`checkpoint` raises them."""
    global _deferring
    if threading.current_thread() is not threading.main_thread() or _deferring:
        yield
        return
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    _pending.clear()
    _deferring = True
    for s, old in saved.items():
        if old is not signal.SIG_IGN:
            signal.signal(s, _defer)
    try:
        yield
    finally:
        _deferring = False
        _pending.clear()  # reported by then (interrupted_late) or raised at a checkpoint
        for s, old in saved.items():
            signal.signal(s, old)


@contextlib.contextmanager
def signals_held() -> Iterator[list[int]]:
    """SIGINT/SIGTERM held until the block ends, for library code a signal would break half-way
    (Numba's compiler); yields the list the signals received are put in when it ends."""
    received: list[int] = []
    with _deferred_signals():
        yield received
        received.extend(_pending)


def checkpoint() -> None:
    """Raise :class:`WriteInterruptedError` if a signal arrived since the write began.

    Outside a deferred write (``write_run`` called by a script) signals raise by themselves.
    """
    if _deferring and _pending:
        raise WriteInterruptedError


def test_pause(point: str) -> None:
    """A hook for the tests: stop at ``point`` until a signal comes (no effect otherwise).

    With ``SHAKETABLE_TEST_PAUSE=point`` and ``SHAKETABLE_TEST_PAUSE_DIR=dir`` in the
    environment, the process creates ``dir/point`` and waits there for SIGINT/SIGTERM (at most a
    minute), so a test can signal it at exactly that moment without guessing times.
    """
    if os.environ.get("SHAKETABLE_TEST_PAUSE") != point:
        return
    marker_dir = Path(os.environ.get("SHAKETABLE_TEST_PAUSE_DIR", "."))
    (marker_dir / point).write_text(str(os.getpid()))
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and not _pending:
        time.sleep(0.01)  # outside a write the signal raises KeyboardInterrupt from here


# ---------------------------------------------------------------------------------------------
# checks before the work


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_parent(path: Path, option: str, what: str) -> None:
    """The folder that will hold ``path`` exists or can be made there."""
    anchor = _nearest_existing(path.parent)
    if not anchor.is_dir():
        raise ConfigError(
            f"{option} {str(path)!r}: {str(anchor)!r} is a file, so {what} cannot be made "
            f"there; give another {option}"
        )


def _unwritable(path: Path, option: str, exc: OSError) -> ConfigError:
    return ConfigError(
        f"{option} {str(path)!r} cannot be written ({exc.strerror or exc}): expected a "
        f"writable place; give another {option} or fix the permissions"
    )


def _probe_file(path: Path, option: str) -> None:
    """Create and remove a file beside ``path``: the only test of writability root can trust."""
    probe = path.with_name(f".{path.name}.probe-{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise _unwritable(path, option, exc) from None


# Every results folder this tool writes holds this file: a folder is replaced only when it
# is empty or holds it (with nothing but the command's own files beside it). Names alone
# would let a folder of the user's own config.toml and metrics.json be deleted.
MARKER = ".shaketable"
MARKER_TEXT = ("shaketable results folder: written whole by one shaketable command, replaced "
               "whole by the next one given it\n")


def is_results_folder(path: Path) -> bool:
    """``path`` holds the marker this tool writes into each of its results folders."""
    try:
        with open(path / MARKER, "rb") as f:
            return f.read(len(MARKER_TEXT) + 1).decode("utf-8", "replace") == MARKER_TEXT
    except OSError:
        return False


def check_folder_target(path: Path, option: str = "--out",
                        known: frozenset[str] | None = None) -> Path:
    """Check, before the work, that ``path`` can become the results folder; return it absolute.

    ``known``: the names (or glob patterns, ``drive_*.h5``) a previous results folder of this
    command holds. An existing folder that is not empty is replaced only when this tool wrote
    it (it holds :data:`MARKER`) and holds nothing but those names; anything else is refused
    (it is not ours to delete).
    """
    # Resolved: a symbolic link to a results folder is followed, never replaced by a folder.
    path = Path(os.path.realpath(path))
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {str(path)!r} is a file: expected a folder for the results; "
                          f"give a folder name, e.g. {option} {path.parent / (path.stem + '-run')}")
    cwd = Path.cwd()
    if path == cwd or path in cwd.parents:
        raise ConfigError(f"{option} {str(path)!r} is the current folder or holds it: expected "
                          f"a folder of its own for the results; give e.g. {option} "
                          f"{path / 'results'}")
    if path.is_dir() and known is not None:
        entries = sorted(p.name for p in path.iterdir())
        if entries and not is_results_folder(path):
            raise ConfigError(
                f"{option} {str(path)!r} holds {entries[0]!r} but no {MARKER} marker: it is not "
                f"a folder shaketable wrote, so it is not replaced; give a new or empty folder "
                f"as {option}"
            )
        foreign = [name for name in entries
                   if name != MARKER and not any(fnmatch.fnmatchcase(name, k) for k in known)]
        if foreign:
            raise ConfigError(
                f"{option} {str(path)!r} holds {foreign[0]!r}, which is not a shaketable "
                f"result: expected a new folder or one shaketable wrote (it is replaced "
                f"whole); give another {option}"
            )
    _check_parent(path, option, "the results folder")
    return path


def check_file_target(path: Path, option: str = "--out", example: str = "out.csv",
                      ours: Callable[[Path], bool] | None = None) -> Path:
    """Check, before the work, that ``path`` can be written as a file; return it absolute.

    ``example``: a file name to suggest inside a folder given by mistake. ``ours``: given, an
    existing file is replaced only when ``ours(path)`` says this command wrote it (by its
    content); any other existing file is refused. The file is replaced by a rename, so an
    existing one is renamed aside and back now, before the work (an immutable file, or another
    user's in a sticky folder, is refused here rather than after it).
    """
    path = Path(os.path.abspath(path))
    if path.is_dir():
        raise ConfigError(f"{option} {str(path)!r} is a folder: expected a file name; give e.g. "
                          f"{option} {path / example}")
    _check_parent(path, option, "the file")
    if ours is not None and os.path.lexists(path) and not ours(path):
        raise ConfigError(
            f"{option} {str(path)!r} exists and is not a file this command wrote: expected a "
            f"new file name (it is not replaced); give another {option} or remove it")
    _probe_file(path, option)
    if os.path.lexists(path):
        _check_renamable(path, path.with_name(f".{path.name}.old-{os.getpid()}"), option,
                         "a file shaketable can replace (not immutable, not another user's in "
                         "a sticky folder)")
    return path


def _check_renamable(path: Path, aside: Path, option: str, expected: str) -> None:
    """An existing ``path`` is replaced by renames: try one now (to ``aside`` and back), before
    the work, rather than find at the end that it cannot be (and lose the results)."""
    with _deferred_signals():  # a signal waits for both renames
        try:
            os.rename(path, aside)
        except OSError as exc:
            raise ConfigError(f"{option} {str(path)!r} cannot be renamed ({exc.strerror or exc}):"
                              f" expected {expected}; give another {option}") from None
        os.rename(aside, path)


def starts_with(header: str) -> Callable[[Path], bool]:
    """A test of :func:`check_file_target`'s ``ours``: the file's first line is ``header``."""
    def ours(path: Path) -> bool:
        try:
            with open(path, "rb") as f:
                return f.readline(len(header) + 2).rstrip(b"\r\n") == header.encode()
        except OSError:
            return False
    return ours


# ---------------------------------------------------------------------------------------------
# the atomic move


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths atomically (Linux renameat2); False when unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False  # an old kernel or a file system without the exchange
    raise OSError(err, os.strerror(err), str(a))


def _replace_dir(new: Path, final: Path, aside: Path) -> None:
    """Put folder ``new`` at ``final``; the previous folder (if any) ends at ``aside``."""
    if not final.exists():
        os.rename(new, final)
        return
    if _exchange(new, final):
        os.rename(new, aside)  # ``new`` now names the previous folder
        return
    os.rename(final, aside)
    os.rename(new, final)


class ResultFolder:
    """A results folder, locked for the command's duration and replaced whole at the end.

    Use as a context manager: entering checks the location and takes the lock (so mistakes and
    a busy folder are reported before the work); :meth:`write` writes into a temporary sibling
    and moves it into place; leaving releases the lock.
    """

    def __init__(self, path: Path, option: str = "--out",
                 known: frozenset[str] | None = None) -> None:
        self.path = check_folder_target(path, option, known)
        self.option = option
        name = self.path.name
        self.lock_path = self.path.with_name(f".{name}.lock")
        self.tmp = self.path.with_name(f".{name}.tmp-{os.getpid()}")
        self._aside = self.path.with_name(f".{name}.old-{os.getpid()}")
        self._lock_fd: int | None = None
        self.interrupted_late = False

    # -- lock --------------------------------------------------------------------------------

    def __enter__(self) -> ResultFolder:
        while True:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise _unwritable(self.path, self.option, exc) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise FolderInUseError(
                    f"folder {str(self.path)!r} is in use by another shaketable run (pid "
                    f"{holder}); wait for it to finish or give another {self.option}"
                ) from None
            # The previous holder may have removed the lock file between our open and our
            # lock: then we hold a lock nobody else sees, so start again on the new file.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.lock_path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._lock_fd = fd
        try:
            self._recover()
            self._check_renamable()
        except BaseException:
            self.__exit__()
            raise
        return self

    def _check_renamable(self) -> None:
        if self.path.exists():  # a crash between the two renames: _recover puts it back
            _check_renamable(self.path, self._aside, self.option,
                             "a folder shaketable can replace (not immutable, not another "
                             "user's in a sticky folder, not a mount point)")

    def __exit__(self, *exc: object) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)
        if self._lock_fd is not None:
            # Unlink while still holding the lock, so no one can lock the old file after us.
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.lock_path)
            os.close(self._lock_fd)
            self._lock_fd = None

    def _recover(self) -> None:
        """Clean what a crashed run left beside the folder (we hold the lock: it is stale)."""
        leftover = re.compile(rf"\.{re.escape(self.path.name)}\.(tmp|old)-\d+")
        for p in sorted(self.path.parent.iterdir()):
            m = leftover.fullmatch(p.name)
            if m is None:
                continue
            if m.group(1) == "old" and not self.path.exists():
                os.rename(p, self.path)  # a crash between the two renames: put it back
            else:
                shutil.rmtree(p, ignore_errors=True)

    # -- write -------------------------------------------------------------------------------

    def begin(self) -> Path:
        """A fresh, empty temporary folder to write into; returned."""
        shutil.rmtree(self.tmp, ignore_errors=True)
        self.tmp.mkdir()
        return self.tmp

    def _move(self) -> None:
        """Put the temporary folder in place; call with signals deferred."""
        (self.tmp / MARKER).write_text(MARKER_TEXT)
        test_pause("commit")
        checkpoint()
        _replace_dir(self.tmp, self.path, self._aside)
        # A signal from here on finds the new folder complete: it is only reported.
        test_pause("moved")
        self.interrupted_late = bool(_pending)

    def _kept_message(self) -> str:
        kept = ("the previous results there are unchanged" if self.path.exists()
                else "nothing was written there")
        return f"interrupted while writing {self.path}: {kept}"

    def commit(self) -> Path:
        """Move the temporary folder, written by the caller, into place whole."""
        with _deferred_signals():
            try:
                self._move()
            except WriteInterruptedError:
                raise WriteInterruptedError(self._kept_message()) from None
        shutil.rmtree(self._aside, ignore_errors=True)
        return self.path

    def write(self, writer: Callable[[Path], object], fresh: bool = True) -> Path:
        """Call ``writer(tmp)`` with signals deferred to its checkpoints, then move it in place.

        A signal before the move raises :class:`WriteInterruptedError`: the temporary folder is
        removed and the previous folder, if any, is left as it was. A signal after it sets
        :attr:`interrupted_late` (the new folder is complete). ``fresh=False``: the temporary
        folder was made by :meth:`begin` and already holds files (a streamed signals.h5).
        """
        with _deferred_signals():
            try:
                writer(self.begin() if fresh else self.tmp)
                self._move()
            except WriteInterruptedError:
                shutil.rmtree(self.tmp, ignore_errors=True)
                raise WriteInterruptedError(self._kept_message()) from None
            except BaseException:
                shutil.rmtree(self.tmp, ignore_errors=True)
                raise
        shutil.rmtree(self._aside, ignore_errors=True)
        return self.path


@contextlib.contextmanager
def atomic_file(path: Path, defer: bool = True) -> Iterator[Path]:
    """Yield a temporary sibling of ``path`` to write; it replaces ``path`` only when complete.

    ``defer``: signals wait for the end of the write (a quick one); False for a long write
    (a video), which a signal interrupts at once, leaving ``path`` as it was.
    """
    # The suffix is kept: writers choose the format by it.
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    try:
        if defer:
            with _deferred_signals():
                yield tmp
                checkpoint()
                os.replace(tmp, path)
        else:
            yield tmp
            with _deferred_signals():
                os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
