"""The compiled 1 kHz closed loop: the controller step and the twin's rig step, composed.

:func:`advance` runs control steps ``k0 .. k1-1`` (docs/architecture.md gives the order within a
step) and writes one column of the log per step. Each step is the controller step
(sim/controller_step.py: sample in, command out) followed by the rig step
(sim/twin.py: command in, next sample out), exactly the split a virtual or a real rig uses.
The Python runner calls it in chunks between camera events, so the camera (a model or rendered
frames) lives outside the compiled code and a progress bar or an interrupt can act between
chunks.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload
from numba.np.numpy_support import from_dtype

from shaketable.estimators.dispatch import FAMILY_DTYPES
from shaketable.estimators.layout import (
    A_FD_FAILED,
    A_LAST_E,
    A_LAST_S,
    A_SB_BAD,
    P_L_M_PER_RAD,
    X_ID,
    X_IQ,
    X_THETA,
    X_W,
)
from shaketable.estimators.linalg import cholesky_lower
from shaketable.feedback import FB, N_REF, RF
from shaketable.plants.table import PX
from shaketable.sim.controller_step import (
    CP,
    CS,
    NW,
    ControllerSide,
    StepWork,
    bound_command,
    controller_step,
    step_work,
)
from shaketable.sim.datagram import CMD, SMP, ST_LIMIT_NEG, ST_LIMIT_POS
from shaketable.sim.faults import FaultArrays, inject_faults
from shaketable.sim.twin import (
    N_TRUTH,
    RS,
    TR,
    TwinArrays,
    rig_step,
    twin_truth,
)
from shaketable.slots import Layout, Slot, codes

# One column per control step k. vd_v and vq_v are the drive's average applied voltages over the
# period ending at t_k (what the estimator takes at k); iq_ref_a and torque_cmd_n_m are set at k.
LOG = Layout("", [
    Slot("T_S", 1, "s", "time t_k"),
    Slot("X_REF_M", 1, "m", "reference position"),
    Slot("V_REF_M_S", 1, "m/s", "reference velocity"),
    Slot("A_REF_M_S2", 1, "m/s^2", "reference acceleration"),
    Slot("X_M", 1, "m", "true table position"),
    Slot("V_M_S", 1, "m/s", "true table velocity"),
    Slot("A_M_S2", 1, "m/s^2", "true table acceleration"),
    Slot("STRUCT_U_M", 1, "m", "the structure's drift"),
    Slot("STRUCT_A_ABS_M_S2", 1, "m/s^2", "the structure's absolute acceleration"),
    Slot("ID_A", 1, "A", "true d-axis current"),
    Slot("IQ_A", 1, "A", "true q-axis current"),
    Slot("IQ_REF_A", 1, "A", "the drive's current reference of the period from t_k"),
    Slot("VD_V", 1, "V", "average applied d voltage of the period ending at t_k"),
    Slot("VQ_V", 1, "V", "average applied q voltage of the period ending at t_k"),
    Slot("TORQUE_CMD_N_M", 1, "N m", "the torque command set at t_k"),
    Slot("ENC_X_M", 1, "m", "linear encoder"),
    Slot("SHAFT_X_M", 1, "m", "shaft encoder, as l theta"),
    Slot("ACC_MEAS_M_S2", 1, "m/s^2", "accelerometer"),
    Slot("CAM_X_M", 1, "m", "camera sample delivered at t_k (NaN: none)"),
    Slot("CAM_AGE_S", 1, "s", "its age"),
    Slot("X_HAT_M", 1, "m", "fed-back position"),
    Slot("V_HAT_M_S", 1, "m/s", "fed-back velocity"),
    Slot("A_HAT_M_S2", 1, "m/s^2", "fed-back acceleration"),
    Slot("TLOAD_HAT_N_M", 1, "N m", "estimated load torque"),
    Slot("R", 3, "", "the filter's measurement variances (m^2, m^2, (m/s^2)^2)",
         parts=("r_enc", "r_cam", "r_acc")),
    Slot("Q", 5, "", "the filter's process variances per step",
         parts=("q_id", "q_iq", "q_w", "q_theta", "q_tload")),
    Slot("COVARIANCE_REPAIRS", 1, "", "covariance repairs so far", "count"),
    Slot("ISOLATED", 3, "", "the channel is isolated by the fault detector", "flag",
         parts=("isolated_encoder", "isolated_camera", "isolated_accel")),
    Slot("NEES", 1, "", "NEES of the four states the twin knows"),
    Slot("NIS", 3, "", "NIS e^2 / S of each channel that had a sample",
         parts=("nis_enc", "nis_cam", "nis_acc")),
    # the shaft encoder withdrawn from standby duty: the encoder pair blames it (standby.py)
    Slot("ISOLATED_SHAFT", 1, "", "the encoder pair blames the shaft encoder", "flag"),
])
LG = LOG.index("LogRows")
SIGNALS: tuple[str, ...] = LOG.entry_names()
S = {name: i for i, name in enumerate(SIGNALS)}
N_SIGNALS = len(SIGNALS)
# The states the twin knows (as id, iq, table velocity l w, table position l theta).
KNOWN_STATES = (X_ID, X_IQ, X_W, X_THETA)
NEES_DOF = len(KNOWN_STATES)

# How a chunk of the loop ended: STATUS.OK, STATUS.LIMIT_SWITCH, STATUS.NONFINITE.
STATUS = codes("LoopStatus", ("ok", "limit_switch", "nonfinite"))


class CameraDelivery(NamedTuple):
    """A camera sample that rides in the sample of step ``step`` (-1: none in this chunk)."""

    step: int
    value_m: float
    age_s: float


class Chunk(NamedTuple):
    """The steps ``k0 .. k1-1`` one call of :func:`advance` runs, and the camera sample that
    rides in one of them (the runner's chunks end at camera events)."""

    k0: int
    k1: int
    camera: CameraDelivery


class LogBuffer(NamedTuple):
    """The log (N_SIGNALS rows) whose column 0 is step ``k0``."""

    data: np.ndarray
    k0: int


@njit(cache=True)
def nees_known_states(truth: np.ndarray, ex: np.ndarray, eP: np.ndarray, l_m: float,
                      w: np.ndarray) -> float:
    """NEES e^T P^-1 e of the four states the twin knows, [id, iq, l w, l theta] (the load
    torque has no counterpart in the twin: it lumps friction, the specimen and model error).

    e is the estimate minus the truth at t_k; P the filter's covariance of those states,
    T P T^T with T = diag(1, 1, l, l) on [id, iq, w, theta]. NaN when P is not positive
    definite (never seen; then no figure is better than a wrong one). ``w`` is the scratch
    :data:`~shaketable.sim.controller_step.NEES_WORK` (the loop allocates nothing per step)."""
    e = w[NW.E]
    e[0] = ex[X_ID] - truth[TR.ID]
    e[1] = ex[X_IQ] - truth[TR.IQ]
    e[2] = l_m * ex[X_W] - truth[TR.V]
    e[3] = l_m * ex[X_THETA] - truth[TR.X]
    sc = w[NW.SCALE]
    sc[0] = 1.0
    sc[1] = 1.0
    sc[2] = l_m
    sc[3] = l_m
    L = w[NW.L:]
    for i in range(4):
        for j in range(i + 1):
            L[i, j] = sc[i] * sc[j] * eP[KNOWN_STATES[i], KNOWN_STATES[j]]
    # Factored in place (cholesky_lower reads each lower entry before it writes it there).
    if not cholesky_lower(L, L, 4):
        return np.nan
    nees = 0.0
    for i in range(4):  # |L^-1 e|^2
        s = e[i]
        for t in range(i):
            s -= L[i, t] * e[t]
        e[i] = s / L[i, i]
        nees += e[i] * e[i]
    return nees


@njit(cache=True)
def log_step(log: np.ndarray, j: int, t: float, refk: np.ndarray, smp: np.ndarray,
             truth: np.ndarray, side: ControllerSide, work: StepWork) -> None:
    """Column j of the log: the step's inputs and outputs (the torque is the command sent,
    ``work.cmd``) and the truth at its instant (the batch loop here; the real-time loop,
    rig/rtloop.py, with the virtual rig's truth). The current reference of the period (row
    IQ_REF_A) is known only after the rig step. It reads the controller step's memory and the
    estimator, not the controller (whose type is the same for every kind), so it compiles
    once per estimator family."""
    cs, est = side.cs, side.est
    y, mask, fb = work.meas.y, work.meas.mask, work.fb
    log[LG.T_S, j] = t
    log[LG.X_REF_M, j] = refk[RF.X]
    log[LG.V_REF_M_S, j] = refk[RF.V]
    log[LG.A_REF_M_S2, j] = refk[RF.A]
    log[LG.X_M, j] = truth[TR.X]
    log[LG.V_M_S, j] = truth[TR.V]
    log[LG.A_M_S2, j] = truth[TR.A]
    log[LG.STRUCT_U_M, j] = truth[TR.SU]
    log[LG.STRUCT_A_ABS_M_S2, j] = truth[TR.SA]
    log[LG.ID_A, j] = truth[TR.ID]
    log[LG.IQ_A, j] = truth[TR.IQ]
    log[LG.VD_V, j] = smp[SMP.VD]
    log[LG.VQ_V, j] = smp[SMP.VQ]
    log[LG.TORQUE_CMD_N_M, j] = work.cmd[CMD.TORQUE]
    log[LG.ENC_X_M, j] = y[0]
    log[LG.SHAFT_X_M, j] = cs[CS.SHAFT_PREV]
    log[LG.ACC_MEAS_M_S2, j] = y[2]
    log[LG.CAM_X_M, j] = y[1]
    log[LG.CAM_AGE_S, j] = smp[SMP.CAM_AGE] if mask[1] != 0.0 else np.nan
    log[LG.X_HAT_M, j] = fb[FB.X]
    log[LG.V_HAT_M_S, j] = fb[FB.V]
    log[LG.A_HAT_M_S2, j] = fb[FB.A]
    log[LG.TLOAD_HAT_N_M, j] = fb[FB.T_LOAD]
    for i in range(3):
        log[LG.R + i, j] = est.R[i]
    for i in range(5):
        log[LG.Q + i, j] = est.Q[i]
    log[LG.COVARIANCE_REPAIRS, j] = cs[CS.REPAIRS]
    log_estimator(log, j, truth, est, work.nees_w)


def log_estimator(log, j, truth, est, nees_w):
    """The rows of the log only a filter fills: isolations, NEES, NIS (0 and NaN without one).

    Chosen at compile time by the estimator's family, so a run without a filter compiles no
    consistency figures."""
    raise NotImplementedError("log_estimator runs inside compiled code only")


@overload(log_estimator, jit_options={"cache": True})
def _log_estimator(log, j, truth, est, nees_w):
    family = est.types[est.fields.index("family")]  # est is the EstimatorArrays' Numba type
    if family.dtype == from_dtype(np.dtype(FAMILY_DTYPES["none"])):
        def no_filter(log, j, truth, est, nees_w):
            for i in range(3):
                log[LG.ISOLATED + i, j] = 0.0
            log[LG.ISOLATED_SHAFT, j] = 0.0

        return no_filter

    def a_filter(log, j, truth, est, nees_w):
        for i in range(3):
            log[LG.ISOLATED + i, j] = est.aux[A_FD_FAILED + i]
        log[LG.ISOLATED_SHAFT, j] = est.aux[A_SB_BAD]
        # consistency: NEES against the truth, NIS e^2 / S of each channel that had a sample
        log[LG.NEES, j] = nees_known_states(truth, est.x, est.P, est.p[P_L_M_PER_RAD], nees_w)
        for i in range(3):
            e = est.aux[A_LAST_E + i]
            s = est.aux[A_LAST_S + i]
            log[LG.NIS + i, j] = e * e / s if math.isfinite(e) and s > 0.0 else np.nan

    return a_filter


def compile_split(tw: TwinArrays, side: ControllerSide, smp: np.ndarray) -> bool:
    """Compile the loop's two halves at once before its first call (sim/compile_ahead.py): the
    twin's kernels in a child process, the controller step here; :func:`advance` then
    compiles only itself and loads both. Returns False where it did nothing."""
    from numba import typeof

    from shaketable.sim.compile_ahead import compile_in_parallel, loop_signatures

    work = step_work()
    refk = np.zeros(N_REF)
    twin_side = loop_signatures({"k": 0, "cmd": work.cmd, "tw": tw, "smp": smp,
                                 "truth": np.zeros(N_TRUTH)})
    sig = tuple(typeof(a) for a in (smp, refk, side, work))
    return compile_in_parallel(twin_side, lambda: controller_step.compile(sig))


@njit(cache=True)
def advance(chunk: Chunk, ref: np.ndarray, tw: TwinArrays, side: ControllerSide,
            faults: FaultArrays, smp: np.ndarray, log: LogBuffer) -> tuple[int, int]:
    """Run steps chunk.k0..chunk.k1-1 from sample ``smp`` (the sample at k0, left holding the
    next one); returns (next step, status). Stops early on a limit switch or a non-finite
    value.

    Step k is logged in column ``k - log.k0``: the log may be a buffer of the latest steps
    (streamed to disk by the runner between calls) rather than the whole run."""
    k0, k1, cam = chunk
    refk = np.zeros(N_REF)
    work = step_work()
    truth = np.zeros(N_TRUTH)
    data, log_k0 = log.data, log.k0
    dt = side.cp[CP.DT]
    for k in range(k0, k1):
        # 1. A camera sample whose delivery time has come rides in the sample at t_k.
        if k == cam.step:
            smp[SMP.CAM_X] = cam.value_m
            smp[SMP.CAM_AGE] = cam.age_s
        # Injected sensor faults act on the finished sample, as a rig would deliver it.
        inject_faults(k, smp, faults)
        # 2-3. Controller step: estimator and supervisory controller, sample in, command out.
        refk[RF.X] = ref[RF.X, k]
        refk[RF.V] = ref[RF.V, k]
        refk[RF.A] = ref[RF.A, k]
        controller_step(smp, refk, side, work)
        bound_command(side.cp, work.cmd)
        torque = work.cmd[CMD.TORQUE]
        # Log the step's inputs and the state at t_k before the plant moves on.
        twin_truth(tw, truth)
        log_step(data, k - log_k0, k * dt, refk, smp, truth, side, work)
        if not math.isfinite(torque):
            data[LG.IQ_REF_A, k - log_k0] = np.nan
            return k + 1, STATUS.NONFINITE
        # 4. Rig step: drive and plant over [t_k, t_k+1], then the sample at t_k+1.
        rig_step(k, work.cmd, tw, smp)
        data[LG.IQ_REF_A, k - log_k0] = tw.rs[RS.IQREF]
        if not (math.isfinite(tw.xp[PX.W]) and math.isfinite(tw.xp[PX.IQ])):
            return k + 1, STATUS.NONFINITE
        # 5. Limit switches (CNY70 at +-stroke) shut the table down.
        if int(smp[SMP.STATUS]) & (ST_LIMIT_POS | ST_LIMIT_NEG):
            return k + 1, STATUS.LIMIT_SWITCH
    return k1, STATUS.OK
