"""The estimator kernel the runner calls once per control step (docs/architecture.md).

    estimate_step(kind, f, u, meas, fb) -> int

f the filter's arrays (:class:`~shaketable.estimators.bundles.FilterArrays`): p its
parameters, x = [id A, iq A, w rad/s, theta rad, T_load N m], P (5, 5), Q (5,) and R (3,) the
diagonal process (per step) and measurement noise variances, adapted in place by AEKF / AUKF;
aux the further state (history, windows, counters; layout in
:mod:`shaketable.estimators.layout`). u = [vd_avg V, vq_avg V, iq_meas A]; meas the channels
(:class:`~shaketable.estimators.bundles.Measurement`): y = [x_encoder m, x_camera m,
a_accel m/s^2], mask 1.0 where y[i] is a new sample, age the seconds between the instant y[i]
describes and t_k.
fb (out) = [x m, v m/s, a m/s^2, T_load N m, 1.0] from the updated estimate. Returns the number
of covariance repairs made in this step. EST.NONE returns 0 and touches nothing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, types
from numba.extending import overload, register_jitable

from shaketable import choices
from shaketable.estimators.anchors import sage_husa_step, vb_akf_step
from shaketable.estimators.bundles import FilterArrays, Measurement
from shaketable.estimators.common import write_feedback
from shaketable.estimators.ekf import ekf_step
from shaketable.estimators.ukf import ukf_step
from shaketable.slots import codes

# The kinds, numbered in the registry's order: the paper's five (EST.NONE, EST.EKF, EST.UKF,
# EST.AEKF, EST.AUKF), then the anchors (docs/estimation.md): the paper's adaptive law as written
# (EST.AEKF_PAPER, EST.AUKF_PAPER: the AEKF / AUKF kernels, the law chosen by p[P_ADAPT_LAW]),
# EST.SAGE_HUSA and EST.VB_AKF (anchors.py).
EST = codes("Estimator", (name.replace("-", "_") for name in choices.ESTIMATORS))


@njit(cache=True)
def estimate_step(kind: int, f: FilterArrays, u: np.ndarray, meas: Measurement,
                  fb: np.ndarray) -> int:
    if kind == EST.NONE:
        return 0
    # The adaptive flag is a runtime value, not a literal: Numba would compile each filter once
    # per literal (twice the compile time for no speed).
    adaptive = kind in (EST.AEKF, EST.AUKF, EST.AEKF_PAPER, EST.AUKF_PAPER)
    if kind in (EST.EKF, EST.AEKF, EST.AEKF_PAPER):
        n = ekf_step(f, u, meas, adaptive)
    elif kind in (EST.UKF, EST.AUKF, EST.AUKF_PAPER):
        n = ukf_step(f, u, meas, adaptive)
    elif kind == EST.SAGE_HUSA:
        n = sage_husa_step(f, u, meas)
    elif kind == EST.VB_AKF:
        n = vb_akf_step(f, u, meas)
    else:
        raise ValueError("estimate_step: unknown estimator kind (expected 0..8)")
    write_feedback(f.p, f.x, fb)
    return n


# Families: the filter code a run needs. The closed loop passes an empty marker array whose
# dtype names the family, so Numba compiles (and caches) the loop once per family with only
# that family's filter in it: a run with no estimator, or with the UKF, never compiles the EKF.
FAMILY_DTYPES = {"none": np.int8, "ekf": np.int16, "ukf": np.int32, "anchor": np.int64}
FAMILY_OF = {"none": "none", "ekf": "ekf", "aekf": "ekf", "ukf": "ukf", "aukf": "ukf",
             "aekf-paper": "ekf", "aukf-paper": "ukf", "sage-husa": "anchor",
             "vb-akf": "anchor"}
# One estimator of each family: running it compiles the family's loop (cli/warmup.py).
FAMILY_EXAMPLE = {"none": "none", "ekf": "ekf", "ukf": "ukf", "anchor": "sage-husa"}
# Each estimator name's kind: EST numbers choices.ESTIMATORS in their order.
KIND_OF = {name: getattr(EST, name.replace("-", "_").upper()) for name in choices.ESTIMATORS}
_KIND_FAMILY = {KIND_OF[name]: family for name, family in FAMILY_OF.items()}


def family_marker(kind: int) -> np.ndarray:
    """The empty array whose dtype selects ``kind``'s family in :func:`estimate_family_step`."""
    return np.zeros(0, dtype=FAMILY_DTYPES[_KIND_FAMILY[kind]])


class EstimatorArrays(NamedTuple):
    """An estimator as the compiled loop takes it: one argument, its arrays by name."""

    family: np.ndarray  # family_marker(kind)
    kind: int
    p: np.ndarray  # parameters (layout.PARAMS)
    x: np.ndarray  # state [id A, iq A, w rad/s, theta rad, T_load N m]
    P: np.ndarray  # its covariance (5, 5)
    Q: np.ndarray  # process noise variances (5,)
    R: np.ndarray  # measurement noise variances (3,)
    aux: np.ndarray  # further state (layout.AUX)

    @classmethod
    def of(cls, kind: int, arrays: tuple[np.ndarray, ...]) -> EstimatorArrays:
        """From ``kind`` and ``(p, x, P, Q, R, aux)``."""
        return cls(family_marker(kind), kind, *arrays)


def estimate_family_step(est, u, meas, fb):
    """:func:`estimate_step` of ``est`` (:class:`EstimatorArrays`) on ``meas``
    (:class:`~shaketable.estimators.bundles.Measurement`), restricted at compile time to the
    family its marker names."""
    raise NotImplementedError("estimate_family_step runs inside compiled code only")


@register_jitable
def _filter_of(est: EstimatorArrays) -> FilterArrays:
    return FilterArrays(est.p, est.x, est.P, est.Q, est.R, est.aux)


@overload(estimate_family_step, jit_options={"cache": True})
def _estimate_family_step(est, u, meas, fb):
    dtype = est.types[est.fields.index("family")].dtype
    if dtype == types.int16:
        def impl(est, u, meas, fb):
            n = ekf_step(_filter_of(est), u, meas, est.kind in (EST.AEKF, EST.AEKF_PAPER))
            write_feedback(est.p, est.x, fb)
            return n
    elif dtype == types.int32:
        def impl(est, u, meas, fb):
            n = ukf_step(_filter_of(est), u, meas, est.kind in (EST.AUKF, EST.AUKF_PAPER))
            write_feedback(est.p, est.x, fb)
            return n
    elif dtype == types.int64:
        def impl(est, u, meas, fb):
            if est.kind == EST.SAGE_HUSA:
                n = sage_husa_step(_filter_of(est), u, meas)
            else:
                n = vb_akf_step(_filter_of(est), u, meas)
            write_feedback(est.p, est.x, fb)
            return n
    else:
        def impl(est, u, meas, fb):
            return 0
    return impl
