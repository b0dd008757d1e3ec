"""rig/realtime.py: what ``setup_realtime`` changes of a process, ``release_realtime`` gives
back (the CPUs, the scheduler, the locked memory), no clock involved.

Each case runs in a small interpreter of its own (``python -c``, importing only
rig/realtime.py): in a test worker that holds the compiled kernels, ``mlockall`` faults in and
locks the whole worker, about 15 s of it."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from shaketable.rig.realtime import release_realtime, setup_realtime

SKIP = 3  # a case's exit code for "this machine cannot show it"


def _in_small_process(case) -> None:
    """Run ``case`` (a function of this module) in a fresh interpreter; a skip there is one."""
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        import pytest
        from test_realtime import {case.__name__} as case
        try:
            case()
        except pytest.skip.Exception as exc:
            print(exc, file=sys.stderr)
            sys.exit({SKIP})
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    if p.returncode == SKIP:
        pytest.skip(p.stderr.strip().splitlines()[-1])
    assert p.returncode == 0, p.stderr


def _locked_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmLck:"):
            return int(line.split()[1])
    pytest.skip("/proc/self/status has no VmLck line (not Linux?)")



def test_the_cpus_and_the_scheduler_found_are_restored():
    _in_small_process(cpus_and_scheduler_restored)


def test_the_memory_locked_is_unlocked():
    _in_small_process(memory_unlocked)


def cpus_and_scheduler_restored() -> None:
    found_cpus, found_policy = os.sched_getaffinity(0), os.sched_getscheduler(0)
    if len(found_cpus) < 2:
        pytest.skip("this process may run on one CPU only: pinning would change nothing")
    first, last = min(found_cpus), max(found_cpus)
    try:
        info = setup_realtime(1, last)
        if not info["cpu_pinning"].startswith("on"):
            pytest.skip(f"pinning refused here: {info['cpu_pinning']}")
        assert os.sched_getaffinity(0) == {last}
        setup_realtime(1, first)  # a second setup: the first one's record is the one kept
        assert os.sched_getaffinity(0) == {first}
    finally:
        release_realtime()
    assert os.sched_getaffinity(0) == found_cpus
    assert os.sched_getscheduler(0) == found_policy
    release_realtime()  # a second release changes nothing
    assert os.sched_getaffinity(0) == found_cpus


def memory_unlocked() -> None:
    before = _locked_kb()
    if before:
        pytest.skip(f"this process already has {before} kB locked: unlocking would undo that")
    try:
        info = setup_realtime(1, None)
        if info["mlockall"] != "on":
            pytest.skip(f"mlockall refused here: {info['mlockall']}")
        assert _locked_kb() > 0
    finally:
        release_realtime()
    assert _locked_kb() == 0

