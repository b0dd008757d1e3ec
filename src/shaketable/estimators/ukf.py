"""Unscented Kalman filter kernel (eqs. 37-40), multi-rate, delay-compensated, optionally
adaptive (AUKF: eqs. 41-63 with the statistical linearisation H = Pxy^T P^-1)."""

from __future__ import annotations

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.adaptive import adapt
from shaketable.estimators.bundles import FilterArrays, Gaussian, Innovation, Measurement
from shaketable.estimators.common import (
    apply_update,
    finish_step,
    gate_channels,
    resolve_input,
    select_channels,
)
from shaketable.estimators.fault_detection import inflate_on_isolation
from shaketable.estimators.linalg import cholesky_solve, repair_spd
from shaketable.estimators.model import accel_m_s2, hold_currents, rk4_step_w
from shaketable.estimators.sigma_points import merwe_weights, sigma_points
from shaketable.estimators.standby import measurement_variance


@njit(cache=True)
def ukf_step(f: FilterArrays, u: np.ndarray, meas: Measurement, adaptive: bool) -> int:
    """One predict + update of the (A)UKF in place on f.x, f.P (and f.Q, f.R when adaptive).

    Returns the number of covariance repairs made (failed Cholesky factorisations of P, the
    predicted P or the innovation covariance, each repaired by symmetrising and jitter).
    """
    p, x, P, Q, R, aux = f
    n = lo.N_X
    ns = lo.N_SIGMA
    repairs = 0
    # one allocation per step; every array below is a view into it
    W = np.empty((17, ns, n))
    ib = np.empty(8, dtype=np.int64)
    idx = ib[0:4]
    keep = ib[4:8]
    x_old = W[0, 0]
    P_old = W[1, :n, :]
    for i in range(n):
        x_old[i] = x[i]
        for j in range(n):
            P_old[i, j] = P[i, j]
    uu = W[0, 1, :3]
    resolve_input(p, aux, u, uu)
    hold_currents(p, x, P, uu)
    Wm = W[2, :, 0]
    Wc = W[2, :, 1]
    spread = merwe_weights(p, Wm, Wc)
    jitter = p[lo.P_JITTER_REL]

    # ---- sigma points of the posterior (eq. 38), through the RK4 model
    Lf = W[3, :n, :]
    repairs += repair_spd(P, Lf, n, jitter)
    chi = W[4]
    sigma_points(x, Lf, spread, chi)
    xs = W[0, 2]
    out = W[0, 3]
    rk_work = W[5, :n, :]
    for i in range(ns):
        for j in range(n):
            xs[j] = chi[i, j]
        rk4_step_w(p, xs, uu, out, rk_work)
        for j in range(n):
            chi[i, j] = out[j]
    # ---- predicted mean and covariance (eq. 39)
    xp = W[0, 4]
    xp[:] = 0.0
    for i in range(ns):
        for j in range(n):
            xp[j] += Wm[i] * chi[i, j]
    Pp = W[6, :n, :]
    Pp[:, :] = 0.0
    d = W[0, 5]
    for i in range(ns):
        for j in range(n):
            d[j] = chi[i, j] - xp[j]
        w = Wc[i]
        for j in range(n):
            for k in range(j, n):
                Pp[j, k] += w * d[j] * d[k]
    for j in range(n):
        for k in range(j + 1, n):
            Pp[k, j] = Pp[j, k]
        Pp[j, j] += Q[j]
    # redraw the points from (xp, Pp) so that Q reaches the measurement statistics (as FilterPy)
    Lp = W[7, :n, :]
    repairs += repair_spd(Pp, Lp, n, jitter)
    sigma_points(xp, Lp, spread, chi)

    # ---- predicted measurements (eq. 39): [l theta, l theta, l dw/dt, l theta] at each point
    # (the last the shaft encoder's standby, standby.py)
    lm = p[lo.P_L_M_PER_RAD]
    Y = W[8, :, :4]
    for i in range(ns):
        for j in range(n):
            xs[j] = chi[i, j]
        Y[i, 0] = lm * xs[3]
        Y[i, 1] = Y[i, 0]
        Y[i, 2] = accel_m_s2(p, xs)
        Y[i, 3] = Y[i, 0]
    yhat = W[0, 6, :4]
    yhat[:] = 0.0
    for i in range(ns):
        for c in range(lo.N_YS):
            yhat[c] += Wm[i] * Y[i, c]

    e = W[0, 7, :4]
    m = select_channels(p, aux, meas, yhat, idx, e)

    # ---- Pyy and Pxy of the channels present (eq. 40; weights W^c, see docs/estimation.md)
    S = W[9, :4, :4]
    S[:, :] = 0.0
    PHt = W[10, :n, :4]
    PHt[:, :] = 0.0
    dy = W[0, 8, :4]
    for i in range(ns):
        w = Wc[i]
        for a in range(m):
            dy[a] = Y[i, idx[a]] - yhat[idx[a]]
        for a in range(m):
            for b in range(m):
                S[a, b] += w * dy[a] * dy[b]
            for j in range(n):
                PHt[j, a] += w * (chi[i, j] - xp[j]) * dy[a]
    for a in range(m):
        S[a, a] += measurement_variance(p, R, idx[a])
    Hsel = W[11, :4, :]  # filled below for the adaptation only
    Hsel[:, :] = 0.0
    inn = Innovation(idx, e, S, PHt, Hsel)
    m = gate_channels(p, aux, m, inn, keep, meas.y)

    # ---- update: K = Pxy Pyy^-1, x = xp + K e, P = Pp - K Pyy K^T (eq. 40)
    repairs += apply_update(p, Gaussian(xp, Pp), Gaussian(x, P), R, m, inn, False,
                            W[12:17, :n, :n])
    Lc = W[3, :n, :]
    repairs += repair_spd(P, Lc, n, jitter)  # P - K Pyy K^T can lose definiteness by rounding

    if adaptive and m > 0:
        # statistical linearisation H = Pxy^T Pp^-1 (Pp symmetric: H^T = Pp^-1 Pxy)
        Ht = W[5, :n, :3]
        cholesky_solve(Lp, PHt, Ht, n, m)
        for a in range(m):
            for j in range(n):
                Hsel[a, j] = Ht[j, a]
        adapt(p, aux, Q, R, m, inn, W[0, 9])

    inflate_on_isolation(p, aux, P)
    repairs += finish_step(p, aux, x, P, x_old, P_old, Q)
    aux[lo.A_REPAIRS] += repairs
    return repairs
