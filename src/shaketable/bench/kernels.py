"""Compiled batch loops the benchmark times from Python.

Each loop runs ``n`` steps of one kernel over recorded inputs (row ``(start + j) % m``), so the
branches taken are those of a real closed-loop run, and returns a number derived from the
outputs so that the work cannot be optimised away. Timing a whole batch from Python and dividing
by ``n`` removes the interpreter-to-Numba call overhead (~0.3 us) from the per-step figure,
which is what the runner's compiled loop pays too.

Kept to four small kernels on purpose: every new kernel that calls ``estimate_step`` re-links
and re-optimises the whole estimator library on a cold cache (seconds each).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from shaketable.controllers.dispatch import control_step
from shaketable.controllers.fuzzy import fis_eval
from shaketable.estimators.bundles import FilterArrays, Measurement
from shaketable.estimators.dispatch import estimate_step
from shaketable.feedback import FB, N_FB, N_REF
from shaketable.plants.table import drive_and_integrate
from shaketable.sim.timing import unpack_inputs


class DrivenPlant(NamedTuple):
    """The rigid plant behind its drive, as :func:`drive_and_integrate` takes it."""

    p: np.ndarray  # the plant's parameters (plants/table.py)
    x: np.ndarray  # its state
    integ: np.ndarray  # the PI current loop's integrators
    work: np.ndarray  # RK4 scratch (5, len(x))
    vavg: np.ndarray  # out: the period's average (vd, vq)


@njit(cache=True)
def plant_loop(n: int, start: int, plant: DrivenPlant, torque: np.ndarray, dt: float) -> float:
    """n control periods of drive + RK4 sub-steps under recorded torque commands."""
    p, x, integ, work, vavg = plant
    acc = 0.0
    m = torque.shape[0]
    for j in range(n):
        acc += drive_and_integrate(p, x, torque[(start + j) % m], integ, dt, work, vavg)
    return acc + x[0]


@njit(cache=True)
def estimator_loop(n: int, start: int, kind: int, f: FilterArrays, rows: np.ndarray) -> float:
    """n estimator steps; rows as timing.recorded_inputs (``timing.INPUT_ROW``)."""
    ref = np.zeros(N_REF)
    u = np.zeros(3)
    meas = Measurement(np.zeros(3), np.zeros(3), np.zeros(3))
    fb = np.zeros(N_FB)
    acc = 0.0
    m = rows.shape[0]
    for j in range(n):
        unpack_inputs(rows[(start + j) % m], ref, u, meas.y, meas.mask, meas.age)
        estimate_step(kind, f, u, meas, fb)
        acc += fb[FB.V]
    return acc


@njit(cache=True)
def controller_loop(n: int, start: int, kind: int, p: np.ndarray, s: np.ndarray,
                    rows: np.ndarray, dt: float) -> float:
    """n supervisory-controller steps; rows = (REFERENCE, FEEDBACK) recorded from a run."""
    ref = np.zeros(N_REF)
    fb = np.zeros(N_FB)
    acc = 0.0
    m = rows.shape[0]
    for j in range(n):
        row = rows[(start + j) % m]
        for i in range(N_REF):
            ref[i] = row[i]
        for i in range(N_FB):
            fb[i] = row[N_REF + i]
        acc += control_step(kind, p, s, ref, fb, dt)
    return acc


@njit(cache=True)
def fuzzy_loop(n: int, start: int, xs: np.ndarray, resolution: int) -> float:
    """n Table 1 inferences on the (x_v, x_a) pairs of ``xs`` (m, 2)."""
    acc = 0.0
    m = xs.shape[0]
    for j in range(n):
        r = (start + j) % m
        acc += fis_eval(xs[r, 0], xs[r, 1], resolution)
    return acc
