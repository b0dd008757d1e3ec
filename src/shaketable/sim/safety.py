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

from shaketable.feedback import FB, N_REF, RF
from shaketable.params import require_positive
from shaketable.sim.datagram import SMP, ST_DRIVE_FAULT, ST_LIMIT_NEG, ST_LIMIT_POS, ST_WATCHDOG
from shaketable.slots import Layout, Slot, codes

DETECTORS = ("none", "position", "velocity", "acceleration", "command", "tracking_error",
             "nan", "stale_encoder", "stale_shaft_encoder", "stale_accelerometer",
             "stale_camera", "limit_switch", "drive_fault", "rig_timeout", "missed_deadlines",
             "interrupt", "bad_sample", "rig_watchdog")
DET = codes("Detector", DETECTORS)
UNITS = ("", "m", "m/s", "m/s^2", "N m", "m", "", "s", "s", "s", "s", "", "", "s", "cycles",
         "", "", "")
# Detectors after which no ramp-down can be closed (the feedback is gone, or the rig has
# already cut the torque): torque off at once.
IMMEDIATE_OFF = (DET.NAN, DET.RIG_TIMEOUT, DET.DRIVE_FAULT, DET.LIMIT_SWITCH, DET.BAD_SAMPLE,
                 DET.RIG_WATCHDOG)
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
THRESHOLDS = Layout("TH_", [
    Slot("TH_POS", 1, "m", "position interlock: this far inside the limit switches"),
    Slot("TH_VEL", 1, "m/s", "velocity interlock"),
    Slot("TH_ACC", 1, "m/s^2", "acceleration interlock"),
    Slot("TH_CMD", 1, "N m", "torque command interlock"),
    Slot("TH_TRACK", 1, "m", "tracking error interlock"),
    Slot("TH_STALE_N", 1, "cycles", "an unchanged sensor for this long is stale", "count"),
    Slot("TH_STALE_MOTION", 1, "m", "... while the other encoder moved by more than this"),
    Slot("TH_CAM_N", 1, "cycles", "no camera sample for this long is stale", "count"),
    Slot("TH_ENC_M", 1, "m", "the linear encoder's metres per count"),
    Slot("TH_SHAFT_M", 1, "m", "the shaft encoder's metres per count at the table"),
    Slot("TH_ACC_CODE_MAX", 1, "", "the accelerometer's code short of saturation"),
    Slot("TH_POS_PLAUSIBLE", 1, "m", "a linear encoder beyond this is no reading of the table"),
    Slot("TH_NO_VOLTAGES", 1, "", "the rig gives no vd, vq (NaN: no voltage monitor)", "flag"),
])
TH = THRESHOLDS.index("Thresholds")
N_TH = THRESHOLDS.n
SAFETY_MEMORY = Layout("SM_", [
    Slot("SM_PREV_ENC", 1, "counts", "the previous sample's linear encoder"),
    Slot("SM_PREV_SHAFT", 1, "counts", "the previous sample's shaft encoder"),
    Slot("SM_PREV_ACC", 1, "codes", "the previous sample's accelerometer code"),
    Slot("SM_ENC_SAME", 1, "cycles", "the linear encoder unchanged for this long", "count"),
    Slot("SM_SHAFT_SAME", 1, "cycles", "the shaft encoder unchanged for this long", "count"),
    Slot("SM_ACC_SAME", 1, "cycles", "the accelerometer code unchanged for this long", "count"),
    Slot("SM_SHAFT_MOVE", 1, "m", "the shaft encoder's travel meanwhile"),
    Slot("SM_ENC_MOVE", 1, "m", "the linear encoder's travel meanwhile"),
    Slot("SM_CAM_AGE_N", 1, "cycles", "cycles without a camera sample", "count"),
    Slot("SM_STARTED", 1, "", "a sample has been seen", "flag"),
])
SM = SAFETY_MEMORY.index("SafetyMemory")
N_ST = SAFETY_MEMORY.n


