"""Statistical behaviour: consistency with the true Q, R; adaptation of R and Q (eqs. 41-63)."""

import numpy as np
import pytest
from est_sim import make_scenario, run_filter
from scipy.stats import chi2

from shaketable.estimators import EstimatorModelParams, default_q, default_r, make_estimator

MODEL = EstimatorModelParams()
R_TRUE = default_r()
# A well-modelled plant: the sensors' noise dominates each channel's innovation variance, so
# that R is identifiable from innovations at all (docs/estimation.md, "Identifiability").
Q_WELL = np.array([1e-6, 1e-7, 1e-6, 1e-14, 1e-7])


@pytest.fixture(scope="module")
def consistency_scenario():
    return make_scenario(MODEL, default_q(), R_TRUE, 20000, seed=3)


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_nees_nis_inside_chi_square_bounds(name, consistency_scenario):
    sc = consistency_scenario
    est = make_estimator(name, MODEL, default_q(), R_TRUE)
    run = run_filter(est, sc)
    assert run.repairs == 0
    # NEES on samples 100 ms apart (nearly independent), after a 2 s transient
    ks = np.arange(2000, len(sc.U), 100)
    err = run.X[ks] - sc.X[ks]
    nees = np.array([e @ np.linalg.solve(P, e) for e, P in zip(err, run.P[ks], strict=True)])
    n = len(ks)
    lo, hi = chi2.ppf([0.0005, 0.9995], 5 * n) / n
    assert lo < nees.mean() < hi, (nees.mean(), lo, hi)
    # NIS of each channel (1 dof), encoder and accelerometer every 100 ms, every camera frame
    for c, stride in [(0, 100), (1, 1), (2, 100)]:
        used = np.flatnonzero(run.USED[2000:, c] > 0.5)[::stride] + 2000
        nis = run.E[used, c] ** 2 / run.S[used, c]
        m = len(used)
        lo, hi = chi2.ppf([0.0005, 0.9995], m) / m
        assert lo < nis.mean() < hi, (c, nis.mean(), lo, hi)


@pytest.fixture(scope="module")
def adaptation_runs():
    n = 30000
    sc = make_scenario(MODEL, Q_WELL, R_TRUE, n, seed=2)
    runs = {}
    for name in ["ukf", "aukf", "aekf"]:
        est = make_estimator(name, MODEL, Q_WELL / 10, R_TRUE * 10)
        runs[name] = run_filter(est, sc)
    return sc, runs


@pytest.mark.parametrize("name", ["aekf", "aukf"])
def test_adapted_r_ends_within_factor_two(name, adaptation_runs):
    """Started from R ten times too large and Q ten times too small (the paper's advice)."""
    _, runs = adaptation_runs
    run = runs[name]
    r_end = run.R[-5000:].mean(axis=0)  # the last 5 s
    ratio = r_end / R_TRUE
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    assert np.all(run.R[0] > 5 * R_TRUE)  # it really started far away
    assert run.repairs == 0


def test_aukf_error_ends_below_fixed_ukf(adaptation_runs):
    sc, runs = adaptation_runs
    tail = slice(-10000, None)

    def rms(run):
        err = run.FB[tail, :2] - np.c_[MODEL.m_per_rad * sc.X[tail, 3],
                                        MODEL.m_per_rad * sc.X[tail, 2]]
        return np.sqrt((err**2).mean(axis=0))

    a, f = rms(runs["aukf"]), rms(runs["ukf"])
    assert np.all(a < f), (a, f)  # position and velocity


def test_adaptive_r_follows_a_step_in_accelerometer_noise():
    n = 30000
    r = np.tile(R_TRUE, (n + 1, 1))
    r[n // 2 :, 2] *= 9.0  # noise std x3 at t = 15 s (e.g. drive EMI switching on)
    sc = make_scenario(MODEL, Q_WELL, r, n, seed=4)
    run = run_filter(make_estimator("aukf", MODEL, Q_WELL, R_TRUE), sc)
    before = run.R[n // 2 - 5000 : n // 2, 2].mean() / R_TRUE[2]
    after = run.R[-5000:, 2].mean() / (9.0 * R_TRUE[2])
    assert 0.5 < before < 2.0, before
    assert 0.5 < after < 2.0, after
    fixed = run_filter(make_estimator("ukf", MODEL, Q_WELL, R_TRUE), sc)
    assert fixed.R[-1, 2] == R_TRUE[2]  # the fixed filter does not move
