"""The classical fourth-order Runge-Kutta step, with the input held over the step.

    k1 = f(x),  k2 = f(x + h/2 k1),  k3 = f(x + h/2 k2),  k4 = f(x + h k3)
    x+ = x + h (k1 + 2 k2 + 2 k3 + k4) / 6

The twin integrates its plant with it over the drive's sub-steps, the filters' model over the
control period (the paper's discretisation of eq. 25's f). A model is a named tuple holding its
parameters and held inputs; the module that defines it declares its right-hand side with
:func:`declare`, and Numba picks that right-hand side at compile time from the tuple's type.
A derivative passed as a function argument instead would make Numba refuse to cache every
kernel that integrates ("dynamic globals"), and the loop would compile in every process.

The integrator and the right-hand sides are inlined into their callers (``inline="always"``):
a call between two compiled functions costs Numba far more than these few operations (the
filters' model's derivative measured 170 ns a call, 6 ns inlined; docs/benchmarks.md).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import overload

__all__ = ["declare", "rates", "rates_jacobian", "rk4", "rk4_tangent"]


def rates(model: Any, x: np.ndarray, dx: np.ndarray) -> None:
    """dx = f(x) of ``model`` (compiled code only; :func:`declare` gives each model's)."""
    raise NotImplementedError("rates() runs in compiled code, for a model declared with declare()")


def rates_jacobian(model: Any, x: np.ndarray, a: np.ndarray) -> None:
    """a = df/dx at x of ``model`` (compiled code only; :func:`declare` gives each model's)."""
    raise NotImplementedError("rates_jacobian() runs in compiled code, for a declared model")


def _is(numba_type: Any, cls: type) -> bool:
    return isinstance(numba_type, types.BaseNamedTuple) and numba_type.instance_class is cls


def declare(cls: type, f: Callable[..., None], jacobian: Callable[..., None] | None = None
            ) -> None:
    """Make ``f(model, x, dx)`` the right-hand side of the model type ``cls``.

    Parameters
    ----------
    cls : type
        A ``typing.NamedTuple`` class; its instances carry the model's parameters and inputs.
    f : numba dispatcher
        ``f(model, x, dx)`` writes dx/dt at x into dx.
    jacobian : numba dispatcher, optional
        ``jacobian(model, x, a)`` writes df/dx at x into the square ``a`` (for
        :func:`rk4_tangent`).
    """

    @overload(rates, inline="always", jit_options={"cache": True})
    def _rates(model, x, dx):
        if _is(model, cls):
            def impl(model, x, dx):
                f(model, x, dx)
            return impl
        return None

    if jacobian is None:
        return

    @overload(rates_jacobian, inline="always", jit_options={"cache": True})
    def _jacobian(model, x, a):
        if _is(model, cls):
            def impl(model, x, a):
                jacobian(model, x, a)
            return impl
        return None


@njit(cache=True, inline="always")
def _stage(x: np.ndarray, c: float, k: np.ndarray, out: np.ndarray) -> None:
    """out = x + c k (the state at which the next stage's slope is taken)."""
    for i in range(x.shape[0]):
        out[i] = x[i] + c * k[i]


# The stages' offsets, in units of h: each stage's slope is taken at x + c h k_prev
STAGE_OFFSETS = (0.0, 0.5, 0.5, 1.0)


@njit(cache=True, inline="always")
def rk4(model: Any, x: np.ndarray, h: float, work: np.ndarray, out: np.ndarray) -> None:
    """One RK4 step of length h from x into ``out`` (``out`` may be ``x``: in place).

    The four stages run in one loop so that the model's right-hand side, inlined, appears in
    the compiled code once rather than four times: Numba types each inlined copy anew, and the
    copies were most of an integrating kernel's compile. The arithmetic is the same (the first
    stage takes its slope at a copy of x; c h is 0.5 h or h, as written out).

    Parameters
    ----------
    model : named tuple
        A model declared with :func:`declare` (its parameters and held inputs).
    x : ndarray, shape (n,)
        The state at the start of the step.
    h : float
        The step (s).
    work : ndarray, shape (5, n) or larger
        Scratch for the four slopes and the stage state.
    out : ndarray, shape (n,)
        Receives the state at the end of the step.
    """
    xs = work[4]
    for s in range(4):
        if s == 0:
            for i in range(x.shape[0]):
                xs[i] = x[i]
        else:
            _stage(x, STAGE_OFFSETS[s] * h, work[s - 1], xs)
        rates(model, xs, work[s])
    k1, k2, k3, k4 = work[0], work[1], work[2], work[3]
    for i in range(x.shape[0]):
        out[i] = x[i] + h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0


@njit(cache=True, inline="always")
def _stage_tangent(a: np.ndarray, d_prev: np.ndarray, c: float, out: np.ndarray) -> None:
    """out = A (I + c D_prev): a stage slope's derivative by the chain rule."""
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            s = a[i, j]
            for t in range(n):
                s += c * a[i, t] * d_prev[t, j]
            out[i, j] = s


@njit(cache=True, inline="always")
def rk4_tangent(model: Any, x: np.ndarray, h: float, work: np.ndarray, out: np.ndarray,
                f_jac: np.ndarray) -> None:
    """:func:`rk4` and its exact Jacobian F = d out / d x (eq. 35).

    The Jacobian is propagated through the four stages (dk2/dx = A(x2) (I + h/2 dk1/dx), ...),
    so F is the derivative of the discrete map the filter uses, not of a continuous-time
    approximation. ``work`` is (6, n, n) with n >= 5 rows of scratch in ``work[0]``.
    """
    n = x.shape[0]
    xs, a = work[0, 4], work[1]
    # one loop over the stages, as in rk4: the right-hand side and its Jacobian inlined once
    for s in range(4):
        if s == 0:
            for i in range(n):
                xs[i] = x[i]
        else:
            _stage(x, STAGE_OFFSETS[s] * h, work[0, s - 1], xs)
        rates(model, xs, work[0, s])
        if s == 0:
            rates_jacobian(model, xs, work[2])
        else:
            rates_jacobian(model, xs, a)
            _stage_tangent(a, work[1 + s], STAGE_OFFSETS[s] * h, work[2 + s])
    k1, k2, k3, k4 = work[0, 0], work[0, 1], work[0, 2], work[0, 3]
    d1, d2, d3, d4 = work[2], work[3], work[4], work[5]
    for i in range(n):
        out[i] = x[i] + h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0
        for j in range(n):
            f_jac[i, j] = h * (d1[i, j] + 2.0 * d2[i, j] + 2.0 * d3[i, j] + d4[i, j]) / 6.0
        f_jac[i, i] += 1.0
