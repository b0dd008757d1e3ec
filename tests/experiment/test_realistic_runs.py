"""The realistic twin in the loop: determinism, plant draws, limit switches, what it costs."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.metrics.tracking import rmse
from shaketable.sim.config import load_config
from shaketable.sim.runner import simulate


def _sine(amplitude_m=0.01, f_hz=1.0, duration_s=2.0):
    t = np.arange(0.0, duration_s, 1e-3)
    x = amplitude_m * np.clip(t / 0.5, 0, 1) * np.sin(2 * np.pi * f_hz * t)
    v = np.gradient(x, 1e-3)
    return SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=np.gradient(v, 1e-3))


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def test_same_seeds_same_run_and_the_plant_seed_changes_the_plant(cfg):
    ref = _sine(duration_s=1.0)
    a = simulate(ref, cfg, seed=4, estimator="ekf")
    b = simulate(ref, cfg, seed=4, estimator="ekf")
    for name in ("x_m", "acc_meas_m_s2", "cam_x_m", "torque_cmd_n_m", "x_hat_m"):
        np.testing.assert_array_equal(a[name], b[name])
    assert a.meta["twin"] == "realistic" and a.meta["plant_seed"] is None
    c = simulate(ref, cfg, seed=4, estimator="ekf", plant_seed=1)
    assert c.meta["plant_seed"] == 1
    assert not np.array_equal(a["x_m"], c["x_m"])
    d = simulate(ref, cfg, seed=4, estimator="ekf", plant_seed=1)
    np.testing.assert_array_equal(c["x_m"], d["x_m"])


def test_realistic_twin_is_harder_than_the_ideal_one(cfg):
    ref = _sine(duration_s=2.0)
    ideal = simulate(ref, cfg, twin="ideal")
    real = simulate(ref, cfg, twin="realistic")
    e_ideal = rmse(ideal["a_m_s2"], ideal["a_ref_m_s2"])
    e_real = rmse(real["a_m_s2"], real["a_ref_m_s2"])
    assert e_real > 2 * e_ideal
    # The command computed at k reaches the drive one period later: iq_ref lags the command.
    kt = cfg.model.torque_constant_n_m_per_a
    lagged = real["torque_cmd_n_m"][:-1] / kt
    np.testing.assert_allclose(real["iq_ref_a"][1:], lagged, rtol=1e-12, atol=1e-12)


def test_limit_switches_on_the_realistic_twin(cfg):
    t = np.arange(0.0, 4.0, 1e-3)
    x = 0.12 * np.clip(t / 3.0, 0, 1)
    ref = SimpleNamespace(x_m=x, v_m_s=np.gradient(x, 1e-3), a_m_s2=np.zeros_like(x))
    r = simulate(ref, cfg)
    assert "limit switch" in r.meta["safety_stop"] and r.meta["partial"]
    assert 0.089 < abs(r["x_m"][-1]) < 0.0905


def test_unknown_twin_is_refused(cfg):
    with pytest.raises(ConfigError, match="twin 'rigid'"):
        simulate(_sine(duration_s=0.1), cfg, twin="rigid")
