"""Pieces shared by the EKF and the UKF kernels: inputs, channel selection with delay
compensation, innovation gating, the gain and covariance update, history, feedback, rollback.

Multi-rate: only the channels whose ``mask`` is set and whose value is finite enter the
update (a NaN with the mask set is counted and skipped). Delay: a sample that describes the
instant ``t_k - age`` is compared with the filter's own estimate of that instant, read from a
ring buffer of past posterior estimates (``aux``), and the resulting innovation updates the
current state as if measured now (docs/estimation.md, "Delayed camera samples").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.bundles import Gaussian, Innovation, Measurement
from shaketable.estimators.fault_detection import observe_channel
from shaketable.estimators.linalg import cholesky_solve, repair_spd, symmetrize
from shaketable.estimators.model import accel_m_s2
from shaketable.estimators.standby import (
    measurement_variance,
    pair_test,
    record_camera,
    standby_wanted,
)
from shaketable.feedback import FB
from shaketable.slots import Layout, Slot

# apply_update's scratch, one matrix (>= 5 x 5) per slot along the first axis.
UPDATE_WORK = Layout("", [
    Slot("LS", 1, "", "the innovation covariance's Cholesky factor"),
    Slot("B", 1, "", "PHt^T, the right-hand side of the gain's solve"),
    Slot("KT", 1, "", "the gain, transposed"),
    Slot("IKH", 1, "", "I - K H (Joseph form)"),
    Slot("T", 1, "", "(I - K H) Pp (Joseph form)"),
])
UPW = UPDATE_WORK.index("UpdateWork")
N_UPDATE_WORK = UPDATE_WORK.n


@njit(cache=True)
def resolve_input(p: np.ndarray, aux: np.ndarray, u: np.ndarray, uu: np.ndarray) -> None:
    """uu = u if the inputs the model takes are finite (the voltages, or the measured current
    with ``P_INPUT_CURRENT``), else the last such input (zeros before the first)."""
    if p[lo.P_INPUT_CURRENT] != 0.0:
        ok = math.isfinite(u[lo.U_IQ_MEAS])
    else:
        ok = math.isfinite(u[lo.U_VD]) and math.isfinite(u[lo.U_VQ])
    if ok:
        for i in range(lo.N_U):
            uu[i] = u[i]
            aux[lo.A_LAST_U + i] = u[i]
        aux[lo.A_HAVE_U] = 1.0
    else:
        for i in range(lo.N_U):
            uu[i] = aux[lo.A_LAST_U + i] if aux[lo.A_HAVE_U] != 0.0 else 0.0


@njit(cache=True)
def _history_value(aux: np.ndarray, ch: int, lag: int, now: float) -> float:
    """Estimate of channel ch's quantity `lag` steps ago (lag 0: the current prediction)."""
    if lag == 0:
        return now
    head = int(aux[lo.A_HIST_HEAD])
    row = (head - lag) % lo.N_HIST
    col = 1 if ch == lo.CH_ACCEL else 0
    return aux[lo.A_HIST + 2 * row + col]


@njit(cache=True)
def select_channels(
    p: np.ndarray,
    aux: np.ndarray,
    meas: Measurement,
    yhat: np.ndarray,
    idx: np.ndarray,
    e: np.ndarray,
) -> int:
    """Channels present at this step and their innovations e_i (eq. 41); returns their count
    (at most N_Y + 1: the shaft encoder's standby comes last, standby.py).

    For a sample of age > 0 the innovation is formed against the estimate of the quantity at
    t_k - age, linearly interpolated in the history of posterior estimates (lag 0 is the
    current prediction yhat). A sample older than the history is skipped and counted.
    """
    y, mask, age = meas.y, meas.mask, meas.age
    dt = p[lo.P_DT_S]
    count = int(aux[lo.A_HIST_COUNT])
    pair_test(p, aux, y, mask)  # may isolate the linear encoder before its sample is used
    m = 0
    for i in range(lo.N_Y):
        aux[lo.A_LAST_USED + i] = 0.0
        aux[lo.A_LAST_E + i] = math.nan
        if mask[i] == 0.0:
            continue
        if not math.isfinite(y[i]):
            aux[lo.A_NAN_SKIPS] += 1.0
            continue
        a = age[i]
        if not math.isfinite(a) or a < 0.0:
            a = 0.0
        lag = a / dt
        if lag < 1e-9:
            ref = yhat[i]
        else:
            j = math.floor(lag)
            frac = lag - j
            if j + 1 > count:
                aux[lo.A_STALE_SKIPS] += 1.0
                continue
            v0 = _history_value(aux, i, j, yhat[i])
            v1 = _history_value(aux, i, j + 1, yhat[i])
            ref = (1.0 - frac) * v0 + frac * v1
        if i == lo.CH_CAMERA:
            record_camera(p, aux, y[i], lag)  # the referee of the encoder pair (standby.py)
        idx[m] = i
        e[m] = y[i] - ref
        m += 1
    if standby_wanted(p, aux, y, mask):
        # the shaft encoder is read at t_k: no delay to compensate
        idx[m] = lo.CH_SHAFT
        e[m] = y[lo.CH_SHAFT] - yhat[lo.CH_SHAFT]
        m += 1
    return m


