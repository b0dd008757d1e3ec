"""The shaft encoder standing in for a failed linear encoder.

A real table has two position sensors: the linear encoder on the stage and the motor's shaft
encoder, which reads the stage through the screw (l theta plus the screw's lead error, the
nut's lost motion and the drivetrain's deflection). Full-closed-loop drives fall back to the
shaft encoder when the linear scale fails; the filters do the same. While the linear encoder is
isolated by the fault detector (fault_detection.py) or its samples are missing, the shaft
encoder's l theta is fused in its place with its own variance, the nominal screw's error budget
(``[fault_detection] shaft_position_sd_m``) plus the counts' quantisation. The linear encoder is
still watched meanwhile and taken back on the usual test; the standby is not adapted (its
innovations carry the screw's errors, not the linear encoder's noise) and has no detector of its
own (one fault at a time, as the detector assumes).

The pair of encoders is also a test of its own (:func:`pair_test`): while the linear encoder is
in use, the two must agree within the screw's error budget. A linear encoder drifting slowly is
followed by the filter (it is the most precise channel, so its own innovations stay small) and
shows only against the other sensors; beyond ``pair_threshold_m`` one of the two encoders has
failed, and the camera, the third position sensor, says which when it sides with one of them by
``pair_margin_m``: the linear encoder is then isolated, or the shaft encoder is not used as the
standby while the two disagree. The camera is compared with the two encoders' own readings at
the instant its frame describes (a ring of the pair's readings over the camera's latency), not
with the estimate: the innovation gate keeps the estimate off a linear encoder that has just
jumped, so an estimate-based referee reads a biased linear encoder and a healthy camera as
agreeing, and blames the healthy shaft encoder. Both encoders read the table, the shaft one
through the screw, so the camera sees no more than the lost motion and the drivetrain's
deflection (well inside the margin) between the shaft encoder and the table, and a frame taken
before the disagreement began sides with neither.

Conversely, while the two agree the consistency test does not isolate the linear encoder
(fault_detection.py): two independent position sensors agreeing overrule an estimate that
disagrees with them, which is then what is wrong (a diverging filter otherwise isolates its best
channel).

While the linear encoder is in use the standby is never fused, and the pair test acts only
beyond its threshold, so a run in which the linear encoder is never isolated is the same with or
without them. The anchors Sage-Husa and VB-AKF, which estimate R per channel, run without the
standby.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.fault_detection import isolate_channel

# A camera innovation older than this (three frames) does not referee the encoders.
PAIR_CAMERA_FRESH_S = 0.1


@njit(cache=True)
def _has_shaft_sample(p: np.ndarray, y: np.ndarray, mask: np.ndarray) -> bool:
    """The standby is on and the caller gave a shaft encoder sample at this step."""
    return (p[lo.P_SB_ON] != 0.0 and y.shape[0] > lo.CH_SHAFT and mask[lo.CH_SHAFT] != 0.0
            and math.isfinite(y[lo.CH_SHAFT]))


@njit(cache=True)
def standby_wanted(p: np.ndarray, aux: np.ndarray, y: np.ndarray, mask: np.ndarray) -> bool:
    """True when the shaft encoder's sample should stand in for the linear encoder's."""
    if not _has_shaft_sample(p, y, mask) or aux[lo.A_SB_BAD] != 0.0:
        return False
    encoder_present = mask[lo.CH_ENCODER] != 0.0 and math.isfinite(y[lo.CH_ENCODER])
    return (not encoder_present) or aux[lo.A_FD_FAILED + lo.CH_ENCODER] != 0.0


@njit(cache=True)
def _push_pair_reading(p: np.ndarray, aux: np.ndarray, y: np.ndarray, mask: np.ndarray) -> None:
    """Record this step's linear and shaft readings (NaN where absent) for the referee."""
    if p[lo.P_SB_ON] == 0.0 or y.shape[0] <= lo.CH_SHAFT:
        return
    head = int(aux[lo.A_PAIR_RING_HEAD])
    lin = y[lo.CH_ENCODER] if mask[lo.CH_ENCODER] != 0.0 else math.nan
    shaft = y[lo.CH_SHAFT] if mask[lo.CH_SHAFT] != 0.0 else math.nan
    aux[lo.A_PAIR_RING + 2 * head] = lin
    aux[lo.A_PAIR_RING + 2 * head + 1] = shaft
    aux[lo.A_PAIR_RING_HEAD] = float((head + 1) % lo.N_HIST)
    if aux[lo.A_PAIR_RING_COUNT] < lo.N_HIST:
        aux[lo.A_PAIR_RING_COUNT] += 1.0


