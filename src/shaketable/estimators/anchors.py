"""Comparison estimators ("anchors"): Sage-Husa and variational-Bayes adaptive Kalman filters.

Both run on the EKF of ekf.py (same RK4 model, exact discrete Jacobian F, analytic H at the
prediction, same multi-rate channel selection with delay compensation, innovation gate and
fault detection, same Joseph update), and differ only in how R (and Q, or the predicted
covariance) are adapted. Channels are fused only when their sample is fresh (mask set, value
finite), and each channel's noise statistics advance on that channel's own samples: the
30 frames/s camera on camera frames, encoder and accelerometer at 1 kHz. R is diagonal (the
channels are not sampled together, docs/estimation.md), so every matrix estimate of the
papers is used on its diagonal for R.

**Sage-Husa** (Sage and Husa 1969; the forgetting-factor form of e.g. Yang and Gao 2006):
with b in (0, 1) and d_k = (1 - b) / (1 - b^(k+1)), per channel c after its k-th sample

    R_c <- (1 - d_k) R_c + d_k (e_c^2 - (H P_{k|k-1} H^T)_cc)          (innovation form)

and, when that is not positive (it is a difference of two positive terms), the residual
("biased") form e'_c^2 + (H P_k H^T)_cc, e' = y - h(x_k) (linearised), which is positive; then
the same floor / ceiling as the other adaptive filters. Q (optional, ``adapt_q``):

    q_n <- (1 - d_k) q_n + d_k (K e e^T K^T + P_k - F P_{k-1} F^T)_nn,  F P F^T = P_{k|k-1} - Q

kept when not positive. The prior R0 counts as the first sample (k starts at 1), so one noisy
innovation does not replace it. R and Q are updated after the step's update and used from the
next step on (one step late at 1 kHz; the same order as adaptive.adapt).

**VB-AKF** (Huang, Zhang, Li, Wu, Chambers, "A novel adaptive Kalman filter with inaccurate
process and measurement noise covariance matrices", IEEE TAC 63(2) 594-601, 2018): the
predicted covariance P_{k|k-1} and R_k get inverse-Wishart priors, IW(P; t, T) with
t = n + tau + 1, T = tau P~_{k|k-1} (P~ the nominal F P F^T + Q), and IW(R; u, U) propagated
by the forgetting factor rho (u_{k|k-1} = rho (u - m - 1) + m + 1, U_{k|k-1} = rho U); the joint
posterior of (x, P_{k|k-1}, R) is approximated by a factorised one, found by N fixed-point
iterations (the paper's Table I):

    A = P^(i) + (x^(i) - x_{k|k-1})(x^(i) - x_{k|k-1})^T,   T^(i+1) = A + T,  t^(i+1) = t + 1
    B = (y - H x^(i))(y - H x^(i))^T + H P^(i) H^T,         U^(i+1) = B + U,  u^(i+1) = u + 1
    P~^(i+1) = E[P^-1]^-1 = T^(i+1) / (t^(i+1) - n - 1) = (A + tau P~) / (tau + 1)
    R~^(i+1) = E[R^-1]^-1 = U^(i+1) / (u^(i+1) - m - 1)
    K = P~ H^T (H P~ H^T + R~)^-1,  x^(i+1) = x_{k|k-1} + K e,  P^(i+1) = (I - K H) P~ (...)^T + ...

R diagonal: one inverse-Wishart of dimension m = 1 (an inverse-gamma) per channel, so the
factor is u - 2. Defaults: N = 10, tau = 3, rho = 1 - exp(-4), u_{0|0} = m + 2 = 3 and
U_{0|0} = R0 (so E[R] starts at R0), as in the paper's simulations. With tau and u_{0|0} very
large and rho = 1 the priors are exact and the filter is the EKF (tested).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.bundles import FilterArrays, Gaussian, Measurement
from shaketable.estimators.common import (
    N_UPDATE_WORK,
    apply_update,
    finish_step,
)
from shaketable.estimators.ekf import (
    EV,
    EW,
    N_EKF_WORK,
    ekf_innovation,
    ekf_predict_select,
    innovation_cov,
)
from shaketable.estimators.fault_detection import inflate_on_isolation
from shaketable.estimators.linalg import repair_spd
from shaketable.slots import Layout, Slot

# Each anchor's scratch: the EKF's (ekf.EKF_WORK), then its own 5 x 5 matrices.
SAGE_HUSA_WORK = Layout("", [
    Slot("HPH", 1, "", "row 0: (H Pp H^T)_aa of the selected channels"),
], start=N_EKF_WORK)
VB_WORK = Layout("", [
    Slot("PT", 1, "", "P~^(i+1)"),
    Slot("VEC", 1, "", "the iteration's vectors, one per row (VB_VECTORS)"),
], start=N_EKF_WORK)
VB_VECTORS = Layout("", [
    Slot("RT", 1, "", "R~^(i+1), indexed by channel as R"),
    Slot("U_PRED", 1, "", "u_{k|k-1} of the selected channels"),
    Slot("UU_PRED", 1, "", "U_{k|k-1} of the selected channels"),
    Slot("B", 1, "", "B of the selected channels"),
])
SHW, VBW = SAGE_HUSA_WORK.index("SageHusaWork"), VB_WORK.index("VbWork")
VBV = VB_VECTORS.index("VbVectors")
N_SAGE_HUSA_WORK, N_VB_WORK = SAGE_HUSA_WORK.end, VB_WORK.end
UPDATE_END = EW.UPDATE + N_UPDATE_WORK


@njit(cache=True)
def _hph(Hsel: np.ndarray, M: np.ndarray, a: int) -> float:
    """(H M H^T)_aa."""
    n = lo.N_X
    s = 0.0
    for i in range(n):
        for j in range(n):
            s += Hsel[a, i] * M[i, j] * Hsel[a, j]
    return s


@njit(cache=True)
def _residual(e: np.ndarray, Hsel: np.ndarray, x: np.ndarray, xp: np.ndarray, a: int) -> float:
    """y - h(x) linearised at the prediction: e_a - H_a (x - x_{k|k-1})."""
    s = e[a]
    for j in range(lo.N_X):
        s -= Hsel[a, j] * (x[j] - xp[j])
    return s


@njit(cache=True)
def sage_husa_step(f: FilterArrays, u: np.ndarray, meas: Measurement) -> int:
    """One predict + update of the Sage-Husa adaptive EKF in place (x, P, R, Q)."""
    p, x, P, Q, R, aux = f
    n = lo.N_X
    W = np.empty((N_SAGE_HUSA_WORK, 5, 5))
    ib = np.empty(2 * lo.N_YS, dtype=np.int64)  # up to N_YS candidates (standby.py)
    inn = ekf_innovation(W, ib[:lo.N_YS])
    m, repairs = ekf_predict_select(f, u, meas, W, inn, ib[lo.N_YS:])
    idx, e, S, Hsel = inn.idx, inn.e, inn.S, inn.Hsel
    xp = W[EW.VEC, EV.XP]
    Pp = W[EW.PP]
    # S is factorised (and possibly repaired) in apply_update: keep H Pp H^T now
    hph = W[SHW.HPH, 0, :3]
    for a in range(m):
        hph[a] = S[a, a] - R[idx[a]]
    repairs += apply_update(p, Gaussian(xp, Pp), Gaussian(x, P), R, m, inn, True,
                            W[EW.UPDATE:UPDATE_END])
    repairs += repair_spd(P, W[EW.P_CHOL], n, p[lo.P_JITTER_REL])
    b = p[lo.P_SH_B]
    if m > 0 and p[lo.P_SH_ADAPT_R] != 0.0:
        for a in range(m):
            c = idx[a]
            k = aux[lo.A_SH_K + c] + 1.0  # the prior R0 is sample 0
            aux[lo.A_SH_K + c] = k
            d = (1.0 - b) / (1.0 - b ** (k + 1.0))
            r_new = (1.0 - d) * R[c] + d * (e[a] * e[a] - hph[a])  # innovation form
            if not r_new > p[lo.P_R_MIN + c]:
                # positivity safeguard: the residual form, positive by construction
                eps = _residual(e, Hsel, x, xp, a)
                r_new = (1.0 - d) * R[c] + d * (eps * eps + _hph(Hsel, P, a))
                aux[lo.A_SH_FALLBACK] += 1.0
            if r_new < p[lo.P_R_MIN + c]:
                r_new = p[lo.P_R_MIN + c]
            if r_new > p[lo.P_R_MAX + c]:
                r_new = p[lo.P_R_MAX + c]
            R[c] = r_new
            aux[lo.A_ADAPT_STEPS] += 1.0
    if m > 0 and p[lo.P_SH_ADAPT_Q] != 0.0:
        k = aux[lo.A_SH_KQ] + 1.0
        aux[lo.A_SH_KQ] = k
        d = (1.0 - b) / (1.0 - b ** (k + 1.0))
        for i in range(n):
            dxi = x[i] - xp[i]  # (K e)_i
            sample = dxi * dxi + P[i, i] - Pp[i, i] + Q[i]  # P_k - F P_{k-1} F^T + K e e^T K^T
            q_new = (1.0 - d) * Q[i] + d * sample
            if q_new > p[lo.P_Q_MIN + i]:  # else keep q (positivity safeguard)
                Q[i] = min(q_new, p[lo.P_Q_MAX + i])
    inflate_on_isolation(p, aux, P)
    repairs += finish_step(p, aux, x, P, W[EW.VEC, EV.X_OLD], W[EW.P_OLD], Q)
    aux[lo.A_REPAIRS] += repairs
    return repairs


@njit(cache=True)
def vb_akf_step(f: FilterArrays, u: np.ndarray, meas: Measurement) -> int:
    """One step of Huang et al.'s VB-AKF on the EKF linearisation, in place (x, P, R).

    R (3,) holds each channel's current E[R^-1]^-1 (used for the gate and the log); the
    inverse-Wishart parameters live in aux (A_VB_U, A_VB_UU).
    """
    p, x, P, Q, R, aux = f
    n = lo.N_X
    W = np.empty((N_VB_WORK, 5, 5))
    ib = np.empty(2 * lo.N_YS, dtype=np.int64)  # up to N_YS candidates (standby.py)
    inn = ekf_innovation(W, ib[:lo.N_YS])
    m, repairs = ekf_predict_select(f, u, meas, W, inn, ib[lo.N_YS:])
    idx, e, Hsel = inn.idx, inn.e, inn.Hsel
    xp = W[EW.VEC, EV.XP]
    Pp = W[EW.PP]  # the nominal P~_{k|k-1} = F P F^T + Q~
    post = Gaussian(x, P)
    if m == 0:
        repairs += apply_update(p, Gaussian(xp, Pp), post, R, 0, inn, True,
                                W[EW.UPDATE:UPDATE_END])
    else:
        tau = p[lo.P_VB_TAU]
        rho = p[lo.P_VB_RHO]
        iters = int(p[lo.P_VB_N])
        if iters < 1:
            iters = 1
        Pt = W[VBW.PT]  # P~^(i+1)
        Rt = W[VBW.VEC, VBV.RT, :3]  # R~^(i+1), indexed by channel as R
        u_pred = W[VBW.VEC, VBV.U_PRED, :3]
        U_pred = W[VBW.VEC, VBV.UU_PRED, :3]
        B = W[VBW.VEC, VBV.B, :3]
        for c in range(lo.N_Y):
            Rt[c] = R[c]
        for a in range(m):
            c = idx[a]
            u_pred[a] = rho * (aux[lo.A_VB_U + c] - 2.0) + 2.0  # time update of IW(R), m = 1
            U_pred[a] = rho * aux[lo.A_VB_UU + c]
        # iteration 0: x^(0) = x_{k|k-1}, P^(0) = P~_{k|k-1}
        for i in range(n):
            x[i] = xp[i]
            for j in range(n):
                P[i, j] = Pp[i, j]
        for _ in range(iters):
            # q(P_{k|k-1}): T^(i+1) / (t^(i+1) - n - 1) = (A + tau P~) / (tau + 1)
            for i in range(n):
                for j in range(n):
                    A = P[i, j] + (x[i] - xp[i]) * (x[j] - xp[j])
                    Pt[i, j] = (A + tau * Pp[i, j]) / (tau + 1.0)
            # q(R_k): U^(i+1) / (u^(i+1) - m - 1), per channel
            for a in range(m):
                eps = _residual(e, Hsel, x, xp, a)
                B[a] = eps * eps + _hph(Hsel, P, a)
                Rt[idx[a]] = (B[a] + U_pred[a]) / (u_pred[a] + 1.0 - 2.0)
            # q(x_k): the Kalman update with P~^(i+1), R~^(i+1) (the Joseph form)
            innovation_cov(p, Pt, Rt, m, inn)
            repairs += apply_update(p, Gaussian(xp, Pt), post, Rt, m, inn, True,
                                    W[EW.UPDATE:UPDATE_END])
        for a in range(m):
            c = idx[a]
            aux[lo.A_VB_U + c] = u_pred[a] + 1.0
            aux[lo.A_VB_UU + c] = U_pred[a] + B[a]
            R[c] = Rt[c]
            # NIS against what the filter finally believes (its own S of the last iteration)
            aux[lo.A_LAST_S + c] = _hph(Hsel, Pt, a) + Rt[c]
            aux[lo.A_ADAPT_STEPS] += 1.0
    repairs += repair_spd(P, W[EW.P_CHOL], n, p[lo.P_JITTER_REL])
    inflate_on_isolation(p, aux, P)
    repairs += finish_step(p, aux, x, P, W[EW.VEC, EV.X_OLD], W[EW.P_OLD], Q)
    aux[lo.A_REPAIRS] += repairs
    return repairs
