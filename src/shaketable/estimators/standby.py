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

With the linear encoder present and healthy the standby is never used, so a fault-free run is
the same with or without it. The anchors Sage-Husa and VB-AKF, which estimate R per channel,
run without it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo


@njit(cache=True)
def standby_wanted(p: np.ndarray, aux: np.ndarray, y: np.ndarray, mask: np.ndarray) -> bool:
    """True when the shaft encoder's sample should stand in for the linear encoder's."""
    if p[lo.P_SB_ON] < 0.5 or y.shape[0] <= lo.CH_SHAFT:
        return False
    if not (mask[lo.CH_SHAFT] > 0.5 and math.isfinite(y[lo.CH_SHAFT])):
        return False
    encoder_present = mask[lo.CH_ENCODER] > 0.5 and math.isfinite(y[lo.CH_ENCODER])
    return (not encoder_present) or aux[lo.A_FD_FAILED + lo.CH_ENCODER] > 0.5


@njit(cache=True)
def measurement_variance(p: np.ndarray, R: np.ndarray, c: int) -> float:
    """R of channel c: the (adapted) R[c] of the three channels, the standby's own for it."""
    if c == lo.CH_SHAFT:
        return p[lo.P_SB_R]
    return R[c]
