"""The paper's steepest-descent adaptation of Q and R (eqs. 41-63), shared by AEKF and AUKF.

One piece, called by both filters after their update with what they have in common: the
channels used at this step, their innovations e_i (eq. 41), the predicted innovation
variances S_ii (eq. 30 / Pyy of eq. 40) and a measurement sensitivity H (EKF: the Jacobian of
eq. 36; UKF: the statistical linearisation H = Pxy^T P^-1, P the predicted covariance).

Per channel statistics. Each channel keeps its own window of its own last M_i squared
innovations (eq. 42); the windowed variance C_i is compared with S_ii only when the channel
has a sample, so the 30 frames/s camera adapts on camera frames while the encoder and the
accelerometer adapt at 1 kHz. Cross-channel terms of C are not formed (the channels are not
sampled together), so the cost is the diagonal part of eq. 43, weighted per channel:

    J = 1/2 sum_i ((S_ii - C_i) / S_ii)^2        (S_ii in the weight held fixed at this step)

whose gradients are the paper's (eqs. 54-59) divided by S_ii^2:

    dJ/dr_m = (S_mm - C_m) / S_mm^2,   dJ/dq_n = sum_i H_in^2 (S_ii - C_i) / S_ii^2.

The weighting makes the step independent of each channel's units (the raw gradients of the
encoder, m^2 ~ 1e-12, and of the accelerometer, (m/s^2)^2 ~ 1e-4, differ by 8 decades).
Steepest descent on (lambda, mu) of r = |lambda r + mu| (eqs. 45-47, 50-51, 60-61) and
q = |lambda q + mu| (eqs. 44, 48-49, 52-53, 62-63), with (lambda, mu) re-linearised at
(1, 0) before each step, eta for mu scaled by r^2 (so mu keeps variance units):

    lambda = 1 - eta dJ/dr * r,   mu = -eta r^2 dJ/dr,   r <- |lambda r + mu|
           = r (1 - 2 eta (r / S) (S - C) / S)

i.e. a relative step proportional to the channel's share r/S of its innovation variance times
its relative mismatch; the same for q with share H_in^2 q_n / S_ii. Each step is bounded to
|ln(r_new / r)| <= max_log_step, and r, q are kept in [floor, ceiling] (positivity: the
paper's |.|, plus a floor so that a variance never reaches 0).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.bundles import Innovation


@njit(cache=True)
def window_push(p: np.ndarray, aux: np.ndarray, ch: int, e2: float) -> bool:
    """Add e^2 to channel ch's window; update C_hat (eq. 42). True once the window is full."""
    M = int(p[lo.P_WIN + ch])
    if M < 1:
        M = 1
    if M > lo.W_MAX:
        M = lo.W_MAX
    base = lo.A_WIN + ch * lo.W_MAX
    head = int(aux[lo.A_WIN_HEAD + ch])
    count = int(aux[lo.A_WIN_COUNT + ch])
    s = aux[lo.A_WIN_SUM + ch]
    if count >= M:
        s -= aux[base + head]
    else:
        count += 1
    aux[base + head] = e2
    s += e2
    head = (head + 1) % M
    if head == 0 and count >= M:
        # re-sum once per window to stop rounding drift of the running sum
        s = 0.0
        for j in range(M):
            s += aux[base + j]
    aux[lo.A_WIN_HEAD + ch] = float(head)
    aux[lo.A_WIN_COUNT + ch] = float(count)
    aux[lo.A_WIN_SUM + ch] = s
    aux[lo.A_C_HAT + ch] = s / count
    return count >= M


@njit(cache=True)
def _descent(v: float, grad: float, eta: float, max_log: float, lo: float, hi: float) -> float:
    """One step of eqs. 44/45 with eqs. 46-53, (lambda, mu) re-linearised at (1, 0)."""
    sgn = 1.0  # sgn(lambda v + mu) at (1, 0) for v > 0 (eqs. 50-53)
    lam = 1.0 - eta * grad * v * sgn  # eq. 60 / 62: dJ/dlambda = dJ/dv * v_prev * sgn
    mu = -eta * v * v * grad * sgn  # eq. 61 / 63, rate scaled by v^2 (units of v)
    new = abs(lam * v + mu)  # eq. 45 / 44
    up = math.exp(max_log)
    if new > v * up:
        new = v * up
    elif new < v / up:
        new = v / up
    if new < lo:
        new = lo
    if new > hi:
        new = hi
    return new


@njit(cache=True)
def adapt(
    p: np.ndarray,
    aux: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    m: int,
    inn: Innovation,
    gq: np.ndarray,
) -> None:
    """Adapt R (eq. 45) and Q (eq. 44) in place from the channels used at this step.

    ``inn.S`` is the predicted innovation covariance of the m used channels (R included),
    computed with the R and Q in force before this call; ``inn.Hsel`` their sensitivity rows
    (m x 5); gq a scratch vector (5,).
    """
    idx, e, S, Hsel = inn.idx, inn.e, inn.S, inn.Hsel
    if p[lo.P_ADAPT_LAW] != 0.0:
        adapt_paper(p, aux, Q, R, m, inn, gq)
        return
    adapt_r = p[lo.P_ADAPT_R] != 0.0
    adapt_q = p[lo.P_ADAPT_Q] != 0.0
    max_log = p[lo.P_MAX_LOG_STEP]
    for n in range(lo.N_X):
        gq[n] = 0.0
    any_q = False
    for a in range(m):
        c = idx[a]
        if c >= lo.N_Y:
            continue  # the shaft encoder's standby is not adapted (standby.py)
        full = window_push(p, aux, c, e[a] * e[a])
        if not full:
            continue
        s = S[a, a]
        if not s > 0.0:
            continue
        g = (s - aux[lo.A_C_HAT + c]) / (s * s)  # weighted dJ/dr_m (eqs. 54-56)
        if adapt_r:
            R[c] = _descent(
                R[c], g, p[lo.P_ETA_R], max_log, p[lo.P_R_MIN + c], p[lo.P_R_MAX + c]
            )
        if adapt_q:
            for n in range(lo.N_X):
                # weighted (H^T (S - C) H)_nn, this channel's term (eqs. 57-59)
                gq[n] += Hsel[a, n] * Hsel[a, n] * g
            any_q = True
        aux[lo.A_ADAPT_STEPS] += 1.0
    if any_q:
        for n in range(lo.N_X):
            if gq[n] != 0.0:
                Q[n] = _descent(
                    Q[n], gq[n], p[lo.P_ETA_Q], max_log, p[lo.P_Q_MIN + n], p[lo.P_Q_MAX + n]
                )