def thresholds(p: SafetyParams, stroke_m: float, enc_m: float, shaft_m: float,
               acc_code_max: float, no_voltages: bool = False) -> np.ndarray:
    """The ``th`` array: ``stroke_m`` from the rig's handshake, the encoders' metres per count
    (the shaft's through the nominal screw) and the accelerometer's saturation code;
    ``no_voltages``: the rig said in its handshake that vd, vq are NaN (no voltage monitor)."""
    th = THRESHOLDS.zeros()
    th[TH.POS] = stroke_m - p.position_margin_m
    th[TH.VEL] = p.max_velocity_m_s
    th[TH.ACC] = p.max_acceleration_m_s2
    th[TH.CMD] = p.max_command_n_m
    th[TH.TRACK] = p.max_tracking_error_m
    th[TH.STALE_N] = round(p.stale_sensor_s / 1e-3)
    th[TH.STALE_MOTION] = p.stale_motion_m
    th[TH.CAM_N] = round(p.stale_camera_s / 1e-3)
    th[TH.ENC_M] = enc_m
    th[TH.SHAFT_M] = shaft_m
    th[TH.ACC_CODE_MAX] = acc_code_max
    th[TH.POS_PLAUSIBLE] = PLAUSIBLE_STROKES * stroke_m
    th[TH.NO_VOLTAGES] = 1.0 if no_voltages else 0.0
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
    fields = (SMP.IQ_CMD, SMP.VD, SMP.VQ, SMP.IQ_MEAS, SMP.CAM_AGE)
    for j in range(5):
        if (th[TH.NO_VOLTAGES] != 0.0 and (j == 1 or j == 2)
                and math.isnan(smp[fields[j]])):
            continue
        if not math.isfinite(smp[fields[j]]):
            value[0] = smp[fields[j]]
            return j + 1
    if math.isinf(smp[SMP.CAM_X]):
        value[0] = smp[SMP.CAM_X]
        return 6
    x_enc = smp[SMP.ENC] * th[TH.ENC_M]
    if abs(x_enc) > th[TH.POS_PLAUSIBLE]:
        value[0] = x_enc
        return 7
    return 0


@njit(cache=True)
def check(smp: np.ndarray, steps: int, fb: np.ndarray, xref: float, torque: float,
          th: np.ndarray, st: np.ndarray, value: np.ndarray) -> int:
    """The first detector tripped by this cycle (DET.NONE if none), its value in ``value[0]``.

    ``steps``: run steps since the previous checked sample (1, more after a lost sample).
    """
    status = int(smp[SMP.STATUS])
    if status & (ST_LIMIT_POS | ST_LIMIT_NEG):
        value[0] = status
        return DET.LIMIT_SWITCH
    if status & ST_DRIVE_FAULT:
        value[0] = status
        return DET.DRIVE_FAULT
    if status & ST_WATCHDOG:  # the rig's own: no valid command reached it in time
        value[0] = status
        return DET.RIG_WATCHDOG
    if bad_sample(smp, th, value) != 0:
        return DET.BAD_SAMPLE
    for i in range(3):
        if not math.isfinite(fb[i]):
            value[0] = fb[i]
            return DET.NAN
    if not math.isfinite(torque):
        value[0] = torque
        return DET.NAN
    enc = smp[SMP.ENC]
    shaft = smp[SMP.SHAFT]
    acc = smp[SMP.ACC]
    x_enc = enc * th[TH.ENC_M]
    if abs(x_enc) > th[TH.POS]:
        value[0] = x_enc
        return DET.POSITION
    if abs(fb[FB.X]) > th[TH.POS]:
        value[0] = fb[FB.X]
        return DET.POSITION
    if abs(fb[FB.V]) > th[TH.VEL]:
        value[0] = fb[FB.V]
        return DET.VELOCITY
    if abs(fb[FB.A]) > th[TH.ACC]:
        value[0] = fb[FB.A]
        return DET.ACCELERATION
    if abs(torque) > th[TH.CMD]:
        value[0] = torque
        return DET.COMMAND
    if abs(fb[FB.X] - xref) > th[TH.TRACK]:
        value[0] = fb[FB.X] - xref
        return DET.TRACKING_ERROR
    # Stale sensors: an encoder that does not change while the other one travels; an
    # accelerometer code that repeats (its noise moves it every sample) short of saturation.
    if st[SM.STARTED] == 0.0:
        st[SM.PREV_ENC] = enc
        st[SM.PREV_SHAFT] = shaft
        st[SM.PREV_ACC] = acc
        st[SM.STARTED] = 1.0
    d_enc = abs(enc - st[SM.PREV_ENC]) * th[TH.ENC_M]
    d_shaft = abs(shaft - st[SM.PREV_SHAFT]) * th[TH.SHAFT_M]
    if d_enc == 0.0:
        st[SM.ENC_SAME] += steps
        st[SM.SHAFT_MOVE] += d_shaft
    else:
        st[SM.ENC_SAME] = 0.0
        st[SM.SHAFT_MOVE] = 0.0
    if d_shaft == 0.0:
        st[SM.SHAFT_SAME] += steps
        st[SM.ENC_MOVE] += d_enc
    else:
        st[SM.SHAFT_SAME] = 0.0
        st[SM.ENC_MOVE] = 0.0
    if acc == st[SM.PREV_ACC] and abs(acc) < th[TH.ACC_CODE_MAX]:
        st[SM.ACC_SAME] += steps
    else:
        st[SM.ACC_SAME] = 0.0
    st[SM.PREV_ENC] = enc
    st[SM.PREV_SHAFT] = shaft
    st[SM.PREV_ACC] = acc
    if st[SM.ENC_SAME] >= th[TH.STALE_N] and st[SM.SHAFT_MOVE] > th[TH.STALE_MOTION]:
        value[0] = st[SM.ENC_SAME] * 1e-3
        return DET.STALE_ENCODER
    if st[SM.SHAFT_SAME] >= th[TH.STALE_N] and st[SM.ENC_MOVE] > th[TH.STALE_MOTION]:
        value[0] = st[SM.SHAFT_SAME] * 1e-3
        return DET.STALE_SHAFT_ENCODER
    if st[SM.ACC_SAME] >= th[TH.STALE_N]:
        value[0] = st[SM.ACC_SAME] * 1e-3
        return DET.STALE_ACCELEROMETER
    if math.isnan(smp[SMP.CAM_X]):
        st[SM.CAM_AGE_N] += steps
    else:
        st[SM.CAM_AGE_N] = 0.0
    if st[SM.CAM_AGE_N] >= th[TH.CAM_N]:
        value[0] = st[SM.CAM_AGE_N] * 1e-3
        return DET.STALE_CAMERA
    return DET.NONE


