"""rig/realtime.py: what ``setup_realtime`` changes of this process, ``release_realtime`` gives
back (the CPUs, the scheduler, the locked memory), in this process, no clock involved."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from shaketable.rig.realtime import release_realtime, setup_realtime


def _locked_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmLck:"):
            return int(line.split()[1])
    pytest.skip("/proc/self/status has no VmLck line (not Linux?)")



def test_the_cpus_and_the_scheduler_found_are_restored():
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


def test_the_memory_locked_is_unlocked():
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

