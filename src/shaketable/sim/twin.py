"""The twin as a rig: command in, drive and plant over one period, sensors, sample out.

    twin_sense(k, ...)          the sample at t_k (sensors read the plant, drive monitors)
    twin_apply(k, cmd, ...)     drive and plant over [t_k, t_k+1] under command ``cmd``
    rig_step(k, cmd, tw, smp)   twin_apply then twin_sense(k + 1): one rig step

``tw`` is a :class:`TwinArrays`: the plant's parameters and state, the rig's memory, the
sensors' constants, the pre-drawn noise and the twin's scratch, one argument.

The batch loop (sim/loop.py) and the virtual rig (rig/virtual.py) call the same
functions, so a simulated run and a virtual-rig run are the same twin. Noise comes from
pre-drawn standard normals indexed by the step (``z_acc`` per drive sub-step, ``z_emi`` per
sample, ``z_walk`` per period), so a run is the same whoever drives the twin.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from shaketable.plants.compliant import (
    CX,
    N_COMPLIANT_X,
    QP,
    compliant_derivative,
    compliant_drive_substep,
    measured_currents,
    mount_substep,
    winding_temperature_step,
)
from shaketable.plants.table import N_PLANT_X, PP, PX, current_reference, derivative, drive_substep
from shaketable.sensors.accelerometer import AP, daq_code, rc_filter_substep
from shaketable.sensors.encoder import count
from shaketable.sim.datagram import (
    CMD,
    SMP,
    ST_CURRENT_LIMIT,
    ST_DRIVE_ENABLED,
    ST_LIMIT_NEG,
    ST_LIMIT_POS,
)
from shaketable.sim.latency import MAX_DELAY_STEPS
from shaketable.slots import Layout, Slot, codes

# The twin's memory besides the plant state (rs): the drive's integrators and monitors, the
# accelerometer's filter output and bias walk; then the realistic twin's further memory.
RIG_STATE = Layout("RS_", [
    Slot("RS_INT", 2, "V", "the PI current loop's d and q integrators",
         parts=("rs_int_d", "rs_int_q")),
    Slot("RS_ACC_Y", 1, "m/s^2", "the accelerometer's RC filter output"),
    Slot("RS_BIAS", 1, "m/s^2", "the accelerometer's bias walk"),
    Slot("RS_VD", 1, "V", "average applied d voltage over the last period"),
    Slot("RS_VQ", 1, "V", "average applied q voltage over the last period"),
    Slot("RS_IQREF", 1, "A", "the drive's q current reference of the last period"),
    Slot("RS_ENABLED", 1, "", "the drive was enabled over the last period", "flag"),
    Slot("RS_LIMITED", 1, "", "the command exceeded the drive's current limit", "flag"),
    # the realistic twin only
    Slot("RS_TEMP", 1, "degC", "winding temperature"),
    Slot("RS_MOUNT", 2, "m, m/s", "the accelerometer mount's relative motion and its rate"),
    Slot("RS_VPEND", 2, "V", "the PWM's pending d and q voltages"),
    Slot("RS_IQ_MEAS", 1, "A", "the drive's measured q current"),
    Slot("RS_CMD_HEAD", 1, "", "next write position in the command delay line", "index"),
    Slot("RS_CMDQ", MAX_DELAY_STEPS + 1, "N m", "the command delay line (a ring)"),
])
RS = RIG_STATE.index("RigState")
N_CMDQ = RIG_STATE.slot("RS_CMDQ").size
N_RS = RIG_STATE.n
# The twin's sensor constants (sp).
SENSOR_CONSTANTS = Layout("SP_", [
    Slot("SP_DT", 1, "s", "control period"),
    Slot("SP_ENC_RES_M", 1, "m", "linear encoder's resolution"),
    Slot("SP_SHAFT_RES_RAD", 1, "rad", "shaft encoder's resolution"),
    Slot("SP_STROKE_M", 1, "m", "half stroke: the limit switches' position"),
    Slot("SP_TWIN", 1, "", "TWIN_IDEAL or TWIN_REALISTIC", "code"),
])
SP = SENSOR_CONSTANTS.index("SensorConstants")
N_SP = SENSOR_CONSTANTS.n
TWIN_IDEAL, TWIN_REALISTIC = codes("Twin", ("ideal", "realistic"))
# Ground truth of the twin at t_k (for the log, never for the controller).
TRUTH = Layout("T_", [
    Slot("T_X", 1, "m", "table position"),
    Slot("T_V", 1, "m/s", "table velocity"),
    Slot("T_A", 1, "m/s^2", "table acceleration"),
    Slot("T_SU", 1, "m", "the structure's drift"),
    Slot("T_SA", 1, "m/s^2", "the structure's absolute acceleration"),
    Slot("T_ID", 1, "A", "d current"),
    Slot("T_IQ", 1, "A", "q current"),
])
TR = TRUTH.index("Truth")
N_TRUTH = TRUTH.n


class TwinArrays(NamedTuple):
    """The twin as the compiled loop takes it."""

    plant_p: np.ndarray  # the plant's parameters (plants/table.py or plants/compliant.py)
    xp: np.ndarray  # the plant's state
    rs: np.ndarray  # the rig's memory (RIG_STATE, read as RS.*)
    acc_p: np.ndarray  # the accelerometer's parameters
    sp: np.ndarray  # the sensors' constants (SENSOR_CONSTANTS, SP.*)
    z_acc: np.ndarray  # (n, sub-steps) standard normals of the accelerometer
    z_emi: np.ndarray  # one standard normal per sample: the accelerometer's EMI
    z_walk: np.ndarray  # one standard normal per period: the bias walk
    work: np.ndarray  # (5, len(xp)) RK4 scratch
    dx: np.ndarray  # len(xp) derivative scratch


def sensor_constants(dt_s: float, enc_res_m: float, shaft_res_rad: float,
                     stroke_m: float, twin: int = TWIN_IDEAL) -> np.ndarray:
    sp = SENSOR_CONSTANTS.zeros()
    sp[SP.DT], sp[SP.ENC_RES_M], sp[SP.SHAFT_RES_RAD], sp[SP.STROKE_M] = (
        dt_s, enc_res_m, shaft_res_rad, stroke_m)
    sp[SP.TWIN] = twin
    return sp


@njit(cache=True)
def seed_twin_noise(seed: int) -> None:
    """Seed the generator the realistic twin draws its per-sub-step noise from (Numba's own,
    seeded from the run's seed, so the pre-drawn arrays stay small)."""
    np.random.seed(seed)


def initial_state(plant_p: np.ndarray, twin: int) -> tuple[np.ndarray, np.ndarray]:
    """(plant state, rig state) of a twin at rest at x = 0."""
    rs = RIG_STATE.zeros()
    if twin == TWIN_REALISTIC:
        rs[RS.TEMP] = plant_p[QP.TSTART]
        return np.zeros(N_COMPLIANT_X), rs
    return np.zeros(N_PLANT_X), rs


@njit(cache=True)
def twin_sense(k: int, tw: TwinArrays, smp: np.ndarray) -> None:
    """The sample at t_k: encoders and DAQ read the plant; the drive reports its monitors.

    The linear encoder reads the stage, the shaft encoder the motor: on the rigid twin both
    see l theta, on the realistic one the drivetrain's compliance, lost motion and lead error
    come between them.
    """
    plant_p, xp, rs, acc_p, sp, z_emi = tw.plant_p, tw.xp, tw.rs, tw.acc_p, tw.sp, tw.z_emi
    if sp[SP.TWIN] == TWIN_REALISTIC:
        x = xp[CX.XS]
        iq_meas = rs[RS.IQ_MEAS]
    else:
        x = plant_p[PP.L] * xp[PX.THETA]
        iq_meas = xp[PX.IQ]
    smp[SMP.SEQ] = k
    smp[SMP.T] = k * sp[SP.DT]
    smp[SMP.ENC] = count(x, sp[SP.ENC_RES_M])
    smp[SMP.SHAFT] = count(xp[PX.THETA], sp[SP.SHAFT_RES_RAD])
    smp[SMP.ACC] = daq_code(acc_p, rs[RS.ACC_Y], xp[PX.IQ], z_emi[k])
    smp[SMP.CAM_X] = np.nan
    smp[SMP.CAM_AGE] = 0.0
    smp[SMP.IQ_CMD] = rs[RS.IQREF]
    smp[SMP.VD] = rs[RS.VD]
    smp[SMP.VQ] = rs[RS.VQ]
    smp[SMP.IQ_MEAS] = iq_meas
    status = 0
    if x > sp[SP.STROKE_M]:
        status |= ST_LIMIT_POS
    elif x < -sp[SP.STROKE_M]:
        status |= ST_LIMIT_NEG
    if rs[RS.ENABLED] != 0.0:
        status |= ST_DRIVE_ENABLED
    if rs[RS.LIMITED] != 0.0:
        status |= ST_CURRENT_LIMIT
    smp[SMP.STATUS] = status


@njit(cache=True)
def twin_truth(tw: TwinArrays, out: np.ndarray) -> None:
    """Ground truth at t_k: table x, v, a, the structure's drift and absolute acceleration,
    the dq currents (acceleration under the voltages of the period ending at t_k)."""
    plant_p, xp, rs, sp, dx = tw.plant_p, tw.xp, tw.rs, tw.sp, tw.dx
    if sp[SP.TWIN] == TWIN_REALISTIC:
        compliant_derivative(plant_p, xp, rs[RS.VD], rs[RS.VQ], dx)
        out[TR.X] = xp[CX.XS]
        out[TR.V] = xp[CX.VS]
        out[TR.A] = dx[CX.VS]
        out[TR.SU] = xp[CX.U]
        out[TR.SA] = dx[CX.VS] + dx[CX.UD] if plant_p[PP.STRUCT] != 0.0 else dx[CX.VS]
        out[TR.ID] = xp[CX.ID]
        out[TR.IQ] = xp[CX.IQ]
        return
    l = plant_p[PP.L]
    derivative(plant_p, xp, rs[RS.VD], rs[RS.VQ], dx)
    a = l * dx[PX.W]
    out[TR.X] = l * xp[PX.THETA]
    out[TR.V] = l * xp[PX.W]
    out[TR.A] = a
    out[TR.SU] = xp[PX.U]
    out[TR.SA] = a + dx[PX.UD] if plant_p[PP.STRUCT] != 0.0 else a
    out[TR.ID] = xp[PX.ID]
    out[TR.IQ] = xp[PX.IQ]


@njit(cache=True)
def _accelerometer_substep(plant_p: np.ndarray, rs: np.ndarray, acc_p: np.ndarray,
                           realistic: bool, a_stage: float, bias: float, z: float,
                           h: float) -> None:
    """The accelerometer over one sub-step: on the realistic twin through its resonant mount
    and with its scale error, then the element's clipping and output RC filter."""
    a_in = a_stage
    if realistic:
        a_in = plant_p[QP.SENS] * mount_substep(plant_p, rs, RS.MOUNT, a_stage)
    rs[RS.ACC_Y] = rc_filter_substep(acc_p, rs[RS.ACC_Y], a_in, bias, z, h)


@njit(cache=True)
def twin_apply(k: int, cmd: np.ndarray, tw: TwinArrays) -> None:
    """Drive and plant over [t_k, t_k+1]: the drive's current loop at each sub-step, RK4,
    and the accelerometer; the monitors then describe this period.

    On the realistic twin the command passes the delay line, the drive is the real one
    (measured currents, PWM delay, nameplate decoupling), the plant the compliant one, and the
    winding's temperature moves R and lambda.
    """
    plant_p, xp, rs, acc_p, sp = tw.plant_p, tw.xp, tw.rs, tw.acc_p, tw.sp
    z_acc, z_walk, work, dx = tw.z_acc, tw.z_walk, tw.work, tw.dx
    realistic = sp[SP.TWIN] == TWIN_REALISTIC
    dt = sp[SP.DT]
    nsub = z_acc.shape[1]
    h = dt / nsub
    rs[RS.BIAS] += acc_p[AP.WALK] * math.sqrt(dt) * z_walk[k]
    bias = acc_p[AP.BIAS0] + rs[RS.BIAS]
    enabled = cmd[CMD.ENABLE] > 0.5 and cmd[CMD.ESTOP] < 0.5
    torque = cmd[CMD.TORQUE]
    if realistic:
        # The delay line: the torque computed d periods ago is the one the drive applies now.
        head = int(rs[RS.CMD_HEAD])
        rs[RS.CMDQ + head] = cmd[CMD.TORQUE]
        torque = rs[RS.CMDQ + (head - int(plant_p[QP.CMD_DELAY])) % N_CMDQ]
        rs[RS.CMD_HEAD] = (head + 1) % N_CMDQ
    if not enabled:
        torque = 0.0
    iq_ref = current_reference(plant_p, torque)
    integ = rs[RS.INT:RS.INT + 2]
    vpend = rs[RS.VPEND:RS.VPEND + 2]
    # The table's acceleration at the end of a sub-step is the next sub-step's first RK4
    # stage (work[0]; the voltages do not enter it), so the accelerometer is fed one sub-step
    # late from there and only the last sub-step needs a derivative of its own.
    iw = CX.VS if realistic else PX.W
    scale = 1.0 if realistic else plant_p[PP.L]
    vsum_d = 0.0
    vsum_q = 0.0
    vd = 0.0
    vq = 0.0
    for j in range(nsub):
        if realistic:
            vd, vq = compliant_drive_substep(plant_p, xp, iq_ref, integ, vpend, h, work)
        else:
            vd, vq = drive_substep(plant_p, xp, iq_ref, integ, h, work)
        vsum_d += vd
        vsum_q += vq
        if j > 0:
            _accelerometer_substep(plant_p, rs, acc_p, realistic, scale * work[0, iw], bias,
                                   z_acc[k, j - 1], h)
    if realistic:
        compliant_derivative(plant_p, xp, vd, vq, dx)
    else:
        derivative(plant_p, xp, vd, vq, dx)
    _accelerometer_substep(plant_p, rs, acc_p, realistic, scale * dx[iw], bias,
                           z_acc[k, nsub - 1], h)
    rs[RS.VD] = vsum_d / nsub
    rs[RS.VQ] = vsum_q / nsub
    rs[RS.IQREF] = iq_ref
    rs[RS.ENABLED] = 1.0 if enabled else 0.0
    rs[RS.LIMITED] = 1.0 if abs(torque / plant_p[PP.KT]) > plant_p[PP.IMAX] else 0.0
    if realistic:
        rs[RS.IQ_MEAS] = measured_currents(plant_p, xp)[1]
        rs[RS.TEMP] = winding_temperature_step(plant_p, xp, rs[RS.TEMP], dt)


@njit(cache=True)
def rig_step(k: int, cmd: np.ndarray, tw: TwinArrays, smp: np.ndarray) -> None:
    """One rig step: apply ``cmd`` over [t_k, t_k+1], then write the sample at t_k+1."""
    twin_apply(k, cmd, tw)
    twin_sense(k + 1, tw, smp)