@njit(cache=True)
def gate_channels(
    p: np.ndarray,
    aux: np.ndarray,
    m: int,
    inn: Innovation,
    keep: np.ndarray,
    y: np.ndarray,
) -> int:
    """Drop channels whose normalised innovation e_i^2 / S_ii exceeds the gate, and channels
    the fault detector isolates (fault_detection.py); compact.

    A channel rejected ``P_GATE_RELEASE`` times in a row is accepted again, so that a filter
    whose R or P became too small cannot lock itself out of a sensor for good. Records the
    innovation and S_ii of every candidate channel in aux (for NIS diagnostics).
    """
    idx, e, S, PHt, Hsel = inn.idx, inn.e, inn.S, inn.PHt, inn.Hsel
    gate = p[lo.P_GATE]
    release = p[lo.P_GATE_RELEASE]
    k = 0
    for a in range(m):
        c = idx[a]
        s = S[a, a]
        if c == lo.CH_SHAFT:
            # the standby, last of the candidates (standby.py): not when the linear encoder
            # was taken back at this step; no detector, a count of gate rejections of its own
            if aux[lo.A_LAST_USED + lo.CH_ENCODER] != 0.0:
                continue
            rejects = lo.A_SB_CONSEC
        else:
            aux[lo.A_LAST_E + c] = e[a]
            aux[lo.A_LAST_S + c] = s
            if observe_channel(p, aux, c, e[a], s, y[c], y[c] - e[a]):
                continue
            rejects = lo.A_CONSEC_REJ + c
        if gate > 0.0 and e[a] * e[a] > gate * s and aux[rejects] < release:
            aux[rejects] += 1.0
            aux[lo.A_GATE_REJECTS] += 1.0
            continue
        aux[rejects] = 0.0
        if c == lo.CH_SHAFT:
            aux[lo.A_SB_STEPS] += 1.0
        else:
            aux[lo.A_LAST_USED + c] = 1.0
        keep[k] = a
        k += 1
    if k == m:
        return m
    for b in range(k):
        a = keep[b]
        idx[b] = idx[a]
        e[b] = e[a]
        for j in range(lo.N_X):
            PHt[j, b] = PHt[j, a]
            Hsel[b, j] = Hsel[a, j]
    for b in range(k):
        for c in range(k):
            S[b, c] = S[keep[b], keep[c]]
    return k


