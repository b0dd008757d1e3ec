"""Unscented Kalman filter kernel (eqs. 37-40), multi-rate, delay-compensated, optionally
adaptive (AUKF: eqs. 41-63 with the statistical linearisation H = Pxy^T P^-1)."""

from __future__ import annotations

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.adaptive import adapt
from shaketable.estimators.common import (
    apply_update,
    finish_step,
    gate_channels,
    resolve_input,
    select_channels,
)
from shaketable.estimators.linalg import cholesky_solve, repair_spd
from shaketable.estimators.model import accel_m_s2, rk4_step
from shaketable.estimators.sigma_points import merwe_weights, sigma_points


@njit(cache=True)
def ukf_step(
    p: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    aux: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    mask: np.ndarray,
    age: np.ndarray,
    adaptive: bool,
) -> int:
    """One predict + update of the (A)UKF in place on x, P (and Q, R when adaptive).

    Returns the number of covariance repairs made (failed Cholesky factorisations of P, the
    predicted P or the innovation covariance, each repaired by symmetrising and jitter).
    """
    n = lo.N_X
    ns = lo.N_SIGMA
    repairs = 0
    x_old = x.copy()
    P_old = P.copy()
    uu = np.empty(lo.N_U)
    resolve_input(aux, u, uu)
    Wm = np.empty(ns)
    Wc = np.empty(ns)
    spread = merwe_weights(p, Wm, Wc)
    jitter = p[lo.P_JITTER_REL]

    # ---- sigma points of the posterior (eq. 38), through the RK4 model
    Lf = np.empty((n, n))
    repairs += repair_spd(P, Lf, n, jitter)
    chi = np.empty((ns, n))
    sigma_points(x, Lf, spread, chi)
    xs = np.empty(n)
    out = np.empty(n)
    for i in range(ns):
        for j in range(n):
            xs[j] = chi[i, j]
        rk4_step(p, xs, uu, out)
        for j in range(n):
            chi[i, j] = out[j]
    # ---- predicted mean and covariance (eq. 39)
    xp = np.zeros(n)
    for i in range(ns):
        for j in range(n):
            xp[j] += Wm[i] * chi[i, j]
    Pp = np.zeros((n, n))
    d = np.empty(n)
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
    Lp = np.empty((n, n))
    repairs += repair_spd(Pp, Lp, n, jitter)
    sigma_points(xp, Lp, spread, chi)

    # ---- predicted measurements (eq. 39): [l theta, l theta, l dw/dt] at each point
    lm = p[lo.P_L_M_PER_RAD]
    Y = np.empty((ns, lo.N_Y))
    for i in range(ns):
        for j in range(n):
            xs[j] = chi[i, j]
        Y[i, 0] = lm * xs[3]
        Y[i, 1] = Y[i, 0]
        Y[i, 2] = accel_m_s2(p, xs)
    yhat = np.zeros(lo.N_Y)
    for i in range(ns):
        for c in range(lo.N_Y):
            yhat[c] += Wm[i] * Y[i, c]

    idx = np.empty(3, dtype=np.int64)
    e = np.empty(3)
    m = select_channels(p, aux, y, mask, age, yhat, idx, e)

    # ---- Pyy and Pxy of the channels present (eq. 40; weights W^c, see docs/estimation.md)
    S = np.zeros((3, 3))
    PHt = np.zeros((n, 3))
    dy = np.empty(3)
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
        S[a, a] += R[idx[a]]
    Hsel = np.zeros((3, n))  # filled below for the adaptation only
    m = gate_channels(p, aux, m, idx, e, S, PHt, Hsel)

    # ---- update: K = Pxy Pyy^-1, x = xp + K e, P = Pp - K Pyy K^T (eq. 40)
    repairs += apply_update(p, xp, Pp, x, P, R, m, idx, e, S, PHt, Hsel, False)
    Lc = np.empty((n, n))
    repairs += repair_spd(P, Lc, n, jitter)  # P - K Pyy K^T can lose definiteness by rounding

    if adaptive and m > 0:
        # statistical linearisation H = Pxy^T Pp^-1 (Pp symmetric: H^T = Pp^-1 Pxy)
        Ht = np.empty((n, 3))
        cholesky_solve(Lp, PHt, Ht, n, m)
        for a in range(m):
            for j in range(n):
                Hsel[a, j] = Ht[j, a]
        adapt(p, aux, Q, R, m, idx, e, S, Hsel)

    repairs += finish_step(p, aux, x, P, x_old, P_old, Q)
    aux[lo.A_REPAIRS] += repairs
    return repairs
