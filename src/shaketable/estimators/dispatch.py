"""One entry point for every estimator, dispatched by an integer kind (docs/architecture.md).

Placeholder written by the runner's author so the loop compiles before the filters land: only
EST_NONE exists here; the estimators' author replaces this file with the full dispatch.
"""

from __future__ import annotations

import numpy as np
from numba import njit

EST_NONE, EST_EKF, EST_UKF, EST_AEKF, EST_AUKF = 0, 1, 2, 3, 4


@njit(cache=True)
def estimate_step(kind: int, p: np.ndarray, x: np.ndarray, P: np.ndarray, Q: np.ndarray,
                  R: np.ndarray, aux: np.ndarray, u: np.ndarray, y: np.ndarray,
                  mask: np.ndarray, age: np.ndarray, fb: np.ndarray) -> int:
    return 0
