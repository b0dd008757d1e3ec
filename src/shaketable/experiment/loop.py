"""The compiled 1 kHz closed loop: sensors, estimator, supervisory controller, drive and plant.

:func:`advance` runs control steps ``k0 .. k1-1`` (docs/architecture.md gives the order within a
step) and writes one column of the log per step. The Python runner calls it in chunks between
camera events, so the camera (a model or rendered frames) lives outside the compiled code and a
progress bar or an interrupt can act between chunks.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.controllers.dispatch import control_step
from shaketable.estimators.dispatch import EST_NONE, estimate_family_step
from shaketable.plants.table import (
    P_L,
    P_STRUCT,
    X_ID,
    X_IQ,
    X_THETA,
    X_U,
    X_UD,
    X_W,
    current_reference,
    derivative,
    drive_substep,
)
from shaketable.sensors.accelerometer import A_BIAS0, A_WALK, daq_sample, rc_filter_substep
from shaketable.sensors.encoder import quantize

# One column per control step k. vd_v and vq_v are the drive's average applied voltages over the
# period ending at t_k (what the estimator takes at k); iq_ref_a and torque_cmd_n_m are set at k.
SIGNALS: tuple[str, ...] = (
    "t_s", "x_ref_m", "v_ref_m_s", "a_ref_m_s2",
    "x_m", "v_m_s", "a_m_s2", "struct_u_m", "struct_a_abs_m_s2",
    "id_a", "iq_a", "iq_ref_a", "vd_v", "vq_v", "torque_cmd_n_m",
    "enc_x_m", "shaft_x_m", "acc_meas_m_s2", "cam_x_m", "cam_age_s",
    "x_hat_m", "v_hat_m_s", "a_hat_m_s2", "tload_hat_n_m",
    "r_enc", "r_cam", "r_acc", "q_id", "q_iq", "q_w", "q_theta", "q_tload",
    "covariance_repairs",
)
S = {name: i for i, name in enumerate(SIGNALS)}
N_SIGNALS = len(SIGNALS)
(L_T, L_XREF, L_VREF, L_AREF, L_X, L_V, L_A, L_SU, L_SA, L_ID, L_IQ, L_IQREF, L_VD, L_VQ, L_TCMD,
 L_ENC, L_SHAFT, L_ACC, L_CAM, L_CAMAGE, L_XH, L_VH, L_AH, L_TLH, L_R0, L_R1, L_R2, L_Q0, L_Q1,
 L_Q2, L_Q3, L_Q4, L_REP) = range(N_SIGNALS)

STATUS_OK, STATUS_LIMIT_SWITCH, STATUS_NONFINITE = 0, 1, 2

# Loop state vector (besides the plant's): the drive's integrators, sensor memories.
(LS_INT_D, LS_INT_Q, LS_ACC_Y, LS_BIAS, LS_VD, LS_VQ, LS_IQREF, LS_SHAFT_PREV, LS_VFILT,
 LS_REPAIRS) = range(10)
N_LOOP_S = 10


@njit(cache=True)
def advance(
    k0: int, k1: int, dt: float, ref: np.ndarray,
    plant_p: np.ndarray, xp: np.ndarray, ls: np.ndarray,
    acc_p: np.ndarray, enc_res_m: float, shaft_res_rad: float, vfilt_alpha: float,
    z_acc: np.ndarray, z_emi: np.ndarray, z_walk: np.ndarray,
    cam_step: int, cam_value: float, cam_age_s: float,
    stroke_m: float,
    ctrl_kind: int, ctrl_p: np.ndarray, ctrl_s: np.ndarray,
    est_family: np.ndarray, est_kind: int, est_p: np.ndarray, ex: np.ndarray,
    eP: np.ndarray, eQ: np.ndarray,
    eR: np.ndarray, eaux: np.ndarray,
    log: np.ndarray,
) -> tuple[int, int]:
    """Run steps k0..k1-1; returns (next step, status). Stops early on a limit switch."""
    nsub = z_acc.shape[1]
    h = dt / nsub
    l = plant_p[P_L]
    work = np.zeros((5, xp.shape[0]))
    dx = np.zeros(xp.shape[0])
    refk = np.zeros(3)
    fb = np.zeros(5)
    u = np.zeros(3)
    y = np.zeros(3)
    mask = np.zeros(3)
    age = np.zeros(3)
    for k in range(k0, k1):
        # 1. Sensors at t_k.
        x_true = l * xp[X_THETA]
        enc = quantize(x_true, enc_res_m)
        shaft_x = l * quantize(xp[X_THETA], shaft_res_rad)
        acc = daq_sample(acc_p, ls[LS_ACC_Y], xp[X_IQ], z_emi[k])
        if k == 0:
            ls[LS_SHAFT_PREV] = shaft_x
        v_raw = (shaft_x - ls[LS_SHAFT_PREV]) / dt
        ls[LS_SHAFT_PREV] = shaft_x
        ls[LS_VFILT] += vfilt_alpha * (v_raw - ls[LS_VFILT])
        y[0] = enc
        y[1] = cam_value if k == cam_step else np.nan
        y[2] = acc
        mask[0] = 1.0
        mask[1] = 1.0 if k == cam_step and not math.isnan(cam_value) else 0.0
        mask[2] = 1.0
        age[1] = cam_age_s
        # 2. Estimator, with the inputs the drive applied over the last period.
        u[0] = ls[LS_VD]
        u[1] = ls[LS_VQ]
        u[2] = ls[LS_IQREF]
        if est_kind == EST_NONE:
            fb[0] = enc
            fb[1] = ls[LS_VFILT]
            fb[2] = acc
            fb[3] = 0.0
            fb[4] = 0.0
        else:
            ls[LS_REPAIRS] += estimate_family_step(est_family, est_kind, est_p, ex, eP, eQ,
                                                   eR, eaux, u, y, mask, age, fb)
        # 3. Supervisory controller.
        refk[0] = ref[0, k]
        refk[1] = ref[1, k]
        refk[2] = ref[2, k]
        torque = control_step(ctrl_kind, ctrl_p, ctrl_s, refk, fb, dt)
        # Log the step's inputs and the state at t_k before the plant moves on.
        derivative(plant_p, xp, ls[LS_VD], ls[LS_VQ], dx)
        a_true = l * dx[X_W]
        log[L_T, k] = k * dt
        log[L_XREF, k] = refk[0]
        log[L_VREF, k] = refk[1]
        log[L_AREF, k] = refk[2]
        log[L_X, k] = x_true
        log[L_V, k] = l * xp[X_W]
        log[L_A, k] = a_true
        log[L_SU, k] = xp[X_U]
        log[L_SA, k] = a_true + dx[X_UD] if plant_p[P_STRUCT] > 0.5 else a_true
        log[L_ID, k] = xp[X_ID]
        log[L_IQ, k] = xp[X_IQ]
        log[L_VD, k] = ls[LS_VD]
        log[L_VQ, k] = ls[LS_VQ]
        log[L_TCMD, k] = torque
        log[L_ENC, k] = enc
        log[L_SHAFT, k] = shaft_x
        log[L_ACC, k] = acc
        log[L_CAM, k] = y[1]
        log[L_CAMAGE, k] = cam_age_s if mask[1] > 0.5 else np.nan
        log[L_XH, k] = fb[0]
        log[L_VH, k] = fb[1]
        log[L_AH, k] = fb[2]
        log[L_TLH, k] = fb[3]
        log[L_R0, k] = eR[0]
        log[L_R1, k] = eR[1]
        log[L_R2, k] = eR[2]
        for i in range(5):
            log[L_Q0 + i, k] = eQ[i]
        log[L_REP, k] = ls[LS_REPAIRS]
        if not math.isfinite(torque):
            log[L_IQREF, k] = np.nan
            return k + 1, STATUS_NONFINITE
        # 4. Drive and plant over [t_k, t_k+1]; the accelerometer's RC filter at each sub-step.
        ls[LS_BIAS] += acc_p[A_WALK] * math.sqrt(dt) * z_walk[k]
        bias = acc_p[A_BIAS0] + ls[LS_BIAS]
        iq_ref = current_reference(plant_p, torque)
        integ = ls[LS_INT_D:LS_INT_Q + 1]
        vsum_d = 0.0
        vsum_q = 0.0
        for j in range(nsub):
            vd, vq = drive_substep(plant_p, xp, iq_ref, integ, h, work)
            vsum_d += vd
            vsum_q += vq
            derivative(plant_p, xp, vd, vq, dx)
            ls[LS_ACC_Y] = rc_filter_substep(acc_p, ls[LS_ACC_Y], l * dx[X_W], bias,
                                             z_acc[k, j], h)
        ls[LS_VD] = vsum_d / nsub
        ls[LS_VQ] = vsum_q / nsub
        ls[LS_IQREF] = iq_ref
        log[L_IQREF, k] = iq_ref
        if not (math.isfinite(xp[X_W]) and math.isfinite(xp[X_IQ])):
            return k + 1, STATUS_NONFINITE
        # 5. Limit switches (CNY70 at +-stroke) shut the table down.
        if abs(l * xp[X_THETA]) > stroke_m:
            return k + 1, STATUS_LIMIT_SWITCH
    return k1, STATUS_OK
