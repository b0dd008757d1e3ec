"""What a Linux host offers a 1 kHz loop: SCHED_FIFO, mlockall, CPU pinning, and a clock.

Each request is tried and reported; none is required (a stock kernel in a container may refuse
them all and the loop still runs, with worse timing). Deadlines are absolute on
CLOCK_MONOTONIC: sleep to a margin before the deadline, then spin (Python 3.11 has no timerfd).
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import os
import time
from dataclasses import dataclass

MCL_CURRENT, MCL_FUTURE = 1, 2
SPIN_NS = 200_000  # sleep until this long before a deadline, then spin (docs/real-time.md)

now_ns = time.monotonic_ns  # CLOCK_MONOTONIC on Linux


@dataclass
class _Found:
    """What setup_realtime changed, as it found it: all three are the whole process's, so a
    process that ran a rig session and goes on (a test worker, the dashboard) would otherwise
    keep running pinned to one CPU with its memory locked."""

    policy: int | None = None
    param: os.sched_param | None = None
    cpus: set[int] | None = None
    locked: bool = False


_found = _Found()


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL("libc.so.6", use_errno=True)


def setup_realtime(priority: int = 50, cpu: int | None = None) -> dict[str, str]:
    """Ask for SCHED_FIFO at ``priority``, locked memory and pinning to ``cpu``.

    Returns {feature: "on" | "unavailable: why"}; never raises. What it changes is kept as
    it was found, for ``release_realtime`` (a second call keeps the first call's record).
    """
    out: dict[str, str] = {}
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        if _found.policy is None:
            _found.policy, _found.param = policy, param
        out["sched_fifo"] = f"on (priority {priority})"
    except (OSError, AttributeError) as exc:
        out["sched_fifo"] = f"unavailable: {exc}"
    try:
        if _libc().mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            _found.locked = True
            out["mlockall"] = "on"
        else:
            out["mlockall"] = f"unavailable: {os.strerror(ctypes.get_errno())}"
    except OSError as exc:
        out["mlockall"] = f"unavailable: {exc}"
    if cpu is not None:
        try:
            cpus = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {cpu})
            if _found.cpus is None:
                _found.cpus = cpus
            out["cpu_pinning"] = f"on (CPU {cpu})"
        except (OSError, AttributeError) as exc:
            out["cpu_pinning"] = f"unavailable: {exc}"
    else:
        out["cpu_pinning"] = "off"
    rt_kernel = os.path.exists("/sys/kernel/realtime") or "PREEMPT_RT" in os.uname().version
    kind = ("PREEMPT_RT" if rt_kernel
            else "not PREEMPT_RT: worst-case wake-ups of milliseconds are expected")
    out["kernel"] = f"{os.uname().release} ({kind})"
    return out


def release_realtime() -> None:
    """Undo what ``setup_realtime`` changed, for the slow work after the loop: the scheduler
    and the CPUs it found, and the memory unlocked. A second call (or one without a setup)
    changes nothing; never raises."""
    global _found
    found, _found = _found, _Found()
    if found.policy is not None:
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setscheduler(0, found.policy, found.param)
    if found.cpus is not None:
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setaffinity(0, found.cpus)
    if found.locked:
        with contextlib.suppress(OSError):
            _libc().munlockall()


def default_cpu() -> int | None:
    """The last CPU this process may run on (the first is where the kernel's work lands)."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except AttributeError:
        return None
    return cpus[-1] if len(cpus) > 1 else None


def freeze_gc() -> None:
    """Move everything alive to the permanent generation and stop the collector."""
    gc.collect()
    gc.freeze()
    gc.disable()


def thaw_gc() -> None:
    gc.unfreeze()
    gc.enable()


def sleep_until(deadline_ns: int) -> int:
    """Sleep, then spin, until ``deadline_ns``; returns the wake time (ns)."""
    t = now_ns()
    rest = deadline_ns - t - SPIN_NS
    if rest > 0:
        time.sleep(rest * 1e-9)
    t = now_ns()
    while t < deadline_ns:
        t = now_ns()
    return t
