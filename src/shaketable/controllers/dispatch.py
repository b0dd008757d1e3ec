"""One entry point for every supervisory controller.

Two forms, the same kernels: :func:`control_step` dispatches on an integer kind at run time (tests,
benchmarks, Python callers); :func:`controller_command`, which the compiled loop calls, is
selected at compile time by the class of its :class:`ControllerArrays` argument (one class per
controller, :func:`controller_arrays`), so a run's loop compiles its own controller only. Both
follow the contract of docs/architecture.md.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from shaketable.controllers.fsmc import fsmc_step
from shaketable.controllers.pid import pid_step
from shaketable.controllers.sliding_mode import smc_sign_step, smc_step
from shaketable.controllers.tvc import tvc_step

CTRL_PID, CTRL_SMC, CTRL_SMC_SIGN, CTRL_FSMC, CTRL_TVC = 0, 1, 2, 3, 4


class ControllerArrays(NamedTuple):
    """A controller as the compiled loop takes it: kind, parameters, mutable state."""

    kind: int
    p: np.ndarray
    s: np.ndarray


# One class per controller, the same fields: the class is what selects the kernel at compile time.
class PidArrays(ControllerArrays):
    __slots__ = ()


class SmcArrays(ControllerArrays):
    __slots__ = ()


class SmcSignArrays(ControllerArrays):
    __slots__ = ()


class FsmcArrays(ControllerArrays):
    __slots__ = ()


class TvcArrays(ControllerArrays):
    __slots__ = ()


_CLASS_OF = {CTRL_PID: PidArrays, CTRL_SMC: SmcArrays, CTRL_SMC_SIGN: SmcSignArrays,
             CTRL_FSMC: FsmcArrays, CTRL_TVC: TvcArrays}
_STEP_OF = {PidArrays: pid_step, SmcArrays: smc_step, SmcSignArrays: smc_sign_step,
            FsmcArrays: fsmc_step, TvcArrays: tvc_step}


def controller_arrays(kind: int, p: np.ndarray, s: np.ndarray) -> ControllerArrays:
    """The arrays of controller ``kind`` in the class that selects its kernel."""
    return _CLASS_OF[kind](kind, p, s)


@njit(cache=True)
def control_step(
    kind: int, p: np.ndarray, s: np.ndarray, ref: np.ndarray, fb: np.ndarray, dt: float
) -> float:
    """Torque command T* (N m) of controller ``kind`` for reference ``ref`` and feedback ``fb``."""
    if kind == CTRL_PID:
        return pid_step(p, s, ref, fb, dt)
    if kind == CTRL_SMC:
        return smc_step(p, s, ref, fb, dt)
    if kind == CTRL_SMC_SIGN:
        return smc_sign_step(p, s, ref, fb, dt)
    if kind == CTRL_FSMC:
        return fsmc_step(p, s, ref, fb, dt)
    if kind == CTRL_TVC:
        return tvc_step(p, s, ref, fb, dt)
    return np.nan


def controller_command(ctrl, ref, fb, dt):
    """:func:`control_step` of ``ctrl``, its kernel chosen at compile time by ``ctrl``'s class."""
    raise NotImplementedError("controller_command runs inside compiled code only")


@overload(controller_command, jit_options={"cache": True})
def _controller_command(ctrl, ref, fb, dt):
    step = _STEP_OF.get(getattr(ctrl, "instance_class", None))
    if step is None:
        return None

    def impl(ctrl, ref, fb, dt):
        return step(ctrl.p, ctrl.s, ref, fb, dt)

    return impl
