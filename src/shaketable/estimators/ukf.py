"""Unscented Kalman filter kernel (eqs. 37-40), multi-rate, delay-compensated, optionally
adaptive (AUKF: eqs. 41-63 with the statistical linearisation H = Pxy^T P^-1)."""

from __future__ import annotations

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.adaptive import adapt
from shaketable.estimators.bundles import FilterArrays, Gaussian, Innovation, Measurement
from shaketable.estimators.common import (
    N_UPDATE_WORK,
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
from shaketable.slots import Layout, Slot

# The UKF's one allocation per step, (UKF_WORK.n, N_SIGMA, N_X): an N_SIGMA x N_X matrix per
# slot along the first axis (a covariance uses its first N_X rows); the first holds the step's
# vectors, one per row.
UKF_WORK = Layout("", [
    Slot("VEC", 1, "", "the step's vectors (UKF_VECTORS)"),
    Slot("P_OLD", 1, "", "the covariance before the step (a rollback's)"),
    Slot("WEIGHTS", 1, "", "column 0: the mean weights W^m, column 1: the covariance's W^c"),
    Slot("L", 1, "", "the posterior's Cholesky factor, later the updated covariance's repair"),
    Slot("CHI", 1, "", "the sigma points (eq. 38)"),
    Slot("RK", 1, "", "RK4 scratch, later the statistical linearisation H^T"),
    Slot("PP", 1, "", "the predicted covariance (eq. 39)"),
    Slot("LP", 1, "", "its Cholesky factor"),
    Slot("Y", 1, "", "the predicted channels at each point (eq. 39)"),
    Slot("S", 1, "", "Pyy (eq. 40)"),
    Slot("PHT", 1, "", "Pxy (eq. 40)"),
    Slot("HSEL", 1, "", "the statistical linearisation's rows (the adaptation's H)"),
    Slot("UPDATE", N_UPDATE_WORK, "", "apply_update's scratch (common.UPDATE_WORK)"),
])
UKF_VECTORS = Layout("", [
    Slot("X_OLD", 1, "", "the state before the step"),
    Slot("U", 1, "", "the input the model takes (its first N_U entries)"),
    Slot("XS", 1, "", "one sigma point"),
    Slot("OUT", 1, "", "its image through the RK4 model"),
    Slot("XP", 1, "", "the predicted mean (eq. 39)"),
    Slot("D", 1, "", "a point's deviation from it"),
    Slot("YHAT", 1, "", "the predicted channels (the first N_YS)"),
    Slot("E", 1, "", "the innovations (the first N_YS)"),
    Slot("DY", 1, "", "a point's deviation from yhat"),
    Slot("GQ", 1, "", "the adaptation's scratch"),
])
UW, UV = UKF_WORK.index("UkfWork"), UKF_VECTORS.index("UkfVectors")
N_UKF_WORK = UKF_WORK.n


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
    W = np.empty((N_UKF_WORK, ns, n))
    ib = np.empty(2 * lo.N_YS, dtype=np.int64)
    idx = ib[:lo.N_YS]
    keep = ib[lo.N_YS:]
    x_old = W[UW.VEC, UV.X_OLD]
    P_old = W[UW.P_OLD, :n, :]
    for i in range(n):
        x_old[i] = x[i]
        for j in range(n):
            P_old[i, j] = P[i, j]
    uu = W[UW.VEC, UV.U, :lo.N_U]
    resolve_input(p, aux, u, uu)
    hold_currents(p, x, P, uu)
    Wm = W[UW.WEIGHTS, :, 0]
    Wc = W[UW.WEIGHTS, :, 1]
    spread = merwe_weights(p, Wm, Wc)
    jitter = p[lo.P_JITTER_REL]

    # ---- sigma points of the posterior (eq. 38), through the RK4 model
    Lf = W[UW.L, :n, :]
    repairs += repair_spd(P, Lf, n, jitter)
    chi = W[UW.CHI]
    sigma_points(x, Lf, spread, chi)
    xs = W[UW.VEC, UV.XS]
    out = W[UW.VEC, UV.OUT]
    rk_work = W[UW.RK, :n, :]
    for i in range(ns):
        for j in range(n):
            xs[j] = chi[i, j]
        rk4_step_w(p, xs, uu, out, rk_work)
        for j in range(n):
            chi[i, j] = out[j]
    # ---- predicted mean and covariance (eq. 39)
    xp = W[UW.VEC, UV.XP]
    xp[:] = 0.0
    for i in range(ns):
        for j in range(n):
            xp[j] += Wm[i] * chi[i, j]
    Pp = W[UW.PP, :n, :]
    Pp[:, :] = 0.0
    d = W[UW.VEC, UV.D]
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
    Lp = W[UW.LP, :n, :]
    repairs += repair_spd(Pp, Lp, n, jitter)
    sigma_points(xp, Lp, spread, chi)

    # ---- predicted measurements (eq. 39): [l theta, l theta, l dw/dt, l theta] at each point
    # (the last the shaft encoder's standby, standby.py)
    lm = p[lo.P_L_M_PER_RAD]
    Y = W[UW.Y, :, :lo.N_YS]
    for i in range(ns):
        for j in range(n):
            xs[j] = chi[i, j]
        Y[i, lo.CH_ENCODER] = lm * xs[lo.X_THETA]
        Y[i, lo.CH_CAMERA] = Y[i, lo.CH_ENCODER]
        Y[i, lo.CH_ACCEL] = accel_m_s2(p, xs)
        Y[i, lo.CH_SHAFT] = Y[i, lo.CH_ENCODER]
    yhat = W[UW.VEC, UV.YHAT, :lo.N_YS]
    yhat[:] = 0.0
    for i in range(ns):
        for c in range(lo.N_YS):
            yhat[c] += Wm[i] * Y[i, c]

    e = W[UW.VEC, UV.E, :lo.N_YS]
    m = select_channels(p, aux, meas, yhat, idx, e)

    # ---- Pyy and Pxy of the channels present (eq. 40; weights W^c, see docs/estimation.md)
    S = W[UW.S, :lo.N_YS, :lo.N_YS]
    S[:, :] = 0.0
    PHt = W[UW.PHT, :n, :lo.N_YS]
    PHt[:, :] = 0.0
    dy = W[UW.VEC, UV.DY, :lo.N_YS]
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
    Hsel = W[UW.HSEL, :lo.N_YS, :]  # filled below for the adaptation only
    Hsel[:, :] = 0.0
    inn = Innovation(idx, e, S, PHt, Hsel)
    m = gate_channels(p, aux, m, inn, keep, meas.y)

    # ---- update: K = Pxy Pyy^-1, x = xp + K e, P = Pp - K Pyy K^T (eq. 40)
    repairs += apply_update(p, Gaussian(xp, Pp), Gaussian(x, P), R, m, inn, False,
                            W[UW.UPDATE:UW.UPDATE + N_UPDATE_WORK, :n, :n])
    Lc = W[UW.L, :n, :]
    repairs += repair_spd(P, Lc, n, jitter)  # P - K Pyy K^T can lose definiteness by rounding

    if adaptive and m > 0:
        # statistical linearisation H = Pxy^T Pp^-1 (Pp symmetric: H^T = Pp^-1 Pxy)
        Ht = W[UW.RK, :n, :3]
        cholesky_solve(Lp, PHt, Ht, n, m)
        for a in range(m):
            for j in range(n):
                Hsel[a, j] = Ht[j, a]
        adapt(p, aux, Q, R, m, inn, W[UW.VEC, UV.GQ])

    inflate_on_isolation(p, aux, P)
    repairs += finish_step(p, aux, x, P, x_old, P_old, Q)
    aux[lo.A_REPAIRS] += repairs
    return repairs
