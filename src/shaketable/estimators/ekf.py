"""Extended Kalman filter kernel (eqs. 28-36), multi-rate, delay-compensated, optionally
adaptive (AEKF: eqs. 41-63 through :mod:`shaketable.estimators.adaptive`)."""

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
from shaketable.estimators.linalg import repair_spd, sandwich
from shaketable.estimators.model import hold_currents, measure, measure_jacobian, rk4_step_jacobian
from shaketable.estimators.standby import measurement_variance


@njit(cache=True)
def ekf_step(f: FilterArrays, u: np.ndarray, meas: Measurement, adaptive: bool) -> int:
    """One predict + update of the (A)EKF in place on f.x, f.P (and f.Q, f.R when adaptive).

    Returns the number of covariance repairs made.
    """
    p, x, P, aux = f.p, f.x, f.P, f.aux
    n = lo.N_X
    # one allocation per step; every matrix below is a view into it
    W = np.empty((16, 5, 5))
    ib = np.empty(8, dtype=np.int64)
    inn = ekf_innovation(W, ib[0:4])
    m, repairs = ekf_predict_select(f, u, meas, W, inn, ib[4:8])
    x_old, P_old, xp, Pp = W[0, 0], W[1], W[0, 2], W[3]

    # ---- update (eqs. 31, 33, 34)
    repairs += apply_update(p, Gaussian(xp, Pp), Gaussian(x, P), f.R, m, inn, True, W[10:15])
    Lc = W[15]
    repairs += repair_spd(P, Lc, n, p[lo.P_JITTER_REL])

    if adaptive and m > 0:
        adapt(p, aux, f.Q, f.R, m, inn, W[6, 4])

    inflate_on_isolation(p, aux, P)
    repairs += finish_step(p, aux, x, P, x_old, P_old, f.Q)
    aux[lo.A_REPAIRS] += repairs
    return repairs


@njit(cache=True)
def ekf_innovation(W: np.ndarray, idx: np.ndarray) -> Innovation:
    """The views of W the EKF's innovation lives in: W[0,4] e, W[9] S, W[8] PHt, W[7] Hsel."""
    return Innovation(idx, W[0, 4, :4], W[9, :4, :4], W[8, :, :4], W[7, :4, :])


@njit(cache=True)
def ekf_predict_select(f: FilterArrays, u: np.ndarray, meas: Measurement, W: np.ndarray,
                       inn: Innovation, keep: np.ndarray) -> tuple[int, int]:
    """The EKF's predict (eqs. 28-29, 35), predicted measurements (eqs. 32, 36), channel
    selection and gate, into the views of W (shared by ekf_step and the anchors):
    W[0,0] x_old, W[1] P_old, W[0,2] xp, W[2] F, W[3] Pp, and ``inn`` (:func:`ekf_innovation`).
    Returns (channels kept, repairs)."""
    p, x, P, aux = f.p, f.x, f.P, f.aux
    n = lo.N_X
    repairs = 0
    x_old = W[0, 0]
    P_old = W[1]
    for i in range(n):
        x_old[i] = x[i]
        for j in range(n):
            P_old[i, j] = P[i, j]
    uu = W[0, 1, :3]
    resolve_input(p, aux, u, uu)
    hold_currents(p, x, P, uu)
    xp = W[0, 2]
    F = W[2]
    rk4_step_jacobian(p, x, uu, xp, F)  # eq. 28 by RK4, eq. 35
    Pp = W[3]
    sandwich(F, P, Pp, W[4], n)  # eq. 29
    for i in range(n):
        Pp[i, i] += f.Q[i]
    repairs += repair_spd(Pp, W[5], n, p[lo.P_JITTER_REL])
    yhat = W[0, 3, :4]  # the three channels and the standby (standby.py)
    measure(p, xp, yhat)
    Hf = W[6, :4, :]
    measure_jacobian(p, xp, Hf)  # eq. 36 at the prediction
    m = select_channels(p, aux, meas, yhat, inn.idx, inn.e)
    for a in range(m):
        for j in range(n):
            inn.Hsel[a, j] = Hf[inn.idx[a], j]
    innovation_cov(p, Pp, f.R, m, inn)
    m = gate_channels(p, aux, m, inn, keep, meas.y)
    return m, repairs


@njit(cache=True)
def innovation_cov(p: np.ndarray, Pp: np.ndarray, R: np.ndarray, m: int,
                   inn: Innovation) -> None:
    """inn.PHt = Pp H^T, inn.S = H Pp H^T + R (eq. 30) for the m selected channels."""
    idx, S, PHt, Hsel = inn.idx, inn.S, inn.PHt, inn.Hsel
    n = lo.N_X
    for i in range(n):
        for a in range(m):
            s = 0.0
            for t in range(n):
                s += Pp[i, t] * Hsel[a, t]
            PHt[i, a] = s
    for a in range(m):
        for b in range(m):
            s = 0.0
            for t in range(n):
                s += Hsel[a, t] * PHt[t, b]
            S[a, b] = s
        S[a, a] += measurement_variance(p, R, idx[a])
