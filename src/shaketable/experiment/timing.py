"""The cost of one control step (estimator + supervisory controller), measured, not assumed.

The kernels run in a compiled loop over inputs recorded from a real closed-loop run (so the
branches taken are the real ones: camera samples every 33 ms, saturations, adaptation), in
batches timed from Python; the median over batches divided by the batch length is the cost of
one step. This is the paper's Table 7 quantity.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numba import njit

from shaketable.controllers.dispatch import control_step
from shaketable.estimators.dispatch import EST_NONE, estimate_family_step, family_marker


@njit(cache=True)
def unpack_inputs(row: np.ndarray, ref: np.ndarray, u: np.ndarray, y: np.ndarray,
                  mask: np.ndarray, age: np.ndarray) -> None:
    """Split one :func:`recorded_inputs` row into (ref, u, y, mask, age), three values each."""
    for i in range(3):
        ref[i] = row[i]
        u[i] = row[3 + i]
        y[i] = row[6 + i]
        mask[i] = row[9 + i]
        age[i] = row[12 + i]


@njit(cache=True)
def _steps(n: int, start: int, est_family: np.ndarray, est_kind: int, est_p: np.ndarray,
           ex: np.ndarray, eP: np.ndarray, eQ: np.ndarray, eR: np.ndarray, eaux: np.ndarray,
           ctrl_kind: int, cp: np.ndarray, cs: np.ndarray, inputs: np.ndarray,
           dt: float) -> float:
    """n control steps from recorded ``inputs`` rows (ref x3, u x3, y x3, mask x3, age x3)."""
    ref = np.zeros(3)
    u = np.zeros(3)
    y = np.zeros(3)
    mask = np.zeros(3)
    age = np.zeros(3)
    fb = np.zeros(5)
    acc = 0.0
    m = inputs.shape[0]
    for j in range(n):
        unpack_inputs(inputs[(start + j) % m], ref, u, y, mask, age)
        if est_kind == EST_NONE:
            fb[0] = y[0]
            fb[1] = ref[1]
            fb[2] = y[2]
        else:
            estimate_family_step(est_family, est_kind, est_p, ex, eP, eQ, eR, eaux, u, y, mask,
                                 age, fb)
        acc += control_step(ctrl_kind, cp, cs, ref, fb, dt)
    return acc


def recorded_inputs(result: Any) -> np.ndarray:
    """The per-step inputs of estimator and controller, from a run's signals."""
    s = result.signals
    cam = s["cam_x_m"]
    has_cam = np.isfinite(cam)
    n = cam.size
    rows = np.zeros((n, 15))
    rows[:, 0], rows[:, 1], rows[:, 2] = s["x_ref_m"], s["v_ref_m_s"], s["a_ref_m_s2"]
    # vd_v, vq_v at k are the drive's average over the period ending at t_k; iq_ref is k-1's.
    rows[:, 3], rows[:, 4], rows[1:, 5] = s["vd_v"], s["vq_v"], s["iq_ref_a"][:-1]
    rows[:, 6], rows[:, 7], rows[:, 8] = s["enc_x_m"], cam, s["acc_meas_m_s2"]
    rows[:, 9], rows[:, 10], rows[:, 11] = 1.0, has_cam.astype(float), 1.0
    rows[:, 13] = np.where(has_cam, s["cam_age_s"], 0.0)
    return rows


def control_step_cost_us(controller: str, estimator: str, cfg: Any, inputs: np.ndarray,
                         batch: int = 2000, repeats: int = 15) -> float:
    """Median cost of one estimator + controller step, in microseconds (compiled, warm)."""
    from shaketable.experiment.runner import CONTROL_DT_S, build_controller, build_estimator

    ctrl = build_controller(controller, cfg)
    est, _ = build_estimator(estimator, cfg)
    args = (family_marker(est.kind), est.kind, *est.arrays, ctrl.kind, ctrl.arrays[0],
            ctrl.arrays[1], inputs, CONTROL_DT_S)
    _steps(batch, 0, *args)  # compile and warm up
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        _steps(batch, r * batch, *args)
        times.append((time.perf_counter() - t0) / batch)
    return float(np.median(times) * 1e6)
