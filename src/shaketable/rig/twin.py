"""The twin as a rig: command in, drive and plant over one period, sensors, sample out.

    twin_sense(k, ...)          the sample at t_k (sensors read the plant, drive monitors)
    twin_apply(k, cmd, ...)     drive and plant over [t_k, t_k+1] under command ``cmd``
    rig_step(k, cmd, ...)       twin_apply then twin_sense(k + 1): one rig step

The batch loop (experiment/loop.py) and the virtual rig (rig/virtual.py) call the same
functions, so a simulated run and a virtual-rig run are the same twin. Noise comes from
pre-drawn standard normals indexed by the step (``z_acc`` per drive sub-step, ``z_emi`` per
sample, ``z_walk`` per period), so a run is the same whoever drives the twin.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.plants.table import (
    P_IMAX,
    P_KT,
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
from shaketable.rig.datagram import (
    CMD_ENABLE,
    CMD_ESTOP,
    CMD_TORQUE,
    SMP_ACC,
    SMP_CAM_AGE,
    SMP_CAM_X,
    SMP_ENC,
    SMP_IQ_CMD,
    SMP_IQ_MEAS,
    SMP_SEQ,
    SMP_SHAFT,
    SMP_STATUS,
    SMP_T,
    SMP_VD,
    SMP_VQ,
    ST_CURRENT_LIMIT,
    ST_DRIVE_ENABLED,
    ST_LIMIT_NEG,
    ST_LIMIT_POS,
)
from shaketable.sensors.accelerometer import A_BIAS0, A_WALK, daq_code, rc_filter_substep
from shaketable.sensors.encoder import count

# The twin's memory besides the plant state (rs): the drive's integrators and monitors, the
# accelerometer's filter output and bias walk.
(RS_INT_D, RS_INT_Q, RS_ACC_Y, RS_BIAS, RS_VD, RS_VQ, RS_IQREF, RS_ENABLED,
 RS_LIMITED) = range(9)
N_RS = 9
# The twin's sensor constants (sp).
SP_DT, SP_ENC_RES_M, SP_SHAFT_RES_RAD, SP_STROKE_M = range(4)
N_SP = 4
# Ground truth of the twin at t_k (for the log, never for the controller).
(T_X, T_V, T_A, T_SU, T_SA, T_ID, T_IQ) = range(7)
N_TRUTH = 7


def sensor_constants(dt_s: float, enc_res_m: float, shaft_res_rad: float,
                     stroke_m: float) -> np.ndarray:
    sp = np.zeros(N_SP)
    sp[SP_DT], sp[SP_ENC_RES_M], sp[SP_SHAFT_RES_RAD], sp[SP_STROKE_M] = (
        dt_s, enc_res_m, shaft_res_rad, stroke_m)
    return sp


@njit(cache=True)
def twin_sense(k: int, plant_p: np.ndarray, xp: np.ndarray, rs: np.ndarray,
               acc_p: np.ndarray, sp: np.ndarray, z_emi: np.ndarray,
               smp: np.ndarray) -> None:
    """The sample at t_k: encoders and DAQ read the plant; the drive reports its monitors."""
    l = plant_p[P_L]
    x = l * xp[X_THETA]
    smp[SMP_SEQ] = k
    smp[SMP_T] = k * sp[SP_DT]
    smp[SMP_ENC] = count(x, sp[SP_ENC_RES_M])
    smp[SMP_SHAFT] = count(xp[X_THETA], sp[SP_SHAFT_RES_RAD])
    smp[SMP_ACC] = daq_code(acc_p, rs[RS_ACC_Y], xp[X_IQ], z_emi[k])
    smp[SMP_CAM_X] = np.nan
    smp[SMP_CAM_AGE] = 0.0
    smp[SMP_IQ_CMD] = rs[RS_IQREF]
    smp[SMP_VD] = rs[RS_VD]
    smp[SMP_VQ] = rs[RS_VQ]
    smp[SMP_IQ_MEAS] = xp[X_IQ]
    status = 0
    if x > sp[SP_STROKE_M]:
        status |= ST_LIMIT_POS
    elif x < -sp[SP_STROKE_M]:
        status |= ST_LIMIT_NEG
    if rs[RS_ENABLED] > 0.5:
        status |= ST_DRIVE_ENABLED
    if rs[RS_LIMITED] > 0.5:
        status |= ST_CURRENT_LIMIT
    smp[SMP_STATUS] = status


@njit(cache=True)
def twin_truth(plant_p: np.ndarray, xp: np.ndarray, rs: np.ndarray, dx: np.ndarray,
               out: np.ndarray) -> None:
    """Ground truth at t_k: table x, v, a, the structure's drift and absolute acceleration,
    the dq currents (acceleration under the voltages of the period ending at t_k)."""
    l = plant_p[P_L]
    derivative(plant_p, xp, rs[RS_VD], rs[RS_VQ], dx)
    a = l * dx[X_W]
    out[T_X] = l * xp[X_THETA]
    out[T_V] = l * xp[X_W]
    out[T_A] = a
    out[T_SU] = xp[X_U]
    out[T_SA] = a + dx[X_UD] if plant_p[P_STRUCT] > 0.5 else a
    out[T_ID] = xp[X_ID]
    out[T_IQ] = xp[X_IQ]


@njit(cache=True)
def twin_apply(k: int, cmd: np.ndarray, plant_p: np.ndarray, xp: np.ndarray, rs: np.ndarray,
               acc_p: np.ndarray, sp: np.ndarray, z_acc: np.ndarray, z_walk: np.ndarray,
               work: np.ndarray, dx: np.ndarray) -> None:
    """Drive and plant over [t_k, t_k+1]: the drive's current loop at each sub-step, RK4,
    and the accelerometer's RC filter; the monitors then describe this period."""
    dt = sp[SP_DT]
    nsub = z_acc.shape[1]
    h = dt / nsub
    l = plant_p[P_L]
    rs[RS_BIAS] += acc_p[A_WALK] * math.sqrt(dt) * z_walk[k]
    bias = acc_p[A_BIAS0] + rs[RS_BIAS]
    enabled = cmd[CMD_ENABLE] > 0.5 and cmd[CMD_ESTOP] < 0.5
    torque = cmd[CMD_TORQUE] if enabled else 0.0
    iq_ref = current_reference(plant_p, torque)
    integ = rs[RS_INT_D:RS_INT_Q + 1]
    vsum_d = 0.0
    vsum_q = 0.0
    for j in range(nsub):
        vd, vq = drive_substep(plant_p, xp, iq_ref, integ, h, work)
        vsum_d += vd
        vsum_q += vq
        derivative(plant_p, xp, vd, vq, dx)
        rs[RS_ACC_Y] = rc_filter_substep(acc_p, rs[RS_ACC_Y], l * dx[X_W], bias,
                                         z_acc[k, j], h)
    rs[RS_VD] = vsum_d / nsub
    rs[RS_VQ] = vsum_q / nsub
    rs[RS_IQREF] = iq_ref
    rs[RS_ENABLED] = 1.0 if enabled else 0.0
    rs[RS_LIMITED] = 1.0 if abs(torque / plant_p[P_KT]) > plant_p[P_IMAX] else 0.0


@njit(cache=True)
def rig_step(k: int, cmd: np.ndarray, plant_p: np.ndarray, xp: np.ndarray, rs: np.ndarray,
             acc_p: np.ndarray, sp: np.ndarray, z_acc: np.ndarray, z_emi: np.ndarray,
             z_walk: np.ndarray, work: np.ndarray, dx: np.ndarray, smp: np.ndarray) -> None:
    """One rig step: apply ``cmd`` over [t_k, t_k+1], then write the sample at t_k+1."""
    twin_apply(k, cmd, plant_p, xp, rs, acc_p, sp, z_acc, z_walk, work, dx)
    twin_sense(k + 1, plant_p, xp, rs, acc_p, sp, z_emi, smp)
