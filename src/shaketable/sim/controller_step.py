"""The controller step: one sample in, one command out (the controller side of the rig boundary).

    controller_step(smp, refk, side, work) -> repairs

1. Convert the sample's raw channels with the handshake's scales (``side.cp``).
2. Estimator: predict with the drive's monitors for the last period (average applied voltages
   and measured current, see docs/rig-protocol.md), update with the channels present.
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
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import register_jitable

from shaketable.controllers.dispatch import ControllerArrays, control_step
from shaketable.controllers.reversal import N_REV_P, N_REV_S, reversal_step
from shaketable.estimators.bundles import Measurement
from shaketable.estimators.dispatch import EST, EstimatorArrays, estimate_family_step
from shaketable.estimators.layout import (
    CH_ACCEL,
    CH_CAMERA,
    CH_ENCODER,
    CH_SHAFT,
    N_U,
    N_YS,
    U_IQ_MEAS,
    U_VD,
    U_VQ,
)
from shaketable.feedback import FB, N_FB, RF
from shaketable.observers.disturbance import N_DOB_P, N_DOB_S, dob_step
from shaketable.observers.load_feedback import LF_DOB, LF_FILTER, LF_NONE
from shaketable.sim.datagram import CMD, N_COMMAND, SMP
from shaketable.slots import Layout, Slot

# cp: the period, the handshake's scales, the nominal screw, the load feedback's source, the
# disturbance observer's parameters and the reversal compensation's.
CONSTANTS = Layout("", [
    Slot("DT", 1, "s", "control period"),
    Slot("ENC_M", 1, "m", "linear encoder: metres per count"),
    Slot("SHAFT_RAD", 1, "rad", "shaft encoder: radians per count"),
    Slot("SCREW_M_PER_RAD", 1, "m/rad", "nominal screw lead / (2 pi)"),
    Slot("ACC_M_S2", 1, "m/s^2", "accelerometer: m/s^2 per DAQ code"),
    Slot("VFILT_ALPHA", 1, "", "gain of the raw-feedback velocity filter"),
    Slot("LOAD_FEEDBACK", 1, "", "the load feedback's source (observers/load_feedback.py)",
         "code"),
    Slot("REV_ON", 1, "", "the reversal compensation is configured", "flag"),
    Slot("CMD_MAX", 1, "N m", "the largest torque command sent (safety.max_command_n_m; 0: "
         "unbounded)"),
    Slot("DOB", N_DOB_P, "", "the disturbance observer's parameters (observers/disturbance.py)"),
    Slot("REV", N_REV_P, "", "the reversal compensation's parameters (controllers/reversal.py)"),
])
# cs: the controller step's own memory besides controller and estimator, the observer's and the
# reversal compensation's.
MEMORY = Layout("", [
    Slot("SHAFT_PREV", 1, "m", "the shaft encoder's last l theta"),
    Slot("VFILT", 1, "m/s", "filtered backward-difference velocity (raw feedback)"),
    Slot("REPAIRS", 1, "", "the estimator's covariance repairs so far", "count"),
    Slot("STARTED", 1, "", "the first sample was seen", "flag"),
    Slot("LAST_ENC", 1, "m", "the linear encoder's last valid reading"),
    Slot("LAST_ACC", 1, "m/s^2", "the accelerometer's last valid reading"),
    Slot("DOB", N_DOB_S, "", "the disturbance observer's state"),
    Slot("REV", N_REV_S, "", "the reversal compensation's state"),
])
CP, CS = CONSTANTS.index("ControllerConstants"), MEMORY.index("ControllerMemory")
N_CP, N_CS = CONSTANTS.n, MEMORY.n


class ControllerSide(NamedTuple):
    """Everything the controller step owns: its constants and memory, the supervisory
    controller and the estimator."""

    cp: np.ndarray
    cs: np.ndarray
    ctrl: ControllerArrays
    est: EstimatorArrays


# The log's NEES scratch (sim/loop.py nees_known_states), rows of the four known states.
NEES_WORK = Layout("", [
    Slot("E", 1, "", "the error of each known state, then its whitened form"),
    Slot("SCALE", 1, "", "each state's scale to the twin's units (1, 1, l, l)"),
    Slot("L", 4, "", "their covariance, then its Cholesky factor"),
])
NW = NEES_WORK.index("NeesWork")
N_NEES_WORK = NEES_WORK.n


class StepWork(NamedTuple):
    """Work arrays of one step, left holding its measurements, feedback and command (the log
    reads them)."""

    meas: Measurement  # the channels (estimators/layout.py CHANNELS), standby included
    u: np.ndarray  # the estimators' input (estimators/layout.py INPUT)
    fb: np.ndarray  # the feedback (feedback.py FEEDBACK)
    cmd: np.ndarray  # the command datagram
    nees_w: np.ndarray  # (N_NEES_WORK, 4) scratch of the log's NEES (NEES_WORK)


@register_jitable
def step_work() -> StepWork:
    """Fresh work arrays for :func:`controller_step` and the log's ``log_step`` (from Python,
    or inside compiled code, as the batch loop makes them once per call)."""
    return StepWork(Measurement(np.zeros(N_YS), np.zeros(N_YS), np.zeros(N_YS)), np.zeros(N_U),
                    np.zeros(N_FB), np.zeros(N_COMMAND), np.zeros((N_NEES_WORK, 4)))


def controller_constants(dt_s: float, enc_m_per_count: float, shaft_rad_per_count: float,
                         screw_m_per_rad: float, acc_m_s2_per_code: float,
                         velocity_filter_hz: float, load_feedback: int = LF_FILTER,
                         observer_p: np.ndarray | None = None,
                         reversal_p: np.ndarray | None = None,
                         max_command_n_m: float = 0.0) -> np.ndarray:
    """The ``cp`` array: control period, channel scales, nominal screw, raw-feedback filter,
    the load feedback's code and, for the observer, its parameter array, the reversal
    compensation's parameters when it is on, and the bound on the torque command (0: none)."""
    if load_feedback == LF_DOB and observer_p is None:
        raise ValueError("load feedback 'dob' needs the observer's parameter array")
    cp = CONSTANTS.zeros()
    cp[CP.DT] = dt_s
    cp[CP.ENC_M] = enc_m_per_count
    cp[CP.SHAFT_RAD] = shaft_rad_per_count
    cp[CP.SCREW_M_PER_RAD] = screw_m_per_rad
    cp[CP.ACC_M_S2] = acc_m_s2_per_code
    cp[CP.VFILT_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * velocity_filter_hz * dt_s)
    cp[CP.LOAD_FEEDBACK] = load_feedback
    if not 0.0 <= max_command_n_m < math.inf:
        raise ValueError(f"max_command_n_m = {max_command_n_m!r}: expected a finite value "
                         ">= 0 (0: unbounded)")
    cp[CP.CMD_MAX] = max_command_n_m
    if observer_p is not None:
        cp[CONSTANTS.span("DOB")] = observer_p
    if reversal_p is not None:
        cp[CP.REV_ON] = 1.0
        cp[CONSTANTS.span("REV")] = reversal_p
    return cp


