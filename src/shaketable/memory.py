"""The machine's free memory, and the one check every large allocation passes before it is made.

A size that follows from the user's input (a run's steps, a record's time step, a video's
length) is compared with half the memory the kernel says is available: beyond it the
allocation would swap the machine or be killed, so the command refuses it at once, naming the
value, instead of a ``MemoryError`` traceback after minutes of work.
"""

from __future__ import annotations

import os

from shaketable.errors import ConfigError, ShaketableError


def available_bytes() -> int:
    """The memory the kernel says a new allocation can have without swapping."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def allowed_bytes() -> int:
    """The most one command may allocate: half the available memory (the other half is the
    rest of the machine's)."""
    return available_bytes() // 2


def require_memory(need_bytes: float, what: str, fix: str,
                   error: type[ShaketableError] = ConfigError) -> None:
    """Raise ``error`` when ``need_bytes`` is more than :func:`allowed_bytes`.

    Parameters
    ----------
    need_bytes : float
        The allocation's estimated peak, in bytes.
    what : str
        What needs it, naming the value the user gave ("a run of 3000000 steps at ...").
    fix : str
        The expectation and the fix, e.g. "expected a shorter --duration".
    error : type
        The error class raised (a user mistake: exit code 2).
    """
    free = available_bytes()
    if need_bytes > free // 2:
        raise error(f"{what} needs about {need_bytes / 2**30:.3g} GiB, more than half the "
                    f"{free / 2**30:.3g} GiB free: {fix}")
