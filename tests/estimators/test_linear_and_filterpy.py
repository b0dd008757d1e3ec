"""The filters against references: a plain Kalman filter on a linear model, FilterPy's UKF."""

import numpy as np
import pytest
from est_sim import make_scenario, run_filter
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from shaketable.estimators import (
    EstimatorModelParams,
    RobustParams,
    UKFParams,
    default_q,
    default_r,
    make_estimator,
)
from shaketable.estimators.model import rk4_step

NO_GATE = RobustParams(gate_nis=0.0)


def _linear_matrices(m: EstimatorModelParams):
    """Phi, Gamma, H of the model without dq cross-coupling, written from the equations.

    With Ld = Lq and the p w L i terms off, the model is x' = A x + B u; one RK4 step of a
    linear system is exactly x+ = Phi x + Gamma u with the 4th-order Taylor polynomials.
    """
    R, L, pp, lam, J, beta = (m.resistance_ohm, m.ld_h, m.pole_pairs, m.flux_wb,
                              m.inertia_kg_m2, m.viscous_n_m_s)
    kt = 1.5 * pp * lam
    A = np.zeros((5, 5))
    A[0, 0] = -R / L
    A[1, 1] = -R / L
    A[1, 2] = -pp * lam / L
    A[2, 1] = kt / J
    A[2, 2] = -beta / J
    A[2, 4] = -1.0 / J
    A[3, 2] = 1.0
    B = np.zeros((5, 3))
    B[0, 0] = 1.0 / L
    B[1, 1] = 1.0 / L
    h = m.dt_s
    I = np.eye(5)
    hA = h * A
    Phi = I + hA + hA @ hA / 2 + hA @ hA @ hA / 6 + hA @ hA @ hA @ hA / 24
    Gam = h * (I + hA / 2 + hA @ hA / 6 + hA @ hA @ hA / 24) @ B
    l = m.m_per_rad
    H = np.array([[0, 0, 0, l, 0], [0, 0, 0, l, 0], [0, l * kt / J, -l * beta / J, 0, -l / J]])
    return Phi, Gam, H


def test_kf_ekf_ukf_agree_on_the_linear_model():
    m = EstimatorModelParams(dq_cross_coupling=False)
    q, r = default_q(), default_r()
    sc = make_scenario(m, q, r, 1500, seed=11, cam_lag=0)
    Phi, Gam, H = _linear_matrices(m)
    runs = {}
    for name, ukf in [("ekf", None), ("ukf", UKFParams()), ("ukf2", UKFParams(0.5, 2.0, -2.0))]:
        est = make_estimator(name[:3], m, q, r, ukf=ukf, robust=NO_GATE)
        x0, P0 = est.x.copy(), est.P.copy()
        runs[name] = run_filter(est, sc)
    # the plain Kalman filter
    x, P = x0, P0
    Qm, Rm = np.diag(q), np.diag(r)
    xs, Ps = [], []
    for k in range(len(sc.U)):
        x = Phi @ x + Gam @ sc.U[k]
        P = Phi @ P @ Phi.T + Qm
        sel = np.flatnonzero(sc.MASK[k] > 0.5)
        Hs = H[sel]
        S = Hs @ P @ Hs.T + Rm[np.ix_(sel, sel)]
        K = P @ Hs.T @ np.linalg.inv(S)
        x = x + K @ (sc.Y[k, sel] - Hs @ x)
        P = (np.eye(5) - K @ Hs) @ P
        P = 0.5 * (P + P.T)
        xs.append(x)
        Ps.append(P)
    xs, Ps = np.array(xs), np.array(Ps)
    scale_x = np.abs(xs).max(axis=0) + 1e-12
    for name, run in runs.items():
        np.testing.assert_allclose(run.X / scale_x, xs / scale_x, atol=1e-7, err_msg=name)
        d = np.sqrt(np.einsum("kii->ki", Ps))
        np.testing.assert_allclose(run.P / (d[:, :, None] * d[:, None, :]),
                                   Ps / (d[:, :, None] * d[:, None, :]), atol=1e-6,
                                   err_msg=name)


@pytest.mark.parametrize(("alpha", "beta", "kappa"), [(1.0, 2.0, 0.0), (0.5, 2.0, -2.0)])
def test_ukf_matches_filterpy_step_by_step(alpha, beta, kappa):
    """Same model (RK4 at 1 ms), points, Q, R; multi-rate updates with the channels present."""
    m = EstimatorModelParams(lq_h=0.007)  # Ld != Lq: the accelerometer channel is nonlinear
    q, r = default_q(), default_r()
    n = 400
    sc = make_scenario(m, q, r, n, seed=5, cam_every=7, cam_lag=0)
    est = make_estimator("ukf", m, q, r, ukf=UKFParams(alpha, beta, kappa), robust=NO_GATE)
    p = est.p
    l = m.m_per_rad

    def fx(x, dt, u):
        out = np.empty(5)
        rk4_step(p, np.ascontiguousarray(x, dtype=float), u, out)
        return out

    def hx_all(x):
        te = 1.5 * m.pole_pairs * (m.flux_wb * x[1] + (m.ld_h - m.lq_h) * x[0] * x[1])
        a = l * (te - m.viscous_n_m_s * x[2] - x[4]) / m.inertia_kg_m2
        return np.array([l * x[3], l * x[3], a])

    pts = MerweScaledSigmaPoints(5, alpha=alpha, beta=beta, kappa=kappa)
    f = UnscentedKalmanFilter(dim_x=5, dim_z=3, dt=m.dt_s, hx=hx_all, fx=fx, points=pts)
    f.x = est.x.copy()
    f.P = est.P.copy()
    f.Q = np.diag(q)
    for k in range(n):
        est.step(sc.U[k], sc.Y[k], sc.MASK[k], sc.AGE[k])
        f.predict(u=sc.U[k])
        sel = np.flatnonzero(sc.MASK[k] > 0.5)
        f.update(sc.Y[k, sel], R=np.diag(r[sel]), hx=lambda x, s=sel: hx_all(x)[s])
        sd = np.sqrt(np.diag(f.P))
        np.testing.assert_allclose(est.x / sd, f.x / sd, atol=1e-6, err_msg=f"step {k}")
        np.testing.assert_allclose(est.P / np.outer(sd, sd), f.P / np.outer(sd, sd),
                                   atol=1e-7, err_msg=f"step {k}")
