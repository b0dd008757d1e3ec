"""The controller step: one sample in, one command out (the controller side of the rig boundary).

    controller_step(smp, refk, cp, cs, ctrl..., est..., y, mask, age, u, fb, cmd) -> repairs

1. Convert the sample's raw channels with the handshake's scales (``cp``).
2. Estimator: predict with the drive's monitors for the last period (average applied voltages
   and current reference, see docs/rig-protocol.md), update with the channels present.
   Without an estimator, feedback comes from the raw sensors: linear encoder, the shaft
   encoder's filtered backward difference and the accelerometer.
3. Load feedback (observers/load_feedback.py): the filter's T_load as it is, none, or the
   disturbance observer's estimate from the measured current and the shaft encoder.
4. Supervisory controller: torque command from the reference at t_k and the feedback, plus the
   reversal compensation (controllers/reversal.py) when configured.

The same compiled function runs in the batch loop (loop.py), and, called from Python once per
period, against a virtual or a real rig. It reads nothing of the plant but the sample.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.controllers.dispatch import control_step
from shaketable.controllers.reversal import N_REV_P, N_REV_S, reversal_step
from shaketable.estimators.dispatch import EST_NONE, estimate_family_step
from shaketable.observers.disturbance import N_DOB_P, N_DOB_S, dob_step
from shaketable.observers.load_feedback import LF_DOB, LF_FILTER, LF_NONE
from shaketable.rig.datagram import (
    CMD_ENABLE,
    CMD_ESTOP,
    CMD_SEQ,
    CMD_TORQUE,
    N_COMMAND,
    SMP_ACC,
    SMP_CAM_AGE,
    SMP_CAM_X,
    SMP_ENC,
    SMP_IQ_CMD,
    SMP_IQ_MEAS,
    SMP_SEQ,
    SMP_SHAFT,
    SMP_VD,
    SMP_VQ,
)

# The controller's constants (cp): the period, the handshake's scales, the nominal screw, the
# load feedback's source, the disturbance observer's parameters from CP_DOB on and the reversal
# compensation's from CP_REV on (CP_REV_ON: 1.0 when configured).
(CP_DT, CP_ENC_M, CP_SHAFT_RAD, CP_SCREW_M_PER_RAD, CP_ACC_M_S2, CP_VFILT_ALPHA,
 CP_LOAD_FEEDBACK, CP_REV_ON) = range(8)
CP_DOB = 8
CP_REV = CP_DOB + N_DOB_P
N_CP = CP_REV + N_REV_P
# The controller's own memory besides controller and estimator (cs), the observer's from CS_DOB,
# the reversal compensation's from CS_REV.
CS_SHAFT_PREV, CS_VFILT, CS_REPAIRS, CS_STARTED, CS_LAST_ENC, CS_LAST_ACC = range(6)
CS_DOB = 6
CS_REV = CS_DOB + N_DOB_S
N_CS = CS_REV + N_REV_S


def controller_constants(dt_s: float, enc_m_per_count: float, shaft_rad_per_count: float,
                         screw_m_per_rad: float, acc_m_s2_per_code: float,
                         velocity_filter_hz: float, load_feedback: int = LF_FILTER,
                         observer_p: np.ndarray | None = None,
                         reversal_p: np.ndarray | None = None) -> np.ndarray:
    """The ``cp`` array: control period, channel scales, nominal screw, raw-feedback filter,
    the load feedback's code and, for the observer, its parameter array, and the reversal
    compensation's parameters when it is on."""
    if load_feedback == LF_DOB and observer_p is None:
        raise ValueError("load feedback 'dob' needs the observer's parameter array")
    cp = np.zeros(N_CP)
    cp[CP_DT] = dt_s
    cp[CP_ENC_M] = enc_m_per_count
    cp[CP_SHAFT_RAD] = shaft_rad_per_count
    cp[CP_SCREW_M_PER_RAD] = screw_m_per_rad
    cp[CP_ACC_M_S2] = acc_m_s2_per_code
    cp[CP_VFILT_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * velocity_filter_hz * dt_s)
    cp[CP_LOAD_FEEDBACK] = load_feedback
    if observer_p is not None:
        cp[CP_DOB:CP_REV] = observer_p
    if reversal_p is not None:
        cp[CP_REV_ON] = 1.0
        cp[CP_REV:] = reversal_p
    return cp


