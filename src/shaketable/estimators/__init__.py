"""State estimation: EKF, UKF and their adaptive versions AEKF / AUKF (paper eqs. 28-63), and
the anchors: the paper's adaptive law as written, Sage-Husa and VB-AKF (estimators/anchors.py).

The filters are Numba kernels on flat arrays (:func:`dispatch.estimate_step`, the runner's
entry point); :func:`factory.make_estimator` builds the arrays and a Python ``step``.
See docs/estimation.md.
"""

from __future__ import annotations

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)
from shaketable._lazy import lazy_getattr

# name -> the module that defines it, imported when the name is first used: a module that
# needs one parameter class (the configuration, the twin's side of a rig) does not decorate
# every filter's kernels
_PUBLIC = {
    "EST": "shaketable.estimators.dispatch",
    "estimate_step": "shaketable.estimators.dispatch",
    "ESTIMATOR_KINDS": "shaketable.estimators.factory",
    "AdaptiveParams": "shaketable.estimators.factory",
    "EstimatorKernel": "shaketable.estimators.factory",
    "RobustParams": "shaketable.estimators.factory",
    "SageHusaParams": "shaketable.estimators.factory",
    "UKFParams": "shaketable.estimators.factory",
    "VBParams": "shaketable.estimators.factory",
    "default_p0": "shaketable.estimators.factory",
    "default_q": "shaketable.estimators.factory",
    "default_r": "shaketable.estimators.factory",
    "make_estimator": "shaketable.estimators.factory",
    "make_estimator_from_config": "shaketable.estimators.factory",
    "EstimatorModelParams": "shaketable.estimators.model",
}

__all__ = sorted(_PUBLIC)


__getattr__ = lazy_getattr("shaketable.estimators", _PUBLIC)


def __dir__() -> list[str]:
    return sorted(set(__all__) | set(globals()))
