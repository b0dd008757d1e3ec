"""The CPU of a warm `shaketable` process, for several checkouts, alternating.

    python benchmarks/fixed_cost.py [--rounds 8] SRC_A:CACHE_A SRC_B:CACHE_B ...

Each SRC is a checkout's ``src`` folder (its code runs through PYTHONPATH), each CACHE the
XDG_CACHE_HOME it keeps its compiled kernels and references in. A round runs, for each
checkout in turn: ``shaketable --help``; ``shaketable run --duration 1 --no-plot``; a virtual
rig (``rig virtual --lockstep --twin ideal``) serving one ``rig run --duration 1 --controller
pid`` in a process of its own, up to the rig's SIGTERM. The first round only warms the caches
and is not counted. Prints each command's median and least CPU (user + sys of the process,
``os.wait4``): the machine's noise is large, so only checkouts measured in the same minutes
compare.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

CLI = [sys.executable, "-m", "shaketable.cli.main"]
LOCKSTEP_GUARD = "[safety]\nrig_timeout_s = 0.1\n"  # a hung rig, not a busy host, stops it


def _cpu(argv: list[str], env: dict[str, str]) -> float:
    p = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(p.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"error: {' '.join(argv[2:])} failed; run it by hand to see why")
    return usage.ru_utime + usage.ru_stime


def _rig(env: dict[str, str], work: Path) -> tuple[float, float]:
    """(the virtual rig's CPU, ``rig run``'s CPU) of one lock-step session."""
    rig = subprocess.Popen([*CLI, "rig", "virtual", "--port", "0", "--lockstep", "--twin",
                            "ideal"], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, text=True)
    port = None
    for line in rig.stdout:
        m = re.search(r"udp://[\d.]+:(\d+)", line)
        if m:
            port = m.group(1)
            break
    if port is None:
        raise SystemExit("error: the virtual rig exited before it listened")
    guard = work / "lockstep.toml"
    guard.write_text(LOCKSTEP_GUARD)
    shutil.rmtree(work / "rig-run", ignore_errors=True)
    run = _cpu([*CLI, "rig", "run", "--rig", f"udp://127.0.0.1:{port}", "--json", "--no-plot",
                "--out", str(work / "rig-run"), "--duration", "1", "--controller", "pid",
                "--config", str(guard)], env)
    rig.terminate()
    _, _, usage = os.wait4(rig.pid, 0)
    return usage.ru_utime + usage.ru_stime, run


def _round(env: dict[str, str], work: Path) -> dict[str, float]:
    shutil.rmtree(work / "run", ignore_errors=True)
    got = {"--help": _cpu([*CLI, "--help"], env),
           "run": _cpu([*CLI, "run", "--duration", "1", "--no-plot", "--out",
                        str(work / "run")], env)}
    got["rig virtual"], got["rig run"] = _rig(env, work)
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkouts", nargs="+", metavar="SRC:CACHE")
    ap.add_argument("--rounds", type=int, default=8)
    args = ap.parse_args()
    envs = []
    for spec in args.checkouts:
        src, sep, cache = spec.partition(":")
        if not sep or not Path(src, "shaketable").is_dir():
            sys.stderr.write(f"error: {spec!r}: expected SRC:CACHE with SRC a checkout's src "
                             "folder, e.g. /work/main/src:/tmp/main-cache\n")
            raise SystemExit(2)
        envs.append((src, dict(os.environ, PYTHONPATH=src, XDG_CACHE_HOME=cache)))
    results: dict[tuple[str, str], list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.rounds + 1):
            for src, env in envs:
                got = _round(env, Path(tmp))
                if i == 0:
                    continue  # the caches' warm-up
                for command, cpu in got.items():
                    results.setdefault((command, src), []).append(cpu)
    for (command, src), xs in results.items():
        print(f"{command:12s} {src}: median {statistics.median(xs):.2f} s, least "
              f"{min(xs):.2f} s CPU ({len(xs)} rounds)")


if __name__ == "__main__":
    main()
