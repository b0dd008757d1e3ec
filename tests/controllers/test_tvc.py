"""Three-variable control: the law, its gains, tracking on the test plant, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctrl_testplant import J_HAT, J_TRUE, L_M_PER_RAD, plant_params, quake_reference, simulate

from shaketable.controllers.dispatch import CTRL, control_step
from shaketable.controllers.factory import make_controller
from shaketable.controllers.tvc import TVCParams
from shaketable.errors import ConfigError
from shaketable.estimators.model import EstimatorModelParams


def _nrmse(y: np.ndarray, r: np.ndarray) -> float:
    return float(100.0 * np.sqrt(np.mean((y - r) ** 2)) / np.max(np.abs(r)))


def test_law_and_gains():
    p = TVCParams(accel_filter_hz=0.0)
    kx, kv, ka, ki = p.gains()
    m_hat = J_HAT / L_M_PER_RAD**2
    w = 2 * math.pi * 5.0
    assert ka == pytest.approx(0.5 * m_hat) and ki == 0.0
    assert kx == pytest.approx(1.5 * m_hat * w * w)
    assert kv == pytest.approx(2 * 1.5 * m_hat * w - 3.035e-4 / L_M_PER_RAD**2)
    ref, fb = np.array([0.01, 0.05, 2.0]), np.array([0.009, 0.045, 1.5, 0.3, 1.0])
    force = m_hat * 2.0 + 3.035e-4 / L_M_PER_RAD**2 * 0.05 + kx * 0.001 + kv * 0.005 + ka * 0.5
    assert control_step(CTRL.TVC, p.to_array(), p.initial_state(), ref, fb, 1e-3) == \
        pytest.approx(L_M_PER_RAD * force, rel=1e-12)  # fb[3] (a load estimate) is not used


@pytest.mark.parametrize("j_true", [0.64 * J_HAT, J_TRUE, 1.57 * J_HAT])
@pytest.mark.slow
def test_tracks_a_quake_over_table_2s_inertia_range(j_true):
    ref = quake_reference(5.0)
    pp = plant_params(j=j_true, coulomb_n=15.0, viscous_n_s_m=40.0, current_lag_s=3e-4)
    noise = np.random.default_rng(0).standard_normal(ref.shape[0])
    kind, p, s0, _ = make_controller("tvc")
    x, v, _, u, _ = simulate(kind, p, s0, ref, pp, True, noise, 100.0, 0.0098, 0.0196, False)
    assert np.all(np.isfinite(u))
    assert _nrmse(x, ref[:, 0]) < 1.5
    assert _nrmse(v, ref[:, 1]) < 4.0


def test_acceleration_feedback_reduces_the_inertia_error():
    # With J 57 % above J_hat, adding acceleration feedback (effective mass M_hat + k_a) cuts
    # the velocity error: the classical reason for TVC's acceleration loop.
    ref = quake_reference(5.0)
    pp = plant_params(j=1.57 * J_HAT)
    noise = np.zeros(ref.shape[0])
    errs = []
    for ratio in (0.0, 0.5):
        kind, p, s0, _ = make_controller("tvc", accel_feedback_ratio=ratio)
        _, v, _, _, _ = simulate(kind, p, s0, ref, pp, False, noise, 100.0, 0.0, 0.0, False)
        errs.append(_nrmse(v, ref[:, 1]))
    assert errs[1] < 0.8 * errs[0]


def test_validation_and_factory():
    for kw, needle in (({"bandwidth_hz": 0.0}, "tvc.bandwidth_hz"),
                       ({"accel_feedback_ratio": 1.2}, "tvc.accel_feedback_ratio"),
                       ({"damping_ratio": -1.0}, "tvc.damping_ratio")):
        with pytest.raises(ConfigError, match=needle):
            TVCParams(**kw)
    with pytest.raises(ConfigError, match="unknown tvc parameter"):
        make_controller("tvc", gain=1.0)
    model = EstimatorModelParams(lead_m=0.01)
    kind, _, s0, params = make_controller("tvc", model, current_limit_a=5.0)
    assert kind == CTRL.TVC and params.lead_m == 0.01 and s0.shape == (2,)
    assert params.torque_limit_n_m == pytest.approx(model.torque_constant_n_m_per_a * 5.0)
