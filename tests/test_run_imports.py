"""A run imports none of SciPy's heavy packages it does not use: ``scipy.signal`` and
``scipy.stats`` cost more to import (1-2 s on two busy cores) than a warm 40 s run's loop.

Its metrics (band-pass, spectra, chattering, consistency bands) and the fault detector's
thresholds are computed here as a run computes them, in a fresh interpreter; a processed
reference read from its cache needs none of SciPy either (tests/motions/test_reference_cache.py
checks that the cache is read).

The run's own preparation (the configuration, the realistic twin's parameters, the memory
check) imports neither ``scipy.linalg`` nor the rig's modules; Numba imports ``scipy.linalg``
itself when it first loads a kernel (its BLAS check), so a run still has it. ``shaketable
--help`` imports none of NumPy, Numba and SciPy: it is every command's first second."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

HEAVY = ("scipy.signal", "scipy.stats", "scipy.interpolate", "scipy.integrate", "scipy.special")
PREPARATION = ("scipy.linalg", "shaketable.rig")

PROBE = f"""
import sys
import numpy as np
import shaketable.cli.run, shaketable.service.simulated, shaketable.sim.runner
import shaketable.sim.reference, shaketable.output.summary, shaketable.estimators.factory
import shaketable.motions.reference_cache
from shaketable.cli.run import _check_memory
from shaketable.plants.compliant import pack_compliant
from shaketable.sim.config import load_config

cfg = load_config()
_check_memory(cfg, 1000)
pack_compliant(cfg, False)
# before any kernel is loaded: Numba's first load imports scipy.linalg itself
prepared = [m for m in {PREPARATION!r} if m in sys.modules]
from shaketable.estimators.fault_detection import FaultDetectionParams
from shaketable.metrics import chattering
from shaketable.metrics.band import band_metrics
from shaketable.metrics.consistency import consistency_stats

t = np.arange(20_000) * 1e-3
a = np.sin(2 * np.pi * 2.0 * t) * np.sin(np.pi * t / t[-1]) ** 2
band_metrics(1.01 * a, a, 1e-3)
chattering.hf_power_pct(t, a)
chattering.window_hf_rms(t, a)
consistency_stats(np.random.default_rng(0).chisquare(1, 1000), 1)
FaultDetectionParams().thresholds()
print(" ".join(prepared + [m for m in {HEAVY!r} if m in sys.modules]) or "none")
"""

HELP = """
import sys
from shaketable.cli.main import main
try:
    main(["--help"])
except SystemExit:
    pass
print(" ".join(m for m in ("numpy", "numba", "scipy") if m in sys.modules) or "none",
      file=sys.stderr)
"""


@pytest.mark.slow
def test_a_runs_modules_and_metrics_leave_scipys_heavy_packages_out() -> None:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "none"


@pytest.mark.slow
def test_the_overall_help_imports_neither_numpy_numba_nor_scipy() -> None:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", HELP], env=env, capture_output=True, text=True,
                         check=True)
    assert "Usage" in out.stdout
    assert out.stderr.strip().splitlines()[-1] == "none"


VIRTUAL_RIG = """
import sys
import shaketable.cli.rig, shaketable.rig.virtual
print(" ".join(m for m in ("shaketable.estimators.dispatch", "shaketable.estimators.ukf",
                           "shaketable.sim.loop", "shaketable.sim.runner") if m in sys.modules)
      or "none")
"""


@pytest.mark.slow
def test_the_virtual_rigs_modules_leave_the_filters_and_the_loop_out() -> None:
    """The rig's side runs the twin alone: decorating every filter's kernels and importing the
    compiled loop would be a tenth of a second of every rig's start for nothing."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", VIRTUAL_RIG], env=env, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "none"
