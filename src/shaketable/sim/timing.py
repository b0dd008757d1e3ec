"""The cost of one control step (estimator + supervisory controller), measured, not assumed.

The loop's own compiled controller step (sim/controller_step.py: raw feedback or the
estimator, then the supervisory controller) runs in a compiled loop over samples recorded from a
real closed-loop run (so the branches taken are the real ones: camera samples every 33 ms,
saturations, adaptation), in batches timed from Python; the median over batches divided by
the batch length is the cost of one step. This is the paper's Table 7 quantity.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numba import njit

from shaketable.sim.controller_step import (
    CP,
    ControllerSide,
    StepWork,
    controller_step,
    step_work,
)
from shaketable.sim.datagram import (
    CMD_TORQUE,
    N_SAMPLE,
    SMP_ACC,
    SMP_CAM_AGE,
    SMP_CAM_X,
    SMP_ENC,
    SMP_IQ_CMD,
    SMP_IQ_MEAS,
    SMP_SEQ,
    SMP_SHAFT,
    SMP_VD,
    SMP_VQ,
)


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
def _steps(n: int, start: int, side: ControllerSide, work: StepWork, inputs: np.ndarray,
           smp: np.ndarray) -> float:
    """n calls of the loop's own :func:`controller_step` on samples made from recorded
    ``inputs`` rows (ref x3, u x3, y x3, mask x3, age x3, shaft l theta)."""
    ref = np.zeros(3)
    u = np.zeros(3)
    y = np.zeros(3)
    mask = np.zeros(3)
    age = np.zeros(3)
    acc = 0.0
    m = inputs.shape[0]
    for j in range(n):
        row = inputs[(start + j) % m]
        unpack_inputs(row, ref, u, y, mask, age)
        smp[SMP_SEQ] = start + j
        smp[SMP_ENC] = y[0] if mask[0] != 0.0 else np.nan
        smp[SMP_CAM_X] = y[1] if mask[1] != 0.0 else np.nan
        smp[SMP_CAM_AGE] = age[1]
        smp[SMP_ACC] = y[2] if mask[2] != 0.0 else np.nan
        smp[SMP_SHAFT] = row[15]
        smp[SMP_VD] = u[0]
        smp[SMP_VQ] = u[1]
        smp[SMP_IQ_CMD] = u[2]
        smp[SMP_IQ_MEAS] = u[2]  # the reference stands in for the measured current
        controller_step(smp, ref, side, work)
        acc += work.cmd[CMD_TORQUE]
    return acc


def recorded_inputs(result: Any) -> np.ndarray:
    """The per-step inputs of the controller step, from a run's signals: ref x3, u x3, y x3,
    mask x3, age x3 and the shaft encoder's l theta."""
    s = result.signals
    cam = s["cam_x_m"]
    has_cam = np.isfinite(cam)
    n = cam.size
    rows = np.zeros((n, 16))
    rows[:, 0], rows[:, 1], rows[:, 2] = s["x_ref_m"], s["v_ref_m_s"], s["a_ref_m_s2"]
    # vd_v, vq_v at k are the drive's average over the period ending at t_k; iq_ref is k-1's.
    rows[:, 3], rows[:, 4], rows[1:, 5] = s["vd_v"], s["vq_v"], s["iq_ref_a"][:-1]
    rows[:, 6], rows[:, 7], rows[:, 8] = s["enc_x_m"], cam, s["acc_meas_m_s2"]
    rows[:, 9], rows[:, 10], rows[:, 11] = 1.0, has_cam.astype(float), 1.0
    rows[:, 13] = np.where(has_cam, s["cam_age_s"], 0.0)
    rows[:, 15] = s["shaft_x_m"]
    return rows


def control_step_cost_us(controller: str, estimator: str, cfg: Any, inputs: np.ndarray,
                         batch: int = 2000, repeats: int = 15) -> float:
    """Median cost of one estimator + controller step, in microseconds (compiled, warm)."""
    from shaketable.sim.runner import build_controller, build_estimator, controller_side

    ctrl = build_controller(controller, cfg)
    est, _ = build_estimator(estimator, cfg)
    side = controller_side(cfg, ctrl, est, scales=(1.0, 1.0, 1.0))
    # The recorded channels are in SI units already: unit scales, the shaft as l theta.
    side.cp[CP.SCREW_M_PER_RAD] = 1.0
    args = (side, step_work(), inputs, np.zeros(N_SAMPLE))
    _steps(batch, 0, *args)  # compile and warm up
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        _steps(batch, r * batch, *args)
        times.append((time.perf_counter() - t0) / batch)
    return float(np.median(times) * 1e6)
