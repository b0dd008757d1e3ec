"""Extended Kalman filter kernel (eqs. 28-36), multi-rate, delay-compensated, optionally
adaptive (AEKF: eqs. 41-63 through :mod:`shaketable.estimators.adaptive`)."""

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
from shaketable.estimators.linalg import repair_spd, sandwich
from shaketable.estimators.model import hold_currents, measure, measure_jacobian, rk4_step_jacobian
from shaketable.estimators.standby import measurement_variance
from shaketable.slots import Layout, Slot

# The EKF's one allocation per step, (EKF_WORK.n, 5, 5): a 5 x 5 matrix per slot along the first
# axis (the anchors continue it, anchors.py); the first holds the step's vectors, one per row.
EKF_WORK = Layout("", [
    Slot("VEC", 1, "", "the step's vectors (EKF_VECTORS)"),
    Slot("P_OLD", 1, "", "the covariance before the step (a rollback's)"),
    Slot("F", 1, "", "the discrete Jacobian (eq. 35)"),
    Slot("PP", 1, "", "the predicted covariance (eq. 29)"),
    Slot("FP", 1, "", "scratch of F P F^T"),
    Slot("PP_CHOL", 1, "", "scratch of the predicted covariance's repair"),
    Slot("HF", 1, "", "rows 0 .. N_YS-1: H at the prediction (eq. 36); row N_YS: the "
         "adaptation's scratch"),
    Slot("HSEL", 1, "", "the selected channels' rows of H"),
    Slot("PHT", 1, "", "P H^T"),
    Slot("S", 1, "", "the innovation covariance (eq. 30)"),
    Slot("UPDATE", N_UPDATE_WORK, "", "apply_update's scratch (common.UPDATE_WORK)"),
    Slot("P_CHOL", 1, "", "scratch of the updated covariance's repair"),
])
EKF_VECTORS = Layout("", [
    Slot("X_OLD", 1, "", "the state before the step"),
    Slot("U", 1, "", "the input the model takes (its first N_U entries)"),
    Slot("XP", 1, "", "the predicted state"),
    Slot("YHAT", 1, "", "the predicted channels (the first N_YS)"),
    Slot("E", 1, "", "the innovations (the first N_YS)"),
])
EW, EV = EKF_WORK.index("EkfWork"), EKF_VECTORS.index("EkfVectors")
N_EKF_WORK = EKF_WORK.n


@njit(cache=True)
def ekf_step(f: FilterArrays, u: np.ndarray, meas: Measurement, adaptive: bool) -> int:
    """One predict + update of the (A)EKF in place on f.x, f.P (and f.Q, f.R when adaptive).

    Returns the number of covariance repairs made.
    """
    p, x, P, aux = f.p, f.x, f.P, f.aux
    n = lo.N_X
    # one allocation per step; every matrix below is a view into it
    W = np.empty((N_EKF_WORK, 5, 5))
    ib = np.empty(2 * lo.N_YS, dtype=np.int64)
    inn = ekf_innovation(W, ib[:lo.N_YS])
    m, repairs = ekf_predict_select(f, u, meas, W, inn, ib[lo.N_YS:])
    x_old, P_old = W[EW.VEC, EV.X_OLD], W[EW.P_OLD]
    xp, Pp = W[EW.VEC, EV.XP], W[EW.PP]

    # ---- update (eqs. 31, 33, 34)
    repairs += apply_update(p, Gaussian(xp, Pp), Gaussian(x, P), f.R, m, inn, True,
                            W[EW.UPDATE:EW.UPDATE + N_UPDATE_WORK])
    repairs += repair_spd(P, W[EW.P_CHOL], n, p[lo.P_JITTER_REL])

    if adaptive and m > 0:
        adapt(p, aux, f.Q, f.R, m, inn, W[EW.HF, lo.N_YS])

    inflate_on_isolation(p, aux, P)
    repairs += finish_step(p, aux, x, P, x_old, P_old, f.Q)
    aux[lo.A_REPAIRS] += repairs
    return repairs


@njit(cache=True)
def ekf_innovation(W: np.ndarray, idx: np.ndarray) -> Innovation:
    """The views of W (:data:`EKF_WORK`) the EKF's innovation lives in."""
    ys = lo.N_YS
    return Innovation(idx, W[EW.VEC, EV.E, :ys], W[EW.S, :ys, :ys], W[EW.PHT, :, :ys],
                      W[EW.HSEL, :ys, :])


@njit(cache=True)
def ekf_predict_select(f: FilterArrays, u: np.ndarray, meas: Measurement, W: np.ndarray,
                       inn: Innovation, keep: np.ndarray) -> tuple[int, int]:
    """The EKF's predict (eqs. 28-29, 35), predicted measurements (eqs. 32, 36), channel
    selection and gate, into the views of W (:data:`EKF_WORK`, shared by ekf_step and the
    anchors) and ``inn`` (:func:`ekf_innovation`). Returns (channels kept, repairs)."""
    p, x, P, aux = f.p, f.x, f.P, f.aux
    n = lo.N_X
    repairs = 0
    x_old = W[EW.VEC, EV.X_OLD]
    P_old = W[EW.P_OLD]
    for i in range(n):
        x_old[i] = x[i]
        for j in range(n):
            P_old[i, j] = P[i, j]
    uu = W[EW.VEC, EV.U, :lo.N_U]
    resolve_input(p, aux, u, uu)
    hold_currents(p, x, P, uu)
    xp = W[EW.VEC, EV.XP]
    F = W[EW.F]
    rk4_step_jacobian(p, x, uu, xp, F)  # eq. 28 by RK4, eq. 35
    Pp = W[EW.PP]
    sandwich(F, P, Pp, W[EW.FP], n)  # eq. 29
    for i in range(n):
        Pp[i, i] += f.Q[i]
    repairs += repair_spd(Pp, W[EW.PP_CHOL], n, p[lo.P_JITTER_REL])
    yhat = W[EW.VEC, EV.YHAT, :lo.N_YS]  # the three channels and the standby (standby.py)
    measure(p, xp, yhat)
    Hf = W[EW.HF, :lo.N_YS, :]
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
