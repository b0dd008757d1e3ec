"""A first run's compile on two cores: the twin's kernels come from the child process through
the merged cache (loaded, not compiled, here), and the run is the one a single-process
compile gives, to the bit."""

from __future__ import annotations

import json
import os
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


@pytest.mark.slow
def test_the_twin_compiled_alongside_is_loaded_and_the_run_is_the_same(tmp_path: Path) -> None:
    first = _run(tmp_path / "a", "alongside", tmp_path / "alongside.npz")
    assert first["before"] is False and first["after"] is True
    # the twin's kernels came from the child's cache; the controller side compiled here
    assert first["compiled_here"] == {"rig_step": 0, "twin_truth": 0, "controller_step": 1}
    again = _run(tmp_path / "a", "alongside", tmp_path / "again.npz")
    assert again["compiled_here"] == {"rig_step": 0, "twin_truth": 0, "controller_step": 0}
    plain = _run(tmp_path / "b", "plain", tmp_path / "plain.npz")
    assert plain["after"] is False  # a plain simulate leaves the stamps to its caller
    assert plain["compiled_here"] == {"rig_step": 1, "twin_truth": 1, "controller_step": 1}
    runs = [np.load(tmp_path / f"{name}.npz") for name in ("alongside", "again", "plain")]
    assert set(runs[0].files) == set(runs[2].files)
    for name in runs[0].files:
        for other in runs[1:]:
            assert np.array_equal(runs[0][name], other[name], equal_nan=True), name
