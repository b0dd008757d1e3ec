"""The named bundles of arrays the filter kernels pass each other.

Numba types a named tuple of arrays by its fields' types, so a kernel taking one compiles no
more often than one taking the arrays one by one, and reads them by name (``f.P``, ``m.mask``)
where a positional list of same-shaped arrays would let two be swapped without a complaint.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class FilterArrays(NamedTuple):
    """A filter's parameters and mutable state, as every filter kernel takes them."""

    p: np.ndarray  # parameters (layout.PARAMS)
    x: np.ndarray  # state [id A, iq A, w rad/s, theta rad, T_load N m]
    P: np.ndarray  # its covariance (5, 5)
    Q: np.ndarray  # process noise variances per step (5,), adapted in place
    R: np.ndarray  # measurement noise variances (3,), adapted in place
    aux: np.ndarray  # further state (layout.AUX)


class Measurement(NamedTuple):
    """The channels of one step (layout.CHANNELS, the shaft encoder's standby included)."""

    y: np.ndarray  # the values
    mask: np.ndarray  # 1.0 where y[i] is a new sample
    age: np.ndarray  # s between the instant y[i] describes and t_k


class Gaussian(NamedTuple):
    """A mean and its covariance: a prediction or a posterior."""

    x: np.ndarray  # (5,)
    P: np.ndarray  # (5, 5)


class Innovation(NamedTuple):
    """The channels selected at a step, first ``m`` rows of each (m passed beside it)."""

    idx: np.ndarray  # the channel of each row (int64)
    e: np.ndarray  # its innovation (eq. 41)
    S: np.ndarray  # their innovation covariance, R included (eq. 30; UKF: Pyy)
    PHt: np.ndarray  # P H^T (UKF: Pxy)
    Hsel: np.ndarray  # their sensitivity rows (UKF: the statistical linearisation)