# ---- the paper's law as written (estimators "aekf-paper", "aukf-paper") ----------------------


@njit(cache=True)
def _sgn(v: float) -> float:
    return 1.0 if v >= 0.0 else -1.0


@njit(cache=True)
def _clip(v: float, lo_: float, hi: float, aux: np.ndarray) -> float:
    """The wide floor / ceiling (1e-4 .. 1e4 x r0, q0) the stabilised law uses too: the only
    guard added to the paper's law. Without it |.| lets a variance reach 0 (a singular S) or
    grow without bound; each hit is counted (aux A_PL_CLIPS) so that a run shows it."""
    if not math.isfinite(v) or v > hi:
        aux[lo.A_PL_CLIPS] += 1.0
        return hi
    if v < lo_:
        aux[lo.A_PL_CLIPS] += 1.0
        return lo_
    return v


@njit(cache=True)
def adapt_paper(
    p: np.ndarray,
    aux: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    m: int,
    inn: Innovation,
    gq: np.ndarray,
) -> None:
    """Eqs. 41-63 as printed, with docs/estimation.md's corrections only.

    Corrections kept: eta_Q in eq. 48 (the paper prints eta_R), d mu in eq. 49, eqs. 62-63
    read as eqs. 60-61 with q and H dQ/dq_n H^T; the gradients reduce to
    dJ/dr_m = (S - C)_mm (eqs. 54-56) and dJ/dq_n = (H^T (S - C) H)_nn (eqs. 57-59); the UKF's
    H is the statistical linearisation. Per-channel windows as in the stabilised law
    (channels are not sampled together, docs/estimation.md), so S - C is used on its
    diagonal. What the stabilised law changes and this one does not: no 1/S^2 weighting
    (raw gradients in each channel's units squared), lambda and mu persist from step to step
    (eqs. 60-63 are recursions in lambda, mu), no bound on the step; only the wide floor and
    ceiling (:func:`_clip`).
    """
    idx, e, S, Hsel = inn.idx, inn.e, inn.S, inn.Hsel
    eta_r = p[lo.P_ETA_R]
    eta_q = p[lo.P_ETA_Q]
    for n in range(lo.N_X):
        gq[n] = 0.0
    any_q = False
    for a in range(m):
        c = idx[a]
        if c >= lo.N_Y:
            continue  # the shaft encoder's standby is not adapted (standby.py)
        full = window_push(p, aux, c, e[a] * e[a])
        if not full:
            continue
        g = S[a, a] - aux[lo.A_C_HAT + c]  # dJ/dr_m, eqs. 54-56
        if p[lo.P_ADAPT_R] != 0.0:
            lam = aux[lo.A_PL_LAM_R + c]
            mu = aux[lo.A_PL_MU_R + c]
            r_prev = aux[lo.A_PL_R_PREV + c]
            sg = _sgn(lam * r_prev + mu)  # eqs. 50-51
            lam = lam - eta_r * r_prev * sg * g  # eq. 60
            mu = mu - eta_r * sg * g  # eq. 61
            r_new = _clip(abs(lam * R[c] + mu), p[lo.P_R_MIN + c], p[lo.P_R_MAX + c], aux)
            aux[lo.A_PL_LAM_R + c] = lam  # eq. 45: r_{k+1} = |lambda_{k+1} r_k + mu_{k+1}|
            aux[lo.A_PL_MU_R + c] = mu
            aux[lo.A_PL_R_PREV + c] = R[c]
            R[c] = r_new
        for n in range(lo.N_X):
            gq[n] += Hsel[a, n] * Hsel[a, n] * g  # (H^T (S - C) H)_nn, eqs. 57-59
        any_q = True
        aux[lo.A_ADAPT_STEPS] += 1.0
    if any_q and p[lo.P_ADAPT_Q] != 0.0:
        for n in range(lo.N_X):
            lam = aux[lo.A_PL_LAM_Q + n]
            mu = aux[lo.A_PL_MU_Q + n]
            q_prev = aux[lo.A_PL_Q_PREV + n]
            sg = _sgn(lam * q_prev + mu)  # eqs. 52-53
            lam = lam - eta_q * q_prev * sg * gq[n]  # eq. 62
            mu = mu - eta_q * sg * gq[n]  # eq. 63
            q_new = _clip(abs(lam * Q[n] + mu), p[lo.P_Q_MIN + n], p[lo.P_Q_MAX + n], aux)
            aux[lo.A_PL_LAM_Q + n] = lam  # eq. 44
            aux[lo.A_PL_MU_Q + n] = mu
            aux[lo.A_PL_Q_PREV + n] = Q[n]
            Q[n] = q_new
