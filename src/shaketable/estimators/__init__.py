"""State estimation: EKF, UKF and their adaptive versions AEKF / AUKF (paper eqs. 28-63), and
the anchors: the paper's adaptive law as written, Sage-Husa and VB-AKF (estimators/anchors.py).

The filters are Numba kernels on flat arrays (:func:`dispatch.estimate_step`, the runner's
entry point); :func:`factory.make_estimator` builds the arrays and a Python ``step``.
See docs/estimation.md.
"""

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)
from shaketable.estimators.dispatch import EST, estimate_step
from shaketable.estimators.factory import (
    ESTIMATOR_KINDS,
    AdaptiveParams,
    EstimatorKernel,
    RobustParams,
    SageHusaParams,
    UKFParams,
    VBParams,
    default_p0,
    default_q,
    default_r,
    make_estimator,
    make_estimator_from_config,
)
from shaketable.estimators.model import EstimatorModelParams

__all__ = [
    "EST",
    "ESTIMATOR_KINDS",
    "AdaptiveParams",
    "EstimatorKernel",
    "EstimatorModelParams",
    "RobustParams",
    "SageHusaParams",
    "UKFParams",
    "VBParams",
    "default_p0",
    "default_q",
    "default_r",
    "estimate_step",
    "make_estimator",
    "make_estimator_from_config",
]
