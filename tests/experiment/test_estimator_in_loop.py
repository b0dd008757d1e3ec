"""The loop's compiled estimator (one family per compilation) is the library's estimator.

Replaying a closed-loop run's logged inputs through the Python-level ``EstimatorKernel.step``
(which calls the all-kinds ``estimate_step``) must reproduce the loop's estimate sample by
sample: the loop feeds the filter exactly what it logs, and the family dispatch changes nothing.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shaketable.sim.config import load_config
from shaketable.sim.runner import build_estimator, simulate


@pytest.mark.parametrize("name", ["ekf", "aukf"])
def test_loop_estimate_equals_library_replay(name):
    cfg = load_config()
    t = np.arange(0.0, 1.5, 1e-3)
    x = 0.01 * np.clip(t / 0.5, 0, 1) * np.sin(2 * np.pi * 1.5 * t)
    v = np.gradient(x, 1e-3)
    ref = SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=np.gradient(v, 1e-3))
    r = simulate(ref, cfg, controller="fsmc", estimator=name, seed=4)
    _, est = build_estimator(name, cfg)
    s = r.signals
    cam = s["cam_x_m"]
    assert np.isfinite(cam).sum() > 30
    iq_prev = 0.0
    for k in range(r.steps):
        has_cam = np.isfinite(cam[k])
        # vd_v, vq_v at k: the drive's average over the period ending at t_k; iq_ref at k-1.
        u = [s["vd_v"][k], s["vq_v"][k], iq_prev]
        fb = est.step(u=u, y=[s["enc_x_m"][k], cam[k], s["acc_meas_m_s2"][k]],
                      mask=[1.0, 1.0 if has_cam else 0.0, 1.0],
                      age=[0.0, s["cam_age_s"][k] if has_cam else 0.0, 0.0])
        assert fb[0] == pytest.approx(s["x_hat_m"][k], rel=1e-9, abs=1e-12), k
        assert fb[1] == pytest.approx(s["v_hat_m_s"][k], rel=1e-9, abs=1e-12), k
        iq_prev = s["iq_ref_a"][k]
