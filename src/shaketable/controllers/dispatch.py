"""One entry point for every supervisory controller.

:func:`control_step` dispatches on an integer kind at run time; the compiled loop calls it with
the fields of :class:`ControllerArrays`, following the contract of docs/architecture.md. The
controller is a run-time choice: chosen at compile time (one loop per controller), warming
every loop compiled ``advance`` and ``controller_step`` five times per estimator family
(docs/benchmarks.md), for a few kernels less in a single run.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from shaketable import choices
from shaketable.controllers.fsmc import fsmc_step
from shaketable.controllers.pid import pid_step
from shaketable.controllers.sliding_mode import smc_sign_step, smc_step
from shaketable.controllers.tvc import tvc_step
from shaketable.slots import codes

# The kinds, numbered in the registry's order: CTRL.PID, CTRL.SMC, CTRL.SMC_SIGN, ...
CTRL = codes("Controller", (name.replace("-", "_") for name in choices.CONTROLLERS))


class ControllerArrays(NamedTuple):
    """A controller as the compiled loop takes it: kind, parameters, mutable state."""

    kind: int
    p: np.ndarray
    s: np.ndarray


@njit(cache=True)
def control_step(
    kind: int, p: np.ndarray, s: np.ndarray, ref: np.ndarray, fb: np.ndarray, dt: float
) -> float:
    """Torque command T* (N m) of controller ``kind`` for reference ``ref`` and feedback ``fb``."""
    if kind == CTRL.PID:
        return pid_step(p, s, ref, fb, dt)
    if kind == CTRL.SMC:
        return smc_step(p, s, ref, fb, dt)
    if kind == CTRL.SMC_SIGN:
        return smc_sign_step(p, s, ref, fb, dt)
    if kind == CTRL.FSMC:
        return fsmc_step(p, s, ref, fb, dt)
    if kind == CTRL.TVC:
        return tvc_step(p, s, ref, fb, dt)
    return np.nan
