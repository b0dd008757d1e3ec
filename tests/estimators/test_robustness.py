"""Multi-rate, delay, dropouts, glitches, NaN, covariance repair, the EST.NONE contract."""

import numpy as np
import pytest
from est_sim import make_scenario, run_filter

from shaketable.estimators import (
    EST,
    EstimatorModelParams,
    RobustParams,
    default_q,
    default_r,
    estimate_step,
    make_estimator,
)
from shaketable.estimators.bundles import Measurement
from shaketable.estimators.fault_detection import FaultDetectionParams

MODEL = EstimatorModelParams()
Q, R = default_q(), default_r()
L_M = MODEL.m_per_rad


@pytest.fixture(scope="module")
def scenario():
    return make_scenario(MODEL, Q, R, 20000, seed=7)


def _pos_err(run, sc):
    return run.FB[:, 0] - L_M * sc.X[:, 3]


def test_camera_delay_is_compensated():
    """Camera only (encoder off): the frame's age used against the history beats ignoring it."""
    sc = make_scenario(MODEL, Q, R, 15000, seed=8)
    mask = sc.MASK.copy()
    mask[:, 0] = 0.0
    good = run_filter(make_estimator("ukf", MODEL, Q, R), sc, MASK=mask)
    sc_naive = make_scenario(MODEL, Q, R, 15000, seed=8)
    sc_naive.AGE[:] = 0.0  # same data, delay ignored
    naive = run_filter(make_estimator("ukf", MODEL, Q, R), sc_naive, MASK=mask)
    tail = slice(5000, None)
    e_good = np.sqrt(np.mean(_pos_err(good, sc)[tail] ** 2))
    e_naive = np.sqrt(np.mean(_pos_err(naive, sc)[tail] ** 2))
    assert e_good < 0.5 * e_naive, (e_good, e_naive)


def test_camera_dropout_does_not_diverge(scenario):
    sc = scenario
    mask = sc.MASK.copy()
    mask[5000:12000, 1] = 0.0  # 7 s without camera frames
    for name in ["aekf", "aukf"]:
        run = run_filter(make_estimator(name, MODEL, Q, R), sc, MASK=mask)
        err = _pos_err(run, sc)
        assert np.all(np.isfinite(run.X))
        assert np.max(np.abs(err[2000:])) < 20e-6, name  # encoder carries the position
        assert run.USED[12000:, 1].sum() > 100  # the camera is used again afterwards


def test_encoder_dropout_with_camera_and_accelerometer_only(scenario):
    sc = scenario
    mask = sc.MASK.copy()
    mask[8000:11000, 0] = 0.0  # 3 s without the encoder
    run = run_filter(make_estimator("aukf", MODEL, Q, R), sc, MASK=mask)
    err = _pos_err(run, sc)
    assert np.max(np.abs(err[8000:11000])) < 1e-3  # within the camera's few tenths of a mm
    assert np.max(np.abs(err[12000:])) < 20e-6  # and back to encoder precision


@pytest.mark.parametrize("gate", [100.0, 0.0])
def test_encoder_glitch_does_not_diverge(scenario, gate):
    sc = scenario
    Y = sc.Y.copy()
    Y[10000:10004, 0] += np.array([5e-3, -8e-3, 2e-2, 5e-3])  # wild samples
    # The innovation gate alone (the channel fault detector would isolate the encoder instead;
    # tests/estimators/test_fault_detection.py).
    est = make_estimator("aukf", MODEL, Q, R, robust=RobustParams(gate_nis=gate),
                         detection=FaultDetectionParams(enabled=False))
    run = run_filter(est, sc, Y=Y)
    err = _pos_err(run, sc)
    assert np.all(np.isfinite(run.X)) and np.all(np.isfinite(run.P))
    assert np.max(np.abs(err[11000:])) < 20e-6  # recovered a second later
    if gate > 0:
        assert est.diagnostics()["gate_rejects"] >= 4
        assert np.max(np.abs(err[9000:])) < 20e-6  # never pulled off at all
    else:
        assert est.diagnostics()["gate_rejects"] == 0


@pytest.mark.parametrize("name", ["ekf", "ukf", "aekf", "aukf"])
def test_covariance_stays_spd(scenario, name):
    run = run_filter(make_estimator(name, MODEL, Q / 10, R * 10), scenario)
    for P in run.P[::500]:
        assert np.array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0


@pytest.mark.parametrize("name", ["ekf", "aukf"])
def test_nan_measurement_is_skipped(scenario, name):
    sc = scenario
    n = 3000
    Y = sc.Y[:n].copy()
    Y[1000:1010, 0] = np.nan  # flagged present, but NaN
    Y[1500, 2] = np.inf
    ref_mask = sc.MASK[:n].copy()
    ref_mask[1000:1010, 0] = 0.0
    ref_mask[1500, 2] = 0.0
    a = make_estimator(name, MODEL, Q, R)
    b = make_estimator(name, MODEL, Q, R)
    for k in range(n):
        a.step(sc.U[k], Y[k], sc.MASK[k], sc.AGE[k])
        b.step(sc.U[k], np.nan_to_num(Y[k]), ref_mask[k], sc.AGE[k])
    assert a.diagnostics()["nan_skips"] == 11
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.P, b.P)


def test_nan_input_and_stale_sample():
    est = make_estimator("ukf", MODEL, Q, R)
    fb = est.step([np.nan, np.nan, 0.0], [0.0, 1e-3, 0.0], [1, 1, 1], [0, 0.5, 0])
    assert np.all(np.isfinite(fb)) and np.all(np.isfinite(est.P))
    assert est.diagnostics()["stale_skips"] == 1  # 0.5 s is older than the history


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_broken_covariance_is_repaired_and_counted(name):
    est = make_estimator(name, MODEL, Q, R)
    est.P[:] = np.diag([0.1, 0.1, 0.01, 1.0, -0.01])  # not positive definite
    est.P[0, 1] = est.P[1, 0] = 0.5
    n = estimate_step(est.kind, est.arrays(), np.zeros(3),
                      Measurement(np.zeros(3), np.array([1.0, 0, 1]), np.zeros(3)), est.fb)
    assert n >= 1 and est.repairs == n
    assert np.linalg.eigvalsh(est.P).min() > 0 and np.all(np.isfinite(est.x))


def test_est_none_leaves_everything_alone():
    est = make_estimator("none", MODEL, Q, R)
    before = [a.copy() for a in est.arrays()]
    fb = np.full(5, 7.0)
    n = estimate_step(EST.NONE, est.arrays(), np.ones(3),
                      Measurement(np.ones(3), np.ones(3), np.zeros(3)), fb)
    assert n == 0
    assert np.all(fb == 7.0)
    for a, b in zip(before, est.arrays(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_feedback_is_computed_from_the_estimate():
    est = make_estimator("ekf", MODEL, Q, R, x0=[0.1, 1.5, 10.0, 2.0, 0.05])
    fb = est.step([0.0, 20.0, 1.5], [0.0, 0.0, 0.0], [0, 0, 0], [0, 0, 0])
    x = est.x
    a = L_M * (1.5 * 8 * 0.1827 * x[1] - MODEL.viscous_n_m_s * x[2] - x[4]) / MODEL.inertia_kg_m2
    np.testing.assert_allclose(fb, [L_M * x[3], L_M * x[2], a, x[4], 1.0], rtol=1e-12)