@njit(cache=True)
def apply_update(
    p: np.ndarray,
    prior: Gaussian,
    post: Gaussian,
    R: np.ndarray,
    m: int,
    inn: Innovation,
    joseph: bool,
    work: np.ndarray,
) -> int:
    """The update of ``prior`` (xp, Pp) into ``post`` (x, P) with the m channels of ``inn``:
    x = xp + K e (eq. 33), K = PHt S^-1 (eq. 31 without its stray F; UKF: Pxy Pyy^-1).

    ``joseph``: EKF, P = (I - K H) Pp (I - K H)^T + K R K^T (eq. 34 in Joseph form, which
    stays symmetric positive semi-definite under rounding); else the UKF form
    P = Pp - K S K^T (eq. 40). work: scratch (N_UPDATE_WORK, >= 5, >= 5). Returns the number
    of covariance repairs.
    """
    xp, Pp, x, P = prior.x, prior.P, post.x, post.P
    idx, e, S, PHt, Hsel = inn.idx, inn.e, inn.S, inn.PHt, inn.Hsel
    n = lo.N_X
    repairs = 0
    if m == 0:
        for i in range(n):
            x[i] = xp[i]
            for j in range(n):
                P[i, j] = Pp[i, j]
        return 0
    Ls = work[UPW.LS, :3, :3]
    repairs += repair_spd(S, Ls, m, p[lo.P_JITTER_REL])
    # K^T = S^-1 PHt^T  (S symmetric)
    B = work[UPW.B, :3, :n]
    for a in range(m):
        for j in range(n):
            B[a, j] = PHt[j, a]
    Kt = work[UPW.KT, :3, :n]
    cholesky_solve(Ls, B, Kt, m, n)
    for i in range(n):
        s = xp[i]
        for a in range(m):
            s += Kt[a, i] * e[a]
        x[i] = s
    if joseph:
        IKH = work[UPW.IKH, :n, :n]
        for i in range(n):
            for j in range(n):
                s = 1.0 if i == j else 0.0
                for a in range(m):
                    s -= Kt[a, i] * Hsel[a, j]
                IKH[i, j] = s
        T = work[UPW.T, :n, :n]
        for i in range(n):
            for j in range(n):
                s = 0.0
                for t in range(n):
                    s += IKH[i, t] * Pp[t, j]
                T[i, j] = s
        for i in range(n):
            for j in range(i, n):
                s = 0.0
                for t in range(n):
                    s += T[i, t] * IKH[j, t]
                for a in range(m):
                    s += Kt[a, i] * measurement_variance(p, R, idx[a]) * Kt[a, j]
                P[i, j] = s
                P[j, i] = s
    else:
        # K S K^T = PHt S^-1 PHt^T = PHt Kt
        for i in range(n):
            for j in range(i, n):
                s = Pp[i, j]
                for a in range(m):
                    s -= PHt[i, a] * Kt[a, j]
                P[i, j] = s
        for i in range(n):
            for j in range(i + 1, n):
                P[j, i] = P[i, j]
    symmetrize(P, n)
    return repairs


@njit(cache=True)
def push_history(p: np.ndarray, aux: np.ndarray, x: np.ndarray) -> None:
    head = int(aux[lo.A_HIST_HEAD])
    aux[lo.A_HIST + 2 * head] = p[lo.P_L_M_PER_RAD] * x[lo.X_THETA]
    aux[lo.A_HIST + 2 * head + 1] = accel_m_s2(p, x)
    aux[lo.A_HIST_HEAD] = float((head + 1) % lo.N_HIST)
    if aux[lo.A_HIST_COUNT] < lo.N_HIST:
        aux[lo.A_HIST_COUNT] += 1.0


@njit(cache=True)
def write_feedback(p: np.ndarray, x: np.ndarray, fb: np.ndarray) -> None:
    """The feedback (:data:`~shaketable.feedback.FEEDBACK`) from the estimate."""
    lm = p[lo.P_L_M_PER_RAD]
    fb[FB.X] = lm * x[lo.X_THETA]
    fb[FB.V] = lm * x[lo.X_W]
    fb[FB.A] = accel_m_s2(p, x)
    fb[FB.T_LOAD] = x[lo.X_T_LOAD]
    fb[FB.HAS_LOAD] = 1.0


@njit(cache=True)
def state_is_finite(x: np.ndarray, P: np.ndarray) -> bool:
    for i in range(lo.N_X):
        if not math.isfinite(x[i]):
            return False
        for j in range(lo.N_X):
            if not math.isfinite(P[i, j]):
                return False
    return True


@njit(cache=True)
def finish_step(
    p: np.ndarray,
    aux: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    x_old: np.ndarray,
    P_old: np.ndarray,
    Q: np.ndarray,
) -> int:
    """Guard against a non-finite result (roll back and inflate), record history, count.

    Returns the number of repairs made here (1 on a rollback).
    """
    repairs = 0
    if not state_is_finite(x, P):
        # Should not happen; if it does, never hand NaN to the controller: keep the previous
        # estimate, grow its covariance by Q (a pure prediction without the model) and count.
        for i in range(lo.N_X):
            x[i] = x_old[i]
            for j in range(lo.N_X):
                P[i, j] = P_old[i, j]
            P[i, i] += Q[i]
        aux[lo.A_FAILED_STEPS] += 1.0
        repairs += 1
    push_history(p, aux, x)
    aux[lo.A_STEP] += 1.0
    aux[lo.A_REPAIRS] += 0.0  # the caller adds the step's total
    return repairs