def describe(detector: int, value: float, t_s: float, threshold: float | None,
             what: str = "") -> str:
    """The ``safety_stop`` text: detector, value, threshold, when (``what``: the field a
    bad sample had wrong)."""
    name = DETECTORS[detector]
    unit = UNITS[detector]
    if detector in (DET.LIMIT_SWITCH, DET.DRIVE_FAULT):
        return (f"{name}: rig status 0x{int(value):02x} at t = {t_s:.3f} s; "
                "torque off at once")
    if detector == DET.RIG_WATCHDOG:
        within = f" within its {threshold * 1e3:g} ms" if threshold else ""
        return (f"{name}: the rig's watchdog fired (rig status 0x{int(value):02x}: no valid "
                f"command reached it{within}) at t = {t_s:.3f} s; torque off at once")
    if detector == DET.BAD_SAMPLE:
        return (f"{name}: {what} = {value:.6g} at t = {t_s:.3f} s; torque off at once (the "
                "rig's sample is no reading of the table)")
    if detector == DET.INTERRUPT:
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
        out[RF.X], out[RF.V], out[RF.A] = x0, 0.0, 0.0
        return True
    s = 1.0 if v0 > 0 else -1.0
    t_stop = abs(v0) / a_max
    if t >= t_stop:
        out[RF.X] = x0 + 0.5 * v0 * t_stop
        out[RF.V] = 0.0
        out[RF.A] = 0.0
        return True
    out[RF.X] = x0 + v0 * t - 0.5 * s * a_max * t * t
    out[RF.V] = v0 - s * a_max * t
    out[RF.A] = -s * a_max
    return False


def cosine_move(x0: float, x1: float, v_max: float, a_max: float, dt: float) -> np.ndarray:
    """A smooth move from rest at x0 to rest at x1 (half-cosine), as reference rows
    (:data:`~shaketable.feedback.REFERENCE` by m) within v_max and a_max; empty when x0 == x1."""
    d = x1 - x0
    if d == 0.0:
        return np.zeros((N_REF, 0))
    duration = max(math.pi * abs(d) / (2 * v_max), math.pi * math.sqrt(abs(d) / (2 * a_max)),
                   0.2)
    m = math.ceil(duration / dt)
    t = np.arange(m) * dt
    w = math.pi / duration
    return np.vstack([x0 + 0.5 * d * (1 - np.cos(w * t)), 0.5 * d * w * np.sin(w * t),
                      0.5 * d * w * w * np.cos(w * t)])