@njit(cache=True)
def _pair_reading(aux: np.ndarray, col: int, lag: int) -> float:
    """Encoder ``col`` (0 linear, 1 shaft) ``lag`` steps ago (0: this step's)."""
    row = (int(aux[lo.A_PAIR_RING_HEAD]) - 1 - lag) % lo.N_HIST
    return aux[lo.A_PAIR_RING + 2 * row + col]


@njit(cache=True)
def record_camera(p: np.ndarray, aux: np.ndarray, y_cam: float, lag: float) -> None:
    """The camera's sample (describing ``lag`` steps ago) against each encoder's reading of
    that instant, for the referee; nothing usable when a reading is missing or too old."""
    aux[lo.A_PAIR_ECAM_K] = -1e12
    if p[lo.P_SB_ON] == 0.0:
        return
    j = math.floor(lag)
    if j + 1 >= aux[lo.A_PAIR_RING_COUNT]:
        return
    frac = lag - j
    lin = (1.0 - frac) * _pair_reading(aux, 0, j) + frac * _pair_reading(aux, 0, j + 1)
    shaft = (1.0 - frac) * _pair_reading(aux, 1, j) + frac * _pair_reading(aux, 1, j + 1)
    if not (math.isfinite(lin) and math.isfinite(shaft) and math.isfinite(y_cam)):
        return
    aux[lo.A_PAIR_CAM_LIN] = y_cam - lin
    aux[lo.A_PAIR_CAM_SHAFT] = y_cam - shaft
    aux[lo.A_PAIR_ECAM_K] = aux[lo.A_STEP]


@njit(cache=True)
def pair_test(p: np.ndarray, aux: np.ndarray, y: np.ndarray, mask: np.ndarray) -> None:
    """The linear and the shaft encoder against each other, the camera as referee (module
    docstring). Acts only while the linear encoder is in use and the two disagree."""
    aux[lo.A_PAIR_AGREE] = 0.0
    _push_pair_reading(p, aux, y, mask)
    if p[lo.P_FD_ON] == 0.0 or not _has_shaft_sample(p, y, mask):
        return
    lin, shaft = y[lo.CH_ENCODER], y[lo.CH_SHAFT]
    if not (mask[lo.CH_ENCODER] != 0.0 and math.isfinite(lin)):
        return
    if aux[lo.A_FD_FAILED + lo.CH_ENCODER] != 0.0:
        aux[lo.A_PAIR_N] = 0.0  # out already: the shaft encoder stands in
        return
    if abs(shaft - lin) <= p[lo.P_PAIR_THR]:
        aux[lo.A_PAIR_N] = 0.0
        aux[lo.A_SB_BAD] = 0.0
        aux[lo.A_PAIR_AGREE] = 1.0  # the consistency test may not isolate the linear encoder
        return
    aux[lo.A_PAIR_N] += 1.0
    if aux[lo.A_PAIR_N] < p[lo.P_PAIR_N] or aux[lo.A_FD_FAILED + lo.CH_CAMERA] != 0.0:
        return
    if (aux[lo.A_STEP] - aux[lo.A_PAIR_ECAM_K]) * p[lo.P_DT_S] > PAIR_CAMERA_FRESH_S:
        return
    to_linear = abs(aux[lo.A_PAIR_CAM_LIN])
    to_shaft = abs(aux[lo.A_PAIR_CAM_SHAFT])
    margin = p[lo.P_PAIR_MARGIN]
    if to_shaft + margin < to_linear:
        if aux[lo.A_FD_FAILED + lo.CH_ACCEL] == 0.0:  # one fault at a time
            isolate_channel(aux, lo.CH_ENCODER)
            aux[lo.A_PAIR_N] = 0.0
    elif to_linear + margin < to_shaft:
        aux[lo.A_SB_BAD] = 1.0


@njit(cache=True)
def measurement_variance(p: np.ndarray, R: np.ndarray, c: int) -> float:
    """R of channel c: the (adapted) R[c] of the three channels, the standby's own for it."""
    if c == lo.CH_SHAFT:
        return p[lo.P_SB_R]
    return R[c]
