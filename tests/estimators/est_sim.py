"""Truth simulation for the estimator tests: the estimators' own model plus seeded noise.

The truth is x_{k+1} = RK4(x_k, u_k) + w_k, w_k ~ N(0, diag(q_true)) (exactly the filters'
model, so a filter with the true Q and R should be consistent), driven by a simple
state-feedback controller on the *true* state that makes the table follow a multi-sine, so
that the filters see motion, current and load changes. Measurements: encoder l theta_k + v,
camera l theta at (k - lag) + v every ``cam_every`` steps with age lag*dt, accelerometer
l dw/dt + v. Noise std may vary in time (``r_true`` may be (n, 3)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.bundles import FilterArrays, Measurement
from shaketable.estimators.dispatch import estimate_step
from shaketable.estimators.model import EstimatorModelParams, accel_m_s2, rk4_step


@njit(cache=True)
def _truth(p, x0, q_std, w_noise, n, amp_m, f_hz):
    l = p[lo.P_L_M_PER_RAD]
    J = p[lo.P_J_KG_M2]
    R = p[lo.P_R_OHM]
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    dt = p[lo.P_DT_S]
    kt = 1.5 * pp * lam
    wn = 2.0 * math.pi * 8.0
    wc = 2.0 * math.pi * 100.0
    X = np.empty((n + 1, 5))
    U = np.empty((n, 3))
    A = np.empty(n + 1)
    x = x0.copy()
    out = np.empty(5)
    u = np.zeros(3)
    for k in range(n):
        X[k] = x
        A[k] = accel_m_s2(p, x)
        t = k * dt
        xr = 0.0
        vr = 0.0
        ar = 0.0
        for j in range(amp_m.shape[0]):
            om = 2.0 * math.pi * f_hz[j]
            xr += amp_m[j] * math.sin(om * t)
            vr += amp_m[j] * om * math.cos(om * t)
            ar -= amp_m[j] * om * om * math.sin(om * t)
        pos = l * x[3]
        vel = l * x[2]
        acmd = ar + 2.0 * 0.7 * wn * (vr - vel) + wn * wn * (xr - pos)
        torque = J * acmd / l + p[lo.P_BETA_N_M_S] * x[2] + x[4]
        iq_ref = max(-10.0, min(10.0, torque / kt))
        u[0] = -pp * x[2] * Lq * x[1] + Ld * wc * (0.0 - x[0]) + R * x[0]
        u[1] = R * iq_ref + pp * x[2] * (Ld * x[0] + lam) + Lq * wc * (iq_ref - x[1])
        u[2] = iq_ref
        U[k] = u
        rk4_step(p, x, u, out)
        for i in range(5):
            x[i] = out[i] + q_std[i] * w_noise[k, i]
    X[n] = x
    A[n] = accel_m_s2(p, x)
    return X, U, A


@dataclass
class Scenario:
    X: np.ndarray  # true states at t_k, (n, 5) (the state each y_k describes)
    U: np.ndarray  # input applied over [t_{k-1}, t_k] (what estimate_step gets at k)
    Y: np.ndarray
    MASK: np.ndarray
    AGE: np.ndarray
    R_TRUE: np.ndarray  # (n, 3) variance of each sample's noise
    dt: float


def make_scenario(
    model: EstimatorModelParams,
    q_true: np.ndarray,
    r_true: np.ndarray,
    n: int,
    seed: int,
    cam_every: int = 33,
    cam_lag: int = 58,
    amp_m: tuple[float, ...] = (0.01, 0.003),
    f_hz: tuple[float, ...] = (1.0, 3.7),
) -> Scenario:
    """Simulate n steps. Step k: the filter predicts with U[k] and updates with Y[k]."""
    p = model.to_array()
    rng = np.random.default_rng(seed)
    w_noise = rng.standard_normal((n + 1, 5))
    v_noise = rng.standard_normal((n + 1, 3))
    X, U, A = _truth(p, np.zeros(5), np.sqrt(q_true), w_noise, n + 1,
                     np.array(amp_m), np.array(f_hz))
    r = np.broadcast_to(np.asarray(r_true, float), (n + 1, 3))
    l = model.m_per_rad
    Y = np.empty((n, 3))
    MASK = np.zeros((n, 3))
    AGE = np.zeros((n, 3))
    # filter step k (k >= 0) describes truth index k + 1 after predicting with U[k]
    for k in range(n):
        kt = k + 1
        Y[k, 0] = l * X[kt, 3] + math.sqrt(r[kt, 0]) * v_noise[kt, 0]
        Y[k, 2] = A[kt] + math.sqrt(r[kt, 2]) * v_noise[kt, 2]
        MASK[k, 0] = 1.0
        MASK[k, 2] = 1.0
        Y[k, 1] = math.nan
        if k % cam_every == cam_every - 1 and kt - cam_lag >= 0:
            Y[k, 1] = l * X[kt - cam_lag, 3] + math.sqrt(r[kt, 1]) * v_noise[kt, 1]
            MASK[k, 1] = 1.0
            AGE[k, 1] = cam_lag * model.dt_s
    return Scenario(X[1 : n + 1], U[:n], Y, MASK, AGE, np.array(r[1 : n + 1]), model.dt_s)


@njit(cache=True)
def _run(kind, p, x, P, Q, R, aux, U, Y, MASK, AGE):
    n = U.shape[0]
    XH = np.empty((n, 5))
    PH = np.empty((n, 5, 5))
    QH = np.empty((n, 5))
    RH = np.empty((n, 3))
    EH = np.empty((n, 3))
    SH = np.empty((n, 3))
    USED = np.empty((n, 3))
    FB = np.empty((n, 5))
    fb = np.zeros(5)
    repairs = 0
    f = FilterArrays(p, x, P, Q, R, aux)
    for k in range(n):
        repairs += estimate_step(kind, f, U[k], Measurement(Y[k], MASK[k], AGE[k]), fb)
        XH[k] = x
        PH[k] = P
        QH[k] = Q
        RH[k] = R
        FB[k] = fb
        for c in range(3):
            EH[k, c] = aux[lo.A_LAST_E + c]
            SH[k, c] = aux[lo.A_LAST_S + c]
            USED[k, c] = aux[lo.A_LAST_USED + c]
    return XH, PH, QH, RH, EH, SH, USED, FB, repairs


@dataclass
class Run:
    X: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    E: np.ndarray
    S: np.ndarray
    USED: np.ndarray
    FB: np.ndarray
    repairs: int


def run_filter(est, sc: Scenario, Y: np.ndarray | None = None, MASK=None) -> Run:
    """Run an EstimatorKernel over a scenario (compiled loop); returns the histories."""
    out = _run(est.kind, est.p, est.x, est.P, est.Q, est.R, est.aux, sc.U,
               sc.Y if Y is None else Y, sc.MASK if MASK is None else MASK, sc.AGE)
    return Run(*out)
