"""The compiled 1 kHz closed loop: the controller step and the twin's rig step, composed.

:func:`advance` runs control steps ``k0 .. k1-1`` (docs/architecture.md gives the order within a
step) and writes one column of the log per step. Each step is the controller step
(experiment/controller_step.py: sample in, command out) followed by the rig step
(rig/twin.py: command in, next sample out), exactly the split a virtual or a real rig uses.
The Python runner calls it in chunks between camera events, so the camera (a model or rendered
frames) lives outside the compiled code and a progress bar or an interrupt can act between
chunks.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.estimators.dispatch import EST_NONE
from shaketable.estimators.layout import (
    A_FD_FAILED,
    A_LAST_E,
    A_LAST_S,
    A_SB_BAD,
    N_YS,
    P_L_M_PER_RAD,
)
from shaketable.estimators.linalg import cholesky_lower
from shaketable.experiment.controller_step import (
    CP_DT,
    CS_REPAIRS,
    CS_SHAFT_PREV,
    controller_step,
)
from shaketable.plants.table import X_IQ, X_W
from shaketable.rig.datagram import (
    CMD_TORQUE,
    SMP_CAM_AGE,
    SMP_CAM_X,
    SMP_STATUS,
    SMP_VD,
    SMP_VQ,
    ST_LIMIT_NEG,
    ST_LIMIT_POS,
)
from shaketable.rig.twin import (
    RS_IQREF,
    T_A,
    T_ID,
    T_IQ,
    T_SA,
    T_SU,
    T_V,
    T_X,
    rig_step,
    twin_truth,
)
from shaketable.sensors.faults import apply_faults

# One column per control step k. vd_v and vq_v are the drive's average applied voltages over the
# period ending at t_k (what the estimator takes at k); iq_ref_a and torque_cmd_n_m are set at k.
SIGNALS: tuple[str, ...] = (
    "t_s", "x_ref_m", "v_ref_m_s", "a_ref_m_s2",
    "x_m", "v_m_s", "a_m_s2", "struct_u_m", "struct_a_abs_m_s2",
    "id_a", "iq_a", "iq_ref_a", "vd_v", "vq_v", "torque_cmd_n_m",
    "enc_x_m", "shaft_x_m", "acc_meas_m_s2", "cam_x_m", "cam_age_s",
    "x_hat_m", "v_hat_m_s", "a_hat_m_s2", "tload_hat_n_m",
    "r_enc", "r_cam", "r_acc", "q_id", "q_iq", "q_w", "q_theta", "q_tload",
    "covariance_repairs", "isolated_encoder", "isolated_camera", "isolated_accel",
    "nees", "nis_enc", "nis_cam", "nis_acc",
    # the shaft encoder withdrawn from standby duty: the encoder pair blames it (standby.py)
    "isolated_shaft",
)
S = {name: i for i, name in enumerate(SIGNALS)}
N_SIGNALS = len(SIGNALS)
(L_T, L_XREF, L_VREF, L_AREF, L_X, L_V, L_A, L_SU, L_SA, L_ID, L_IQ, L_IQREF, L_VD, L_VQ, L_TCMD,
 L_ENC, L_SHAFT, L_ACC, L_CAM, L_CAMAGE, L_XH, L_VH, L_AH, L_TLH, L_R0, L_R1, L_R2, L_Q0, L_Q1,
 L_Q2, L_Q3, L_Q4, L_REP, L_ISO0, L_ISO1, L_ISO2, L_NEES, L_NIS0, L_NIS1, L_NIS2, L_ISO_SHAFT
 ) = range(N_SIGNALS)
NEES_DOF = 4  # the states the twin knows: id, iq, table velocity l w, table position l theta

STATUS_OK, STATUS_LIMIT_SWITCH, STATUS_NONFINITE = 0, 1, 2


@njit(cache=True)
def nees_known_states(truth: np.ndarray, ex: np.ndarray, eP: np.ndarray, l_m: float,
                      w: np.ndarray) -> float:
    """NEES e^T P^-1 e of the four states the twin knows, [id, iq, l w, l theta] (the load
    torque has no counterpart in the twin: it lumps friction, the specimen and model error).

    e is the estimate minus the truth at t_k; P the filter's covariance of those states,
    T P T^T with T = diag(1, 1, l, l) on [id, iq, w, theta]. NaN when P is not positive
    definite (never seen; then no figure is better than a wrong one). ``w`` is (6, 4) scratch
    (the loop allocates nothing per step)."""
    e = w[0]
    e[0] = ex[0] - truth[T_ID]
    e[1] = ex[1] - truth[T_IQ]
    e[2] = l_m * ex[2] - truth[T_V]
    e[3] = l_m * ex[3] - truth[T_X]
    sc = w[1]
    sc[0] = 1.0
    sc[1] = 1.0
    sc[2] = l_m
    sc[3] = l_m
    L = w[2:6]
    for i in range(4):
        for j in range(i + 1):
            L[i, j] = sc[i] * sc[j] * eP[i, j]
    # Factored in place (cholesky_lower reads each lower entry before it writes it there).
    if not cholesky_lower(L, L, 4):
        return np.nan
    nees = 0.0
    for i in range(4):  # |L^-1 e|^2
        s = e[i]
        for t in range(i):
            s -= L[i, t] * e[t]
        e[i] = s / L[i, i]
        nees += e[i] * e[i]
    return nees


@njit(cache=True)
def log_step(log: np.ndarray, j: int, t: float, refk: np.ndarray, smp: np.ndarray,
             truth: np.ndarray, y: np.ndarray, mask: np.ndarray, cs: np.ndarray,
             fb: np.ndarray, eR: np.ndarray, eQ: np.ndarray, eaux: np.ndarray, est_kind: int,
             torque: float, ex: np.ndarray, eP: np.ndarray, l_m: float,
             nees_w: np.ndarray) -> None:
    """Column j of the log: the step's inputs and outputs and the truth at its instant (the
    batch loop here; the real-time loop, rig/rtloop.py, with the virtual rig's truth). The
    current reference of the period (L_IQREF) is known only after the rig step."""
    log[L_T, j] = t
    log[L_XREF, j] = refk[0]
    log[L_VREF, j] = refk[1]
    log[L_AREF, j] = refk[2]
    log[L_X, j] = truth[T_X]
    log[L_V, j] = truth[T_V]
    log[L_A, j] = truth[T_A]
    log[L_SU, j] = truth[T_SU]
    log[L_SA, j] = truth[T_SA]
    log[L_ID, j] = truth[T_ID]
    log[L_IQ, j] = truth[T_IQ]
    log[L_VD, j] = smp[SMP_VD]
    log[L_VQ, j] = smp[SMP_VQ]
    log[L_TCMD, j] = torque
    log[L_ENC, j] = y[0]
    log[L_SHAFT, j] = cs[CS_SHAFT_PREV]
    log[L_ACC, j] = y[2]
    log[L_CAM, j] = y[1]
    log[L_CAMAGE, j] = smp[SMP_CAM_AGE] if mask[1] > 0.5 else np.nan
    log[L_XH, j] = fb[0]
    log[L_VH, j] = fb[1]
    log[L_AH, j] = fb[2]
    log[L_TLH, j] = fb[3]
    log[L_R0, j] = eR[0]
    log[L_R1, j] = eR[1]
    log[L_R2, j] = eR[2]
    for i in range(5):
        log[L_Q0 + i, j] = eQ[i]
    log[L_REP, j] = cs[CS_REPAIRS]
    for i in range(3):
        log[L_ISO0 + i, j] = eaux[A_FD_FAILED + i] if est_kind != EST_NONE else 0.0
    log[L_ISO_SHAFT, j] = eaux[A_SB_BAD] if est_kind != EST_NONE else 0.0
    # consistency: NEES against the truth, NIS e^2 / S of each channel that had a sample
    if est_kind != EST_NONE:
        log[L_NEES, j] = nees_known_states(truth, ex, eP, l_m, nees_w)
        for i in range(3):
            e = eaux[A_LAST_E + i]
            s = eaux[A_LAST_S + i]
            log[L_NIS0 + i, j] = e * e / s if math.isfinite(e) and s > 0.0 else np.nan


@njit(cache=True)
def advance(
    k0: int, k1: int, ref: np.ndarray,
    plant_p: np.ndarray, xp: np.ndarray, rs: np.ndarray, acc_p: np.ndarray, sp: np.ndarray,
    z_acc: np.ndarray, z_emi: np.ndarray, z_walk: np.ndarray,
    cam_step: int, cam_value: float, cam_age_s: float,
    cp: np.ndarray, cs: np.ndarray,
    ctrl_kind: int, ctrl_p: np.ndarray, ctrl_s: np.ndarray,
    est_family: np.ndarray, est_kind: int, est_p: np.ndarray, ex: np.ndarray,
    eP: np.ndarray, eQ: np.ndarray, eR: np.ndarray, eaux: np.ndarray,
    smp: np.ndarray, log: np.ndarray, log_k0: int,
    fp: np.ndarray, fs: np.ndarray, fault_seed: int, spike_p: np.ndarray,
) -> tuple[int, int]:
    """Run steps k0..k1-1 from sample ``smp`` (the sample at k0, left holding the next one);
    returns (next step, status). Stops early on a limit switch or a non-finite value.

    Step k is logged in column ``k - log_k0``: the log may be a buffer of the latest steps
    (streamed to disk by the runner between calls) rather than the whole run."""
    work = np.zeros((5, xp.shape[0]))
    dx = np.zeros(xp.shape[0])
    refk = np.zeros(3)
    fb = np.zeros(5)
    u = np.zeros(3)
    y = np.zeros(N_YS)  # the filters' channels and the shaft encoder's standby
    mask = np.zeros(N_YS)
    age = np.zeros(N_YS)
    cmd = np.zeros(4)
    truth = np.zeros(7)
    nees_w = np.zeros((6, 4))
    l_m = est_p[P_L_M_PER_RAD] if est_kind != EST_NONE else 0.0
    for k in range(k0, k1):
        # 1. A camera sample whose delivery time has come rides in the sample at t_k.
        if k == cam_step:
            smp[SMP_CAM_X] = cam_value
            smp[SMP_CAM_AGE] = cam_age_s
        # Injected sensor faults act on the finished sample, as a rig would deliver it.
        apply_faults(k, smp, fp, fs, fault_seed, spike_p)
        # 2-3. Controller step: estimator and supervisory controller, sample in, command out.
        refk[0] = ref[0, k]
        refk[1] = ref[1, k]
        refk[2] = ref[2, k]
        controller_step(smp, refk, cp, cs, ctrl_kind, ctrl_p, ctrl_s, est_family, est_kind,
                        est_p, ex, eP, eQ, eR, eaux, y, mask, age, u, fb, cmd)
        torque = cmd[CMD_TORQUE]
        # Log the step's inputs and the state at t_k before the plant moves on.
        twin_truth(plant_p, xp, rs, sp, dx, truth)
        log_step(log, k - log_k0, k * cp[CP_DT], refk, smp, truth, y, mask, cs, fb, eR, eQ,
                 eaux, est_kind, torque, ex, eP, l_m, nees_w)
        if not math.isfinite(torque):
            log[L_IQREF, k - log_k0] = np.nan
            return k + 1, STATUS_NONFINITE
        # 4. Rig step: drive and plant over [t_k, t_k+1], then the sample at t_k+1.
        rig_step(k, cmd, plant_p, xp, rs, acc_p, sp, z_acc, z_emi, z_walk, work, dx, smp)
        log[L_IQREF, k - log_k0] = rs[RS_IQREF]
        if not (math.isfinite(xp[X_W]) and math.isfinite(xp[X_IQ])):
            return k + 1, STATUS_NONFINITE
        # 5. Limit switches (CNY70 at +-stroke) shut the table down.
        if int(smp[SMP_STATUS]) & (ST_LIMIT_POS | ST_LIMIT_NEG):
            return k + 1, STATUS_LIMIT_SWITCH
    return k1, STATUS_OK