@njit(cache=True)
def controller_step(
    smp: np.ndarray, refk: np.ndarray, cp: np.ndarray, cs: np.ndarray,
    ctrl_kind: int, ctrl_p: np.ndarray, ctrl_s: np.ndarray,
    est_family: np.ndarray, est_kind: int, est_p: np.ndarray, ex: np.ndarray,
    eP: np.ndarray, eQ: np.ndarray, eR: np.ndarray, eaux: np.ndarray,
    y: np.ndarray, mask: np.ndarray, age: np.ndarray, u: np.ndarray, fb: np.ndarray,
    cmd: np.ndarray,
) -> int:
    """Command ``cmd`` for sample ``smp`` and reference ``refk`` = [x, v, a] at its instant.

    ``y``, ``mask``, ``age``, ``u`` and ``fb`` are work arrays left holding the step's
    measurements and feedback (for the log). Returns the estimator's covariance repairs.
    """
    dt = cp[CP_DT]
    enc = smp[SMP_ENC] * cp[CP_ENC_M]
    shaft_x = cp[CP_SCREW_M_PER_RAD] * (smp[SMP_SHAFT] * cp[CP_SHAFT_RAD])
    acc = smp[SMP_ACC] * cp[CP_ACC_M_S2]
    # A channel missing from the sample (NaN: a dropout) is not fused; raw feedback holds its
    # last value, and a missing shaft count leaves the velocity to its filter.
    enc_ok = not math.isnan(enc)
    acc_ok = not math.isnan(acc)
    if y.shape[0] > 3:
        # the shaft encoder's l theta, the filters' standby for the linear encoder
        y[3] = shaft_x
        mask[3] = 0.0 if math.isnan(shaft_x) else 1.0
        age[3] = 0.0
    if math.isnan(shaft_x):
        shaft_x = cs[CS_SHAFT_PREV]
    if enc_ok:
        cs[CS_LAST_ENC] = enc
    if acc_ok:
        cs[CS_LAST_ACC] = acc
    if cs[CS_STARTED] < 0.5:
        cs[CS_SHAFT_PREV] = shaft_x
        cs[CS_STARTED] = 1.0
    v_raw = (shaft_x - cs[CS_SHAFT_PREV]) / dt
    cs[CS_SHAFT_PREV] = shaft_x
    cs[CS_VFILT] += cp[CP_VFILT_ALPHA] * (v_raw - cs[CS_VFILT])
    cam = smp[SMP_CAM_X]
    y[0] = enc
    y[1] = cam
    y[2] = acc
    mask[0] = 1.0 if enc_ok else 0.0
    mask[1] = 0.0 if math.isnan(cam) else 1.0
    mask[2] = 1.0 if acc_ok else 0.0
    age[1] = smp[SMP_CAM_AGE]
    u[0] = smp[SMP_VD]
    u[1] = smp[SMP_VQ]
    u[2] = smp[SMP_IQ_CMD]
    repairs = 0
    if est_kind == EST_NONE:
        fb[0] = cs[CS_LAST_ENC]
        fb[1] = cs[CS_VFILT]
        fb[2] = cs[CS_LAST_ACC]
        fb[3] = 0.0
        fb[4] = 0.0
    else:
        repairs = estimate_family_step(est_family, est_kind, est_p, ex, eP, eQ, eR, eaux,
                                       u, y, mask, age, fb)
        cs[CS_REPAIRS] += repairs
    if cp[CP_LOAD_FEEDBACK] == LF_DOB:
        fb[3] = dob_step(cp[CP_DOB:CP_REV], cs[CS_DOB:CS_REV], smp[SMP_IQ_MEAS],
                         smp[SMP_SHAFT] * cp[CP_SHAFT_RAD])
        fb[4] = 1.0
    elif cp[CP_LOAD_FEEDBACK] == LF_NONE:
        fb[4] = 0.0
    torque = control_step(ctrl_kind, ctrl_p, ctrl_s, refk, fb, dt)
    if cp[CP_REV_ON] > 0.5:
        torque += reversal_step(cp[CP_REV:], cs[CS_REV:], refk[1])
    cmd[CMD_SEQ] = smp[SMP_SEQ]
    cmd[CMD_TORQUE] = torque
    cmd[CMD_ENABLE] = 1.0
    cmd[CMD_ESTOP] = 0.0
    return repairs


def new_command() -> np.ndarray:
    return np.zeros(N_COMMAND)
