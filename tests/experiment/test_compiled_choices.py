"""A run compiles the code of its own choices only: its controller, no fault injection without
faults, no consistency figures without a filter; and the compile-time selections compute what
the run-time dispatch computes."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from shaketable.controllers.dispatch import (
    CTRL_FSMC,
    CTRL_PID,
    CTRL_SMC,
    CTRL_SMC_SIGN,
    CTRL_TVC,
    control_step,
    controller_arrays,
)
from shaketable.controllers.factory import make_controller
from shaketable.sensors.faults import FaultArrays, NoFaults, fault_arrays, parse_fault

NAMES = {CTRL_PID: "pid", CTRL_SMC: "smc", CTRL_SMC_SIGN: "smc-sign", CTRL_FSMC: "fsmc",
         CTRL_TVC: "tvc"}


@pytest.mark.parametrize("kind", list(NAMES))
def test_the_compile_time_choice_is_the_run_time_dispatch(kind: int) -> None:
    from numba import njit

    from shaketable.controllers.dispatch import controller_command

    @njit
    def command(ctrl, ref, fb):
        return controller_command(ctrl, ref, fb, 1e-3)

    k, p, s0, _ = make_controller(NAMES[kind], None)
    assert k == kind
    rng = np.random.default_rng(kind)
    s1, s2 = s0.copy(), s0.copy()
    for _ in range(50):
        ref = rng.normal(0.0, [0.01, 0.1, 1.0])
        fb = np.append(rng.normal(0.0, [0.01, 0.1, 1.0, 0.1]), 1.0)
        assert command(controller_arrays(kind, p, s1), ref, fb) == \
            control_step(kind, p, s2, ref, fb, 1e-3)
    np.testing.assert_array_equal(s1, s2)


def test_a_run_without_faults_gets_no_fault_arrays_class() -> None:
    from shaketable.experiment.config import load_config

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
from shaketable.experiment.config import load_config
from shaketable.experiment.runner import simulate
from shaketable.controllers import fsmc, fuzzy, sliding_mode, tvc
from shaketable.experiment import loop
from shaketable.sensors import faults
x = np.zeros(30)
simulate(SimpleNamespace(x_m=x, v_m_s=x, a_m_s2=x), load_config(), controller="pid",
         estimator="none")
print(json.dumps({name: len(f.signatures) for name, f in {
    "fsmc_step": fsmc.fsmc_step, "fis_eval": fuzzy.fis_eval, "smc_step": sliding_mode.smc_step,
    "tvc_step": tvc.tvc_step, "apply_faults": faults.apply_faults,
    "nees_known_states": loop.nees_known_states, "advance": loop.advance}.items()}))
"""


def test_a_pid_run_without_filter_or_faults_compiles_none_of_the_others(tmp_path) -> None:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))  # empty: everything compiles here
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                         text=True, check=True)
    compiled = json.loads(out.stdout.strip().splitlines()[-1])
    assert compiled.pop("advance") == 1
    assert compiled == dict.fromkeys(compiled, 0)
