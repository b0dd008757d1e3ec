"""The loop split at the rig boundary reproduces the loop before the split (stored runs)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from shaketable.experiment.config import load_config
from shaketable.experiment.runner import simulate

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden_loop_v1.npz"
CASES = [("pid", "none", False, 0), ("fsmc", "aukf", True, 3), ("smc", "ekf", False, 1)]


@pytest.mark.parametrize(("controller", "estimator", "structure", "seed"), CASES)
def test_split_loop_reproduces_the_stored_run(controller, estimator, structure, seed):
    """tools/record_golden_loop.py recorded these on the single-function loop (ideal twin)."""
    data = np.load(GOLDEN)
    key = f"{controller}_{estimator}_{int(structure)}_{seed}"
    x, v, a = data[f"{key}/ref"]
    # the stored runs fed the filter's load estimate forward, as the paper's scheme does
    r = simulate(SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=a), load_config(), twin="ideal",
                 controller=controller, estimator=estimator, structure=structure, seed=seed,
                 load_feedback="filter")
    for name in ("x_m", "v_m_s", "iq_a", "torque_cmd_n_m", "acc_meas_m_s2", "cam_x_m",
                 "x_hat_m", "v_hat_m_s", "r_acc"):
        want = data[f"{key}/{name}"]
        np.testing.assert_allclose(r[name], want, rtol=1e-9, atol=1e-12 * np.nanmax(np.abs(want)),
                                   equal_nan=True, err_msg=name)
