"""The estimators' model: parameters from the table TOML, RK4 and its Jacobian, h and H."""

import math

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.estimators import EstimatorModelParams, make_estimator
from shaketable.estimators.model import (
    default_table,
    measure,
    measure_jacobian,
    rk4_step,
    rk4_step_jacobian,
)


def test_from_table_toml_reflected_inertia():
    m = EstimatorModelParams.from_table_toml(default_table())
    l = 0.020 / (2 * math.pi)
    assert m.m_per_rad == pytest.approx(l)
    assert m.moving_mass_kg == pytest.approx(26.75)
    assert m.inertia_kg_m2 == pytest.approx(8.05512e-4 + 26.75 * l**2 / 0.9)
    assert 0.000577 < m.inertia_kg_m2 < 0.001421  # Table 2's J range
    assert m.pole_pairs == 8 and m.flux_wb == 0.1827 and m.resistance_ohm == 0.9585


def test_from_table_toml_missing_key_and_bad_values():
    t = default_table()
    del t["screw"]["lead_m"]
    with pytest.raises(ConfigError, match="lead_m"):
        EstimatorModelParams.from_table_toml(t)
    with pytest.raises(ConfigError, match="ld_h"):
        EstimatorModelParams(ld_h=-1.0)
    with pytest.raises(ConfigError, match="pole_pairs"):
        EstimatorModelParams(pole_pairs=0)


def _x_u():
    return np.array([0.3, 2.0, 25.0, 1.3, 0.2]), np.array([5.0, 40.0, 2.0])


@pytest.mark.parametrize("lq_h", [0.00525, 0.008])
def test_rk4_jacobian_matches_finite_differences(lq_h):
    p = EstimatorModelParams(lq_h=lq_h).to_array()
    x, u = _x_u()
    out = np.empty(5)
    F = np.empty((5, 5))
    rk4_step_jacobian(p, x, u, out, F)
    ref = np.empty(5)
    rk4_step(p, x, u, ref)
    np.testing.assert_allclose(out, ref, rtol=1e-13, atol=1e-15)
    Ffd = np.empty((5, 5))
    for j in range(5):
        h = 1e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        a, b = np.empty(5), np.empty(5)
        rk4_step(p, xp, u, a)
        rk4_step(p, xm, u, b)
        Ffd[:, j] = (a - b) / (2 * h)
    np.testing.assert_allclose(F, Ffd, rtol=1e-6, atol=1e-9)


def test_rk4_is_fourth_order():
    """Against 1000 sub-steps, halving the step (h/2 -> h/4) divides the error by >= 10."""
    p = EstimatorModelParams().to_array()
    x, u = _x_u()

    def run(nsub):
        pf = p.copy()
        pf[8] = p[8] / nsub
        xf = x.copy()
        out = np.empty(5)
        for _ in range(nsub):
            rk4_step(pf, xf, u, out)
            xf = out.copy()
        return xf

    ref = run(1000)
    e1 = np.abs(run(1) - ref)[:4]
    e2 = np.abs(run(2) - ref)[:4]
    e4 = np.abs(run(4) - ref)[:4]
    assert np.all(e2 / e4 > 10.0)  # asymptotically 16
    # with a 40 V step on the q axis (far harsher than in operation) still < 0.5 %
    assert np.all(e1 / (np.abs(ref[:4]) + 1e-9) < 5e-3)


def test_measurement_and_jacobian():
    m = EstimatorModelParams(lq_h=0.008)
    p = m.to_array()
    x, _ = _x_u()
    y = np.empty(3)
    measure(p, x, y)
    l = m.m_per_rad
    te = 1.5 * 8 * (0.1827 * x[1] + (m.ld_h - m.lq_h) * x[0] * x[1])
    assert y[0] == pytest.approx(l * x[3]) and y[1] == y[0]
    assert y[2] == pytest.approx(l * (te - m.viscous_n_m_s * x[2] - x[4]) / m.inertia_kg_m2)
    H = np.empty((3, 5))
    measure_jacobian(p, x, H)
    for j in range(5):
        h = 1e-3 * max(1.0, abs(x[j]))  # h is at most quadratic: central differences exact
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        a, b = np.empty(3), np.empty(3)
        measure(p, xp, a)
        measure(p, xm, b)
        np.testing.assert_allclose(H[:, j], (a - b) / (2 * h), rtol=1e-6, atol=1e-12)


def test_factory_rejects_bad_input():
    m = EstimatorModelParams()
    with pytest.raises(ConfigError, match="unknown"):
        make_estimator("kalman", m, np.ones(5), np.ones(3))
    with pytest.raises(ConfigError, match="shape"):
        make_estimator("ekf", m, np.ones(4), np.ones(3))
    with pytest.raises(ConfigError, match="> 0"):
        make_estimator("ekf", m, np.ones(5), np.array([1.0, -1.0, 1.0]))
    with pytest.raises(ConfigError, match="positive definite"):
        make_estimator("ekf", m, np.ones(5), np.ones(3), P0=-np.eye(5))
