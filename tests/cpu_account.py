"""``python -m pytest -p cpu_account ...``: where each test's CPU goes, written to the file named
by ``SHAKETABLE_CPU_ACCOUNT`` (one JSON line a test phase; each xdist worker appends its own).

Per test: the CPU of this process and of the children it waited for (getrusage), the
subprocesses it started, and the kernels Numba compiled here (its "numba:compile" events; a
subprocess's compiles are in its CPU, not counted). ``python tests/cpu_account.py FILE``
prints the table, the most CPU first. A tool to find where the suite's time goes, not a test.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from collections import defaultdict

import pytest

_spawned = [0]
_compiled: list[str] = []


def _cpu(who: int) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def pytest_configure(config: pytest.Config) -> None:
    if not os.environ.get("SHAKETABLE_CPU_ACCOUNT"):
        return
    init = subprocess.Popen.__init__

    def counting_init(self, *args, **kwargs):
        _spawned[0] += 1
        init(self, *args, **kwargs)

    subprocess.Popen.__init__ = counting_init
    from numba.core import event

    class _Compiles(event.Listener):
        def on_start(self, ev):
            _compiled.append(str(ev.data["dispatcher"].py_func.__qualname__))

        def on_end(self, ev):
            pass

    event.register("numba:compile", _Compiles())


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem):
    path = os.environ.get("SHAKETABLE_CPU_ACCOUNT")
    if not path:
        yield
        return
    s0, c0, w0 = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN), time.perf_counter()
    n0, k0 = _spawned[0], len(_compiled)
    yield
    row = {"test": item.nodeid, "wall_s": time.perf_counter() - w0,
           "self_cpu_s": _cpu(resource.RUSAGE_SELF) - s0,
           "children_cpu_s": _cpu(resource.RUSAGE_CHILDREN) - c0,
           "subprocesses": _spawned[0] - n0, "compiled": _compiled[k0:],
           "worker": os.environ.get("PYTEST_XDIST_WORKER", "main"), "end": time.time()}
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")


def _workers(rows: list[dict]) -> None:
    """Each worker's span (its first test's start to its last test's end), the time it spent
    in tests, and the tests it ended with: an idle tail is a long test scheduled late."""
    spans = defaultdict(list)
    for r in rows:
        if "end" in r:
            spans[r["worker"]].append(r)
    if not spans:
        return
    t0 = min(r["end"] - r["wall_s"] for rs in spans.values() for r in rs)
    for worker, rs in sorted(spans.items()):
        rs.sort(key=lambda r: r["end"])
        last = ", ".join(f"{r['test'].split('::')[-1][:40]} {r['wall_s']:.0f} s"
                         for r in rs[-3:])
        print(f"{worker}: {rs[0]['end'] - rs[0]['wall_s'] - t0:.0f}-{rs[-1]['end'] - t0:.0f} s,"
              f" {sum(r['wall_s'] for r in rs):.0f} s in tests; last: {last}")


def _table(path: str, top: int = 30) -> None:
    with open(path) as f:
        rows = [json.loads(line) for line in f]
    for r in rows:
        r["cpu"] = r["self_cpu_s"] + r["children_cpu_s"]
    rows.sort(key=lambda r: -r["cpu"])
    total = sum(r["cpu"] for r in rows)
    print(f"{len(rows)} tests, {total:.0f} s CPU, {sum(r['wall_s'] for r in rows):.0f} s wall")
    print("| test | CPU s | own | children | subprocs | compiled here |")
    print("|---|---:|---:|---:|---:|---|")
    _workers(rows)
    for r in rows[:top]:
        kernels = defaultdict(int)
        for k in r["compiled"]:
            kernels[k] += 1
        names = ", ".join(f"{k}×{n}" if n > 1 else k for k, n in kernels.items())
        print(f"| {r['test']} | {r['cpu']:.1f} | {r['self_cpu_s']:.1f} | "
              f"{r['children_cpu_s']:.1f} | {r['subprocesses']} | {names} |")


if __name__ == "__main__":
    _table(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 30)
