"""A first run's compile on two cores: the twin's kernels come from the child process through
the merged cache (loaded, not compiled, here), and the run is the one given by the twin compiled
in the run's own process, to the bit. And a run compiles the code of its own choices only: no
fault injection without faults, no consistency figures without a filter; the controller is a
run-time choice, every controller is in every loop.

Three runs, each a fresh interpreter, are made once for the module's tests (tests/conftest.py
keeps them on one worker): a first run compiled alongside in an empty cache (the whole loop,
in two processes), a second on that cache, and a plain run on a copy of it without the twin's
kernels, the loop and the stamps (it compiles the twin and the loop in its own process, and
loads the controller side)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

PROBE = """
import json, sys
import numpy as np
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate
from shaketable.sim import controller_step, twin
from shaketable._numba_cache import loop_is_compiled
alongside = sys.argv[1] == "alongside"
cfg = load_config()
ref = prepare_reference("kobe", cfg, duration_s=0.5, start_s=8.0).reference
before = loop_is_compiled("none")
r = simulate(ref, cfg, controller="pid", estimator="none", seed=1, compile_alongside=alongside)
np.savez(sys.argv[2], **{k: np.asarray(v) for k, v in r.signals.items()})
print(json.dumps({
    "before": before, "after": loop_is_compiled("none"),
    "compiled_here": {name: sum(f.stats.cache_misses.values()) for name, f in {
        "rig_step": twin.rig_step, "twin_truth": twin.twin_truth,
        "controller_step": controller_step.controller_step}.items()}}))
"""


def _run(cache: Path, mode: str, out: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(cache)  # the package's own cache folder, stamps included
    p = subprocess.run([sys.executable, "-c", PROBE, mode, str(out)], env=env,
                       capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


# The twin's kernels, and the loop that holds them (loaded whole, it would need neither).
TWIN_AND_LOOP = ("twin.rig_step-", "twin.twin_truth-", "loop.advance-")


def _kernels(cache: Path) -> Path:
    """The folder of the compiled kernels in the package's cache folder ``cache``."""
    (folder,) = (cache / "shaketable" / "numba").glob("*/")
    return folder


def _signatures(kernels: Path) -> dict[str, int]:
    """{``module.function``: how many signatures the cache holds} of every cached kernel."""
    from shaketable._numba_merge import _read_index

    return {index.name.split("-")[0]: len(_read_index(index)[2])
            for index in kernels.rglob("*.nbi")}


@pytest.fixture(scope="module")
def first_runs(tmp_path_factory) -> tuple[dict, dict, dict, dict, list]:
    """(alongside, again, plain, signatures, signals): the probe's report of a first run
    compiled alongside in an empty cache, of a second run on that cache, of a plain run on a
    copy of it without the twin's kernels, the loop and the stamps; the signatures the first
    two left in the cache; and the three runs' signals."""
    tmp = tmp_path_factory.mktemp("first-compile")
    first = _run(tmp / "a", "alongside", tmp / "alongside.npz")
    again = _run(tmp / "a", "alongside", tmp / "again.npz")
    signatures = _signatures(_kernels(tmp / "a"))
    shutil.copytree(tmp / "a", tmp / "b")
    for path in _kernels(tmp / "b").rglob("*"):
        if path.name.startswith(TWIN_AND_LOOP) or path.suffix == ".compiled":
            path.unlink()
    plain = _run(tmp / "b", "plain", tmp / "plain.npz")
    runs = [np.load(tmp / f"{name}.npz") for name in ("alongside", "again", "plain")]
    return first, again, plain, signatures, runs


@pytest.mark.slow
def test_the_twin_compiled_alongside_is_loaded_and_the_run_is_the_same(first_runs) -> None:
    first, again, plain, _, runs = first_runs
    assert first["before"] is False and first["after"] is True
    # the twin's kernels came from the child's cache; the controller side compiled here
    assert first["compiled_here"] == {"rig_step": 0, "twin_truth": 0, "controller_step": 1}
    assert again["compiled_here"] == {"rig_step": 0, "twin_truth": 0, "controller_step": 0}
    assert plain["before"] is False
    assert plain["after"] is False  # a plain simulate leaves the stamps to its caller
    assert plain["compiled_here"] == {"rig_step": 1, "twin_truth": 1, "controller_step": 0}
    assert set(runs[0].files) == set(runs[2].files)
    for name in runs[0].files:
        for other in runs[1:]:
            assert np.array_equal(runs[0][name], other[name], equal_nan=True), name


@pytest.mark.slow
def test_a_run_without_filter_or_faults_compiles_neither(first_runs) -> None:
    """In either process: the cache the first run left holds what the two compiled."""
    compiled = first_runs[3]
    assert compiled["loop.advance"] == 1
    # the controller is chosen at run time: every controller's kernel is in the loop
    assert all(compiled[name] == 1 for name in ("fsmc.fsmc_step", "fuzzy.fis_eval",
                                                "sliding_mode.smc_step", "tvc.tvc_step"))
    assert "faults.apply_faults" not in compiled and "loop.nees_known_states" not in compiled
    assert "twin.rig_step" in compiled and "twin.twin_truth" in compiled
