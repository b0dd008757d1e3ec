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

MCL_CURRENT, MCL_FUTURE = 1, 2
SPIN_NS = 200_000  # sleep until this long before a deadline, then spin (docs/real-time.md)

now_ns = time.monotonic_ns  # CLOCK_MONOTONIC on Linux


def setup_realtime(priority: int = 50, cpu: int | None = None) -> dict[str, str]:
    """Ask for SCHED_FIFO at ``priority``, locked memory and pinning to ``cpu``.

    Returns {feature: "on" | "unavailable: why"}; never raises.
    """
    out: dict[str, str] = {}
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        out["sched_fifo"] = f"on (priority {priority})"
    except (OSError, AttributeError) as exc:
        out["sched_fifo"] = f"unavailable: {exc}"
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            out["mlockall"] = "on"
        else:
            out["mlockall"] = f"unavailable: {os.strerror(ctypes.get_errno())}"
    except OSError as exc:
        out["mlockall"] = f"unavailable: {exc}"
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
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
    """Back to the normal scheduler (for the slow work after the loop)."""
    with contextlib.suppress(OSError, AttributeError):
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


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
