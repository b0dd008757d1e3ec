"""Interlocks of the real-time loop: limit detectors, the overrun policy, the safe stop.

Layers, outermost last (docs/real-time.md): the loop's overrun policy (one missed deadline
holds the last command, K in a row stop), the detectors below (each with its threshold in the
[safety] section of the configuration), the rig's own communication watchdog, the hard-wired
limit switches. Any trip starts a ramp-down: the reference decelerates from the estimated
velocity to rest within ``ramp_down_accel_m_s2``, holds ``settle_s``, then the drive is
disabled. Detectors that mean the feedback itself is gone (non-finite estimate, no samples, a
sample no sensor could have produced) disable the drive at once: there is nothing to close a
ramp-down loop on. No automatic restart. Whatever the estimator believes, no command leaves the
controller beyond ``max_command_n_m`` (rig/client.py clamps every command it sends).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.params import require_positive
from shaketable.sim.datagram import (
    SMP_ACC,
    SMP_CAM_AGE,
    SMP_CAM_X,
    SMP_ENC,
    SMP_IQ_CMD,
    SMP_IQ_MEAS,
    SMP_SHAFT,
    SMP_STATUS,
    SMP_VD,
    SMP_VQ,
    ST_DRIVE_FAULT,
    ST_LIMIT_NEG,
    ST_LIMIT_POS,
    ST_WATCHDOG,
)

(D_NONE, D_POSITION, D_VELOCITY, D_ACCELERATION, D_COMMAND, D_TRACKING, D_NAN, D_STALE_ENC,
 D_STALE_SHAFT, D_STALE_ACC, D_STALE_CAMERA, D_LIMIT_SWITCH, D_DRIVE, D_RIG_TIMEOUT,
 D_MISSED_DEADLINES, D_INTERRUPT, D_BAD_SAMPLE, D_WATCHDOG) = range(18)
DETECTORS = ("none", "position", "velocity", "acceleration", "command", "tracking_error",
             "nan", "stale_encoder", "stale_shaft_encoder", "stale_accelerometer",
             "stale_camera", "limit_switch", "drive_fault", "rig_timeout", "missed_deadlines",
             "interrupt", "bad_sample", "rig_watchdog")
UNITS = ("", "m", "m/s", "m/s^2", "N m", "m", "", "s", "s", "s", "s", "", "", "s", "cycles",
         "", "", "")
# Detectors after which no ramp-down can be closed (the feedback is gone, or the rig has
# already cut the torque): torque off at once.
IMMEDIATE_OFF = (D_NAN, D_RIG_TIMEOUT, D_DRIVE, D_LIMIT_SWITCH, D_BAD_SAMPLE, D_WATCHDOG)
# A linear encoder reading beyond this many strokes from the centre is no reading of the
# table (its travel ends at the limit switches, one stroke out): the sample is corrupt.
PLAUSIBLE_STROKES = 2.0


@dataclass(frozen=True)
class SafetyParams:
    """[safety]: thresholds of the interlocks, SI units."""

    position_margin_m: float = 0.005  # trip this far inside the rig's limit switches
    max_velocity_m_s: float = 0.25
    max_acceleration_m_s2: float = 40.0
    max_command_n_m: float = 30.0
    max_tracking_error_m: float = 0.025
    stale_sensor_s: float = 0.05  # an encoder unchanged this long while the other one moved
    stale_motion_m: float = 0.0005  # ... by more than this
    stale_camera_s: float = 0.5  # no camera sample for this long
    rig_timeout_s: float = 0.008  # no sample from the rig for this long (< 10 ms)
    missed_deadlines_in_row: int = 3
    ramp_down_accel_m_s2: float = 5.0
    settle_s: float = 0.2
    # Pretest and the ramps around the record.
    pretest_s: float = 1.0
    accel_offset_max_m_s2: float = 0.5
    camera_agree_m: float = 0.002
    timing_budget_s: float = 0.001  # p99 of wake lateness + compute must stay under this
    ramp_velocity_m_s: float = 0.02
    ramp_accel_m_s2: float = 0.5
    ramp_tolerance_m: float = 5e-5

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if name == "missed_deadlines_in_row":
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    from shaketable.errors import ConfigError

                    raise ConfigError(f"safety.missed_deadlines_in_row = {value!r}: expected a "
                                      "whole number >= 1; fix the value")
            else:
                require_positive(f"safety.{name}", value)


# Thresholds array (th) and the detectors' memory (st).
(TH_POS, TH_VEL, TH_ACC, TH_CMD, TH_TRACK, TH_STALE_N, TH_STALE_MOTION, TH_CAM_N, TH_ENC_M,
 TH_SHAFT_M, TH_ACC_CODE_MAX, TH_POS_PLAUSIBLE, TH_NO_VOLTAGES) = range(13)
N_TH = 13
(ST_PREV_ENC, ST_PREV_SHAFT, ST_PREV_ACC, ST_ENC_SAME, ST_SHAFT_SAME, ST_ACC_SAME,
 ST_SHAFT_MOVE, ST_ENC_MOVE, ST_CAM_AGE_N, ST_STARTED) = range(10)
N_ST = 10


def thresholds(p: SafetyParams, stroke_m: float, enc_m: float, shaft_m: float,
               acc_code_max: float, no_voltages: bool = False) -> np.ndarray:
    """The ``th`` array: ``stroke_m`` from the rig's handshake, the encoders' metres per count
    (the shaft's through the nominal screw) and the accelerometer's saturation code;
    ``no_voltages``: the rig said in its handshake that vd, vq are NaN (no voltage monitor)."""
    th = np.zeros(N_TH)
    th[TH_POS] = stroke_m - p.position_margin_m
    th[TH_VEL] = p.max_velocity_m_s
    th[TH_ACC] = p.max_acceleration_m_s2
    th[TH_CMD] = p.max_command_n_m
    th[TH_TRACK] = p.max_tracking_error_m
    th[TH_STALE_N] = round(p.stale_sensor_s / 1e-3)
    th[TH_STALE_MOTION] = p.stale_motion_m
    th[TH_CAM_N] = round(p.stale_camera_s / 1e-3)
    th[TH_ENC_M] = enc_m
    th[TH_SHAFT_M] = shaft_m
    th[TH_ACC_CODE_MAX] = acc_code_max
    th[TH_POS_PLAUSIBLE] = PLAUSIBLE_STROKES * stroke_m
    th[TH_NO_VOLTAGES] = 1.0 if no_voltages else 0.0
    return th


# What ``bad_sample`` found wrong, by its code (0: nothing); the loop adds the run step's jump.
BAD_FIELDS = ("", "iq_cmd", "vd", "vq", "iq_meas", "cam_age", "cam_x", "enc (position, m)",
              "run_step (steps ahead of the loop)")
BAD_RUN_STEP = 8


@njit(cache=True)
def bad_sample(smp: np.ndarray, th: np.ndarray, value: np.ndarray) -> int:
    """The code (``BAD_FIELDS``) of what makes ``smp`` a sample no healthy rig sends, with
    the offending value in ``value[0]``; 0 if none: a non-finite drive monitor or camera age,
    an infinite camera position, a linear encoder beyond the plausible travel. A NaN voltage
    from a rig that said it has no voltage monitor is expected (an infinite one is not)."""
    fields = (SMP_IQ_CMD, SMP_VD, SMP_VQ, SMP_IQ_MEAS, SMP_CAM_AGE)
    for j in range(5):
        if (th[TH_NO_VOLTAGES] != 0.0 and (j == 1 or j == 2)
                and math.isnan(smp[fields[j]])):
            continue
        if not math.isfinite(smp[fields[j]]):
            value[0] = smp[fields[j]]
            return j + 1
    if math.isinf(smp[SMP_CAM_X]):
        value[0] = smp[SMP_CAM_X]
        return 6
    x_enc = smp[SMP_ENC] * th[TH_ENC_M]
    if abs(x_enc) > th[TH_POS_PLAUSIBLE]:
        value[0] = x_enc
        return 7
    return 0


@njit(cache=True)
def check(smp: np.ndarray, steps: int, fb: np.ndarray, xref: float, torque: float,
          th: np.ndarray, st: np.ndarray, value: np.ndarray) -> int:
    """The first detector tripped by this cycle (D_NONE if none), its value in ``value[0]``.

    ``steps``: run steps since the previous checked sample (1, more after a lost sample).
    """
    status = int(smp[SMP_STATUS])
    if status & (ST_LIMIT_POS | ST_LIMIT_NEG):
        value[0] = status
        return D_LIMIT_SWITCH
    if status & ST_DRIVE_FAULT:
        value[0] = status
        return D_DRIVE
    if status & ST_WATCHDOG:  # the rig's own: no valid command reached it in time
        value[0] = status
        return D_WATCHDOG
    if bad_sample(smp, th, value) != 0:
        return D_BAD_SAMPLE
    for i in range(3):
        if not math.isfinite(fb[i]):
            value[0] = fb[i]
            return D_NAN
    if not math.isfinite(torque):
        value[0] = torque
        return D_NAN
    enc = smp[SMP_ENC]
    shaft = smp[SMP_SHAFT]
    acc = smp[SMP_ACC]
    x_enc = enc * th[TH_ENC_M]
    if abs(x_enc) > th[TH_POS]:
        value[0] = x_enc
        return D_POSITION
    if abs(fb[0]) > th[TH_POS]:
        value[0] = fb[0]
        return D_POSITION
    if abs(fb[1]) > th[TH_VEL]:
        value[0] = fb[1]
        return D_VELOCITY
    if abs(fb[2]) > th[TH_ACC]:
        value[0] = fb[2]
        return D_ACCELERATION
    if abs(torque) > th[TH_CMD]:
        value[0] = torque
        return D_COMMAND
    if abs(fb[0] - xref) > th[TH_TRACK]:
        value[0] = fb[0] - xref
        return D_TRACKING
    # Stale sensors: an encoder that does not change while the other one travels; an
    # accelerometer code that repeats (its noise moves it every sample) short of saturation.
    if st[ST_STARTED] < 0.5:
        st[ST_PREV_ENC] = enc
        st[ST_PREV_SHAFT] = shaft
        st[ST_PREV_ACC] = acc
        st[ST_STARTED] = 1.0
    d_enc = abs(enc - st[ST_PREV_ENC]) * th[TH_ENC_M]
    d_shaft = abs(shaft - st[ST_PREV_SHAFT]) * th[TH_SHAFT_M]
    if d_enc == 0.0:
        st[ST_ENC_SAME] += steps
        st[ST_SHAFT_MOVE] += d_shaft
    else:
        st[ST_ENC_SAME] = 0.0
        st[ST_SHAFT_MOVE] = 0.0
    if d_shaft == 0.0:
        st[ST_SHAFT_SAME] += steps
        st[ST_ENC_MOVE] += d_enc
    else:
        st[ST_SHAFT_SAME] = 0.0
        st[ST_ENC_MOVE] = 0.0
    if acc == st[ST_PREV_ACC] and abs(acc) < th[TH_ACC_CODE_MAX]:
        st[ST_ACC_SAME] += steps
    else:
        st[ST_ACC_SAME] = 0.0
    st[ST_PREV_ENC] = enc
    st[ST_PREV_SHAFT] = shaft
    st[ST_PREV_ACC] = acc
    if st[ST_ENC_SAME] >= th[TH_STALE_N] and st[ST_SHAFT_MOVE] > th[TH_STALE_MOTION]:
        value[0] = st[ST_ENC_SAME] * 1e-3
        return D_STALE_ENC
    if st[ST_SHAFT_SAME] >= th[TH_STALE_N] and st[ST_ENC_MOVE] > th[TH_STALE_MOTION]:
        value[0] = st[ST_SHAFT_SAME] * 1e-3
        return D_STALE_SHAFT
    if st[ST_ACC_SAME] >= th[TH_STALE_N]:
        value[0] = st[ST_ACC_SAME] * 1e-3
        return D_STALE_ACC
    if math.isnan(smp[SMP_CAM_X]):
        st[ST_CAM_AGE_N] += steps
    else:
        st[ST_CAM_AGE_N] = 0.0
    if st[ST_CAM_AGE_N] >= th[TH_CAM_N]:
        value[0] = st[ST_CAM_AGE_N] * 1e-3
        return D_STALE_CAMERA
    return D_NONE


def describe(detector: int, value: float, t_s: float, threshold: float | None,
             what: str = "") -> str:
    """The ``safety_stop`` text: detector, value, threshold, when (``what``: the field a
    bad sample had wrong)."""
    name = DETECTORS[detector]
    unit = UNITS[detector]
    if detector in (D_LIMIT_SWITCH, D_DRIVE):
        return (f"{name}: rig status 0x{int(value):02x} at t = {t_s:.3f} s; "
                "torque off at once")
    if detector == D_WATCHDOG:
        within = f" within its {threshold * 1e3:g} ms" if threshold else ""
        return (f"{name}: the rig's watchdog fired (rig status 0x{int(value):02x}: no valid "
                f"command reached it{within}) at t = {t_s:.3f} s; torque off at once")
    if detector == D_BAD_SAMPLE:
        return (f"{name}: {what} = {value:.6g} at t = {t_s:.3f} s; torque off at once (the "
                "rig's sample is no reading of the table)")
    if detector == D_INTERRUPT:
        return f"{name}: a stop was asked for (SIGINT or SIGTERM) at t = {t_s:.3f} s; ramped down"
    v = f"{value:.6g}{' ' + unit if unit else ''}"
    lim = f" (threshold {threshold:.6g}{' ' + unit if unit else ''})" if threshold else ""
    how = ("torque off at once (no feedback to ramp down with)" if detector in IMMEDIATE_OFF
           else "ramped down")
    return f"{name}: {v}{lim} at t = {t_s:.3f} s; {how}"


def ramp_down_ref(x0: float, v0: float, a_max: float, t: float, out: np.ndarray) -> bool:
    """Reference t seconds into a stop from (x0, v0) at deceleration a_max: [x, v, a] in
    ``out``; True once at rest."""
    if v0 == 0.0:
        out[0], out[1], out[2] = x0, 0.0, 0.0
        return True
    s = 1.0 if v0 > 0 else -1.0
    t_stop = abs(v0) / a_max
    if t >= t_stop:
        out[0] = x0 + 0.5 * v0 * t_stop
        out[1] = 0.0
        out[2] = 0.0
        return True
    out[0] = x0 + v0 * t - 0.5 * s * a_max * t * t
    out[1] = v0 - s * a_max * t
    out[2] = -s * a_max
    return False


def cosine_move(x0: float, x1: float, v_max: float, a_max: float, dt: float) -> np.ndarray:
    """A smooth move from rest at x0 to rest at x1 (half-cosine), as a 3 x m [x, v, a] array
    within v_max and a_max; empty when x0 == x1."""
    d = x1 - x0
    if d == 0.0:
        return np.zeros((3, 0))
    duration = max(math.pi * abs(d) / (2 * v_max), math.pi * math.sqrt(abs(d) / (2 * a_max)),
                   0.2)
    m = math.ceil(duration / dt)
    t = np.arange(m) * dt
    w = math.pi / duration
    return np.vstack([x0 + 0.5 * d * (1 - np.cos(w * t)), 0.5 * d * w * np.sin(w * t),
                      0.5 * d * w * w * np.cos(w * t)])
