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

from shaketable.estimators.layout import CH_ACCEL, CH_CAMERA, CH_ENCODER
from shaketable.feedback import N_REF, RF
from shaketable.sim.controller_step import (
    CP,
    ControllerSide,
    StepWork,
    controller_step,
    step_work,
)
from shaketable.sim.datagram import CMD, N_SAMPLE, SMP
from shaketable.slots import Layout, Slot

# One row of :func:`recorded_inputs`: what the controller step took at one step of a run.
INPUT_ROW = Layout("IN_", [
    Slot("IN_REF", N_REF, "m, m/s, m/s^2", "the reference x, v, a (REFERENCE)"),
    Slot("IN_U", 3, "V, V, A", "the drive's monitors vd_avg, vq_avg, iq_ref"),
    Slot("IN_Y", 3, "m, m, m/s^2", "the channels: linear encoder, camera, accelerometer"),
    Slot("IN_MASK", 3, "", "each channel has a sample at this step", "flag"),
    Slot("IN_AGE", 3, "s", "each channel's age"),
    Slot("IN_SHAFT", 1, "m", "the shaft encoder's l theta"),
])
IN = INPUT_ROW.index("InputRow")


@njit(cache=True)
def unpack_inputs(row: np.ndarray, ref: np.ndarray, u: np.ndarray, y: np.ndarray,
                  mask: np.ndarray, age: np.ndarray) -> None:
    """Split one :func:`recorded_inputs` row into (ref, u, y, mask, age), three values each."""
    for i in range(3):
        ref[i] = row[IN.REF + i]
        u[i] = row[IN.U + i]
        y[i] = row[IN.Y + i]
        mask[i] = row[IN.MASK + i]
        age[i] = row[IN.AGE + i]


@njit(cache=True)
def _steps(n: int, start: int, side: ControllerSide, work: StepWork, inputs: np.ndarray,
           smp: np.ndarray) -> float:
    """n calls of the loop's own :func:`controller_step` on samples made from recorded
    ``inputs`` rows (:data:`INPUT_ROW`)."""
    ref = np.zeros(N_REF)
    u = np.zeros(3)
    y = np.zeros(3)
    mask = np.zeros(3)
    age = np.zeros(3)
    acc = 0.0
    m = inputs.shape[0]
    for j in range(n):
        row = inputs[(start + j) % m]
        unpack_inputs(row, ref, u, y, mask, age)
        smp[SMP.SEQ] = start + j
        smp[SMP.ENC] = y[CH_ENCODER] if mask[CH_ENCODER] != 0.0 else np.nan
        smp[SMP.CAM_X] = y[CH_CAMERA] if mask[CH_CAMERA] != 0.0 else np.nan
        smp[SMP.CAM_AGE] = age[CH_CAMERA]
        smp[SMP.ACC] = y[CH_ACCEL] if mask[CH_ACCEL] != 0.0 else np.nan
        smp[SMP.SHAFT] = row[IN.SHAFT]
        smp[SMP.VD] = u[0]
        smp[SMP.VQ] = u[1]
        smp[SMP.IQ_CMD] = u[2]
        smp[SMP.IQ_MEAS] = u[2]  # the reference stands in for the measured current
        controller_step(smp, ref, side, work)
        acc += work.cmd[CMD.TORQUE]
    return acc


def recorded_inputs(result: Any) -> np.ndarray:
    """The per-step inputs of the controller step, from a run's signals: one
    :data:`INPUT_ROW` per step."""
    s = result.signals
    cam = s["cam_x_m"]
    has_cam = np.isfinite(cam)
    n = cam.size
    rows = np.zeros((n, INPUT_ROW.n))
    ref, u, y, mask, age = (rows[:, INPUT_ROW.span(name)]
                            for name in ("IN_REF", "IN_U", "IN_Y", "IN_MASK", "IN_AGE"))
    ref[:, RF.X], ref[:, RF.V], ref[:, RF.A] = s["x_ref_m"], s["v_ref_m_s"], s["a_ref_m_s2"]
    # vd_v, vq_v at k are the drive's average over the period ending at t_k; iq_ref is k-1's.
    u[:, 0], u[:, 1], u[1:, 2] = s["vd_v"], s["vq_v"], s["iq_ref_a"][:-1]
    y[:, CH_ENCODER], y[:, CH_CAMERA], y[:, CH_ACCEL] = s["enc_x_m"], cam, s["acc_meas_m_s2"]
    mask[:, CH_ENCODER], mask[:, CH_CAMERA], mask[:, CH_ACCEL] = 1.0, has_cam.astype(float), 1.0
    age[:, CH_CAMERA] = np.where(has_cam, s["cam_age_s"], 0.0)
    rows[:, IN.SHAFT] = s["shaft_x_m"]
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
