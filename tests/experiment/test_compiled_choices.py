"""A run compiles the code of its own choices only: no fault injection without faults, no
consistency figures without a filter; the controller is a run-time choice, every controller is
in every loop."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from shaketable.sim.faults import FaultArrays, NoFaults, fault_arrays, parse_fault


def test_a_run_without_faults_gets_no_fault_arrays_class() -> None:
    from shaketable.sim.config import load_config

    cfg = load_config()
    none = fault_arrays([], cfg, np.random.default_rng(0), 1e-3)
    some = fault_arrays([parse_fault("freeze:linear_encoder@1")], cfg,
                        np.random.default_rng(0), 1e-3)
    assert type(none) is NoFaults and type(some) is FaultArrays
    assert none.seed == some.seed  # the stream is drawn the same either way


PROBE = """
import json
import numpy as np
from types import SimpleNamespace
from shaketable.sim.config import load_config
from shaketable.sim.runner import simulate
from shaketable.controllers import fsmc, fuzzy, sliding_mode, tvc
from shaketable.sim import loop
from shaketable.sim import faults
x = np.zeros(30)
simulate(SimpleNamespace(x_m=x, v_m_s=x, a_m_s2=x), load_config(), controller="pid",
         estimator="none")
print(json.dumps({name: len(f.signatures) for name, f in {
    "fsmc_step": fsmc.fsmc_step, "fis_eval": fuzzy.fis_eval, "smc_step": sliding_mode.smc_step,
    "tvc_step": tvc.tvc_step, "apply_faults": faults.apply_faults,
    "nees_known_states": loop.nees_known_states, "advance": loop.advance}.items()}))
"""


@pytest.mark.slow
def test_a_run_without_filter_or_faults_compiles_neither(tmp_path) -> None:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))  # empty: everything compiles here
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                         text=True, check=True)
    compiled = json.loads(out.stdout.strip().splitlines()[-1])
    assert compiled.pop("advance") == 1
    # the controller is chosen at run time: every controller's kernel is in the loop
    assert all(compiled.pop(name) == 1 for name in ("fsmc_step", "fis_eval", "smc_step",
                                                    "tvc_step"))
    assert compiled == {"apply_faults": 0, "nees_known_states": 0}