@njit(cache=True)
def controller_step(smp: np.ndarray, refk: np.ndarray, side: ControllerSide,
                    work: StepWork) -> int:
    """Command ``work.cmd`` for sample ``smp`` and reference ``refk`` = [x, v, a] at its
    instant. Returns the estimator's covariance repairs."""
    cp, cs, est = side.cp, side.cs, side.est
    meas, u, fb, cmd = work.meas, work.u, work.fb, work.cmd
    y, mask, age = meas.y, meas.mask, meas.age
    dt = cp[CP.DT]
    enc = smp[SMP.ENC] * cp[CP.ENC_M]
    shaft_x = cp[CP.SCREW_M_PER_RAD] * (smp[SMP.SHAFT] * cp[CP.SHAFT_RAD])
    acc = smp[SMP.ACC] * cp[CP.ACC_M_S2]
    # A channel missing from the sample (NaN: a dropout) is not fused; raw feedback holds its
    # last value, and a missing shaft count leaves the velocity to its filter.
    enc_ok = not math.isnan(enc)
    acc_ok = not math.isnan(acc)
    if y.shape[0] > CH_SHAFT:
        # the shaft encoder's l theta, the filters' standby for the linear encoder
        y[CH_SHAFT] = shaft_x
        mask[CH_SHAFT] = 0.0 if math.isnan(shaft_x) else 1.0
        age[CH_SHAFT] = 0.0
    if math.isnan(shaft_x):
        shaft_x = cs[CS.SHAFT_PREV]
    if enc_ok:
        cs[CS.LAST_ENC] = enc
    if acc_ok:
        cs[CS.LAST_ACC] = acc
    if cs[CS.STARTED] == 0.0:
        cs[CS.SHAFT_PREV] = shaft_x
        cs[CS.STARTED] = 1.0
    v_raw = (shaft_x - cs[CS.SHAFT_PREV]) / dt
    cs[CS.SHAFT_PREV] = shaft_x
    cs[CS.VFILT] += cp[CP.VFILT_ALPHA] * (v_raw - cs[CS.VFILT])
    cam = smp[SMP.CAM_X]
    y[CH_ENCODER] = enc
    y[CH_CAMERA] = cam
    y[CH_ACCEL] = acc
    mask[CH_ENCODER] = 1.0 if enc_ok else 0.0
    mask[CH_CAMERA] = 0.0 if math.isnan(cam) else 1.0
    mask[CH_ACCEL] = 1.0 if acc_ok else 0.0
    age[CH_CAMERA] = smp[SMP.CAM_AGE]
    u[U_VD] = smp[SMP.VD]
    u[U_VQ] = smp[SMP.VQ]
    u[U_IQ_MEAS] = smp[SMP.IQ_MEAS]
    repairs = 0
    if est.kind == EST.NONE:
        fb[FB.X] = cs[CS.LAST_ENC]
        fb[FB.V] = cs[CS.VFILT]
        fb[FB.A] = cs[CS.LAST_ACC]
        fb[FB.T_LOAD] = 0.0
        fb[FB.HAS_LOAD] = 0.0
    else:
        repairs = estimate_family_step(est, u, meas, fb)
        cs[CS.REPAIRS] += repairs
    if cp[CP.LOAD_FEEDBACK] == LF_DOB:
        fb[FB.T_LOAD] = dob_step(cp[CP.DOB:CP.DOB + N_DOB_P], cs[CS.DOB:CS.DOB + N_DOB_S],
                         smp[SMP.IQ_MEAS], smp[SMP.SHAFT] * cp[CP.SHAFT_RAD])
        fb[FB.HAS_LOAD] = 1.0
    elif cp[CP.LOAD_FEEDBACK] == LF_NONE:
        fb[FB.HAS_LOAD] = 0.0
    ctrl = side.ctrl
    torque = control_step(ctrl.kind, ctrl.p, ctrl.s, refk, fb, dt)
    if cp[CP.REV_ON] != 0.0:
        torque += reversal_step(cp[CP.REV:CP.REV + N_REV_P], cs[CS.REV:CS.REV + N_REV_S],
                                refk[RF.V])
    cmd[CMD.SEQ] = smp[SMP.SEQ]
    cmd[CMD.TORQUE] = torque
    cmd[CMD.ENABLE] = 1.0
    cmd[CMD.ESTOP] = 0.0
    return repairs


@njit(cache=True)
def bound_command(cp: np.ndarray, cmd: np.ndarray) -> None:
    """Hold the command's torque within +-``CMD_MAX``, as the rig client does with every
    command it sends (a NaN passes: the batch loop stops on it). The controller step itself
    leaves it unbounded so that the real-time loop's command interlock sees what it asked."""
    lim = cp[CP.CMD_MAX]
    if lim <= 0.0:
        return
    if cmd[CMD.TORQUE] > lim:
        cmd[CMD.TORQUE] = lim
    elif cmd[CMD.TORQUE] < -lim:
        cmd[CMD.TORQUE] = -lim


def new_command() -> np.ndarray:
    return np.zeros(N_COMMAND)
