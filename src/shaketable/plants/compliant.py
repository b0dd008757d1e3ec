"""The realistic twin's plant: motor and screw on one side, the stage on the other, joined by
the compliant drivetrain (drivetrain.py), with friction at both, a real drive and a real motor.

State ``[id, iq, w, theta, x_s, v_s, u, u']`` (motor side: currents, shaft speed and angle;
stage position and velocity; the specimen's drift). Mechanics (docs/model.md):

    J_m dw/dt   = Te(1 + r sin(6 p theta)) - T_cog sin(N theta) - beta w - l_eff F_ax
                  - T_eff - T_screw(w)
    M_s dv_s/dt = F_ax - F_guide(v_s) + F_structure + 1/2 K^2/AE dz^2
    F_ax = K(x_s) dz + c (l_eff w - v_s) [in contact],  dz = deadband(x_nut - x_s, gap / 2)
    x_nut = l (1 + e_cum) theta + e_w sin(theta),  l_eff = dx_nut / dtheta

``J_m`` is the rotor with coupling and screw shaft; ``T_eff = (1/xi - 1) |l_eff F_ax|
sgn(w)`` is the screw's efficiency loss (a load-proportional friction, always dissipative, so
that driving the stage costs l F / xi as in eq. 4); the last term of the stage equation is the
force of the position-dependent stiffness (-dU/dx_s for U = K(x_s) dz^2 / 2), which keeps the
energy balance exact. The electrical equations are pmsm.py's, with the motor's true, warm R and
lambda; the drive (below) knows only the nameplate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from shaketable.laws.pmsm import dq_current_rates, dq_torque
from shaketable.laws.rk4 import declare, rk4
from shaketable.plants.drive import CurrentLoop, pi_current_step
from shaketable.plants.drivetrain import axial_stiffness, dead_band
from shaketable.plants.friction import stribeck_force, stribeck_signed
from shaketable.plants.table import N_PLANT_P, PP, plant_motor
from shaketable.slots import Layout, Slot

# The state: the first four as the rigid twin's.
COMPLIANT_STATE = Layout("C_", [
    Slot("C_ID", 1, "A", "d-axis current"),
    Slot("C_IQ", 1, "A", "q-axis current"),
    Slot("C_W", 1, "rad/s", "shaft speed"),
    Slot("C_THETA", 1, "rad", "shaft angle"),
    Slot("C_XS", 1, "m", "stage position"),
    Slot("C_VS", 1, "m/s", "stage velocity"),
    Slot("C_U", 1, "m", "test structure's drift relative to the stage"),
    Slot("C_UD", 1, "m/s", "its rate"),
])
CX = COMPLIANT_STATE.index("CompliantState")
N_COMPLIANT_X = COMPLIANT_STATE.end

# The parameters beyond the rigid twin's, after them in the same array (the rigid ones keep
# their slots; PP.R and PP.FLUX hold the live, warm values, PP.J the motor-side inertia, PP.KT the
# nameplate Kt the drive divides by).
COMPLIANT_PARAMS = Layout("Q_", [
    Slot("Q_MSTAGE", 1, "kg", "the stage's moving mass"),
    Slot("Q_FIXC", 1, "m/N", "compliance of nut, bearings and housing"),
    Slot("Q_SPAN", 1, "m", "fixed bearing to nut with the table at x = 0"),
    Slot("Q_AE", 1, "N", "A E of the screw's root section"),
    Slot("Q_CAX", 1, "N s/m", "axial damping of the drivetrain"),
    Slot("Q_HALFGAP", 1, "m", "half the lost motion"),
    Slot("Q_LEADSLOPE", 1, "", "cumulative lead error per unit travel"),
    Slot("Q_WOBBLE", 1, "m", "once-a-turn lead fluctuation"),
    Slot("Q_G_FC", 1, "N", "guides: Coulomb level"),
    Slot("Q_G_FS", 1, "N", "guides: static level"),
    Slot("Q_G_VS", 1, "m/s", "guides: Stribeck velocity"),
    Slot("Q_G_VISC", 1, "N s/m", "guides: viscous coefficient"),
    Slot("Q_G_VEPS", 1, "m/s", "guides: sign regularisation velocity"),
    Slot("Q_S_FC", 1, "N m", "screw: Coulomb level"),
    Slot("Q_S_FS", 1, "N m", "screw: static level"),
    Slot("Q_S_VS", 1, "rad/s", "screw: Stribeck velocity"),
    Slot("Q_S_VISC", 1, "N m s", "screw: viscous coefficient"),
    Slot("Q_S_VEPS", 1, "rad/s", "screw: sign regularisation velocity"),
    Slot("Q_COG_AMP", 1, "N m", "cogging torque amplitude"),
    Slot("Q_COG_N", 1, "", "cogging periods per turn", "count"),
    Slot("Q_RIP", 1, "", "torque ripple, fraction of the torque"),
    Slot("Q_RIP_N", 1, "", "torque ripple's electrical harmonic", "count"),
    Slot("Q_ETA_LOSS", 1, "", "1 / xi - 1, the screw's efficiency loss"),
    Slot("Q_R20", 1, "ohm", "winding resistance at the nameplate temperature"),
    Slot("Q_FLUX20", 1, "Wb", "flux linkage at the nameplate temperature"),
    Slot("Q_ALPHA_CU", 1, "1/K", "copper's resistance coefficient"),
    Slot("Q_ALPHA_FLUX", 1, "1/K", "the magnets' remanence coefficient"),
    Slot("Q_TREF", 1, "degC", "nameplate temperature"),
    Slot("Q_TAMB", 1, "degC", "ambient temperature"),
    Slot("Q_RTH", 1, "K/W", "winding-to-ambient thermal resistance"),
    Slot("Q_CTH", 1, "J/K", "winding thermal capacity"),
    Slot("Q_TSTART", 1, "degC", "winding temperature at the start"),
    Slot("Q_LD_NAME", 1, "H", "nameplate Ld (the drive's decoupling)"),
    Slot("Q_LQ_NAME", 1, "H", "nameplate Lq"),
    Slot("Q_FLUX_NAME", 1, "Wb", "nameplate flux linkage"),
    Slot("Q_OFF_A", 1, "A", "phase A current sensor offset"),
    Slot("Q_OFF_B", 1, "A", "phase B current sensor offset"),
    Slot("Q_INOISE", 1, "A", "current sensors' noise std"),
    Slot("Q_ILSB", 1, "A", "current ADC's LSB"),
    Slot("Q_IRANGE", 1, "A", "current ADC's full scale"),
    Slot("Q_PWM_DELAY", 1, "", "the PWM applies the voltage one sample late", "flag"),
    Slot("Q_M00", 1, "", "accelerometer mount: Phi[0, 0]"),
    Slot("Q_M01", 1, "s", "Phi[0, 1]"),
    Slot("Q_M10", 1, "1/s", "Phi[1, 0]"),
    Slot("Q_M11", 1, "", "Phi[1, 1]"),
    Slot("Q_MG0", 1, "s^2", "Gamma[0]"),
    Slot("Q_MG1", 1, "s", "Gamma[1]"),
    Slot("Q_MC0", 1, "1/s^2", "C[0]: the element's acceleration from r"),
    Slot("Q_MC1", 1, "1/s", "C[1]: from r'"),
    Slot("Q_SENS", 1, "", "accelerometer's sensitivity, 1 + scale factor error"),
    Slot("Q_CMD_DELAY", 1, "", "command delay in control steps", "count"),
], start=N_PLANT_P)
QP = COMPLIANT_PARAMS.index("CompliantParams")
N_COMPLIANT_P = COMPLIANT_PARAMS.end

TWO_PI_3 = 2.0 * math.pi / 3.0


@njit(cache=True)
def nut_position(p: np.ndarray, theta: float) -> tuple[float, float]:
    """(x_nut, dx_nut/dtheta): the lead with its cumulative error and once-a-turn wobble."""
    l1 = p[PP.L] * (1.0 + p[QP.LEADSLOPE])
    return l1 * theta + p[QP.WOBBLE] * math.sin(theta), l1 + p[QP.WOBBLE] * math.cos(theta)


@njit(cache=True)
def axial_force(p: np.ndarray, x: np.ndarray) -> tuple[float, float, float, float]:
    """(F_ax, l_eff, K, dz): the drivetrain's force on the stage and its geometry."""
    xn, leff = nut_position(p, x[CX.THETA])
    k = axial_stiffness(x[CX.XS], p[QP.FIXC], p[QP.SPAN], p[QP.AE])
    dz = dead_band(xn - x[CX.XS], p[QP.HALFGAP])
    f = k * dz
    if dz != 0.0:
        f += p[QP.CAX] * (leff * x[CX.W] - x[CX.VS])
    return f, leff, k, dz


@njit(cache=True)
def compliant_derivative(p: np.ndarray, x: np.ndarray, vd: float, vq: float,
                         dx: np.ndarray) -> None:
    """dx/dt of the compliant plant for held voltages (vd, vq)."""
    i_d, i_q, w, th = x[CX.ID], x[CX.IQ], x[CX.W], x[CX.THETA]
    dx[CX.ID], dx[CX.IQ] = dq_current_rates(plant_motor(p), w, i_d, i_q, vd, vq)
    te = dq_torque(p[PP.POLES], p[PP.FLUX], p[PP.LD], p[PP.LQ], i_d, i_q)
    te *= 1.0 + p[QP.RIP] * math.sin(p[QP.RIP_N] * p[PP.POLES] * th)
    t_cog = p[QP.COG_AMP] * math.sin(p[QP.COG_N] * th)
    f_ax, leff, k, dz = axial_force(p, x)
    t_ax = leff * f_ax
    # One sign for the efficiency loss and the screw's friction: the same regularised sgn(w).
    sgn_w = math.tanh(w / p[QP.S_VEPS])
    t_eff = p[QP.ETA_LOSS] * abs(t_ax) * sgn_w
    t_fs = stribeck_signed(w, sgn_w, p[QP.S_FC], p[QP.S_FS], p[QP.S_VS], p[QP.S_VISC])
    dx[CX.W] = (te - t_cog - p[PP.BETA] * w - t_ax - t_eff - t_fs) / p[PP.J]
    dx[CX.THETA] = w
    f_struct = 0.0
    if p[PP.STRUCT] != 0.0:
        f_struct = p[PP.KS] * x[CX.U] + p[PP.CS] * x[CX.UD]
    f_g = stribeck_force(x[CX.VS], p[QP.G_FC], p[QP.G_FS], p[QP.G_VS], p[QP.G_VISC], p[QP.G_VEPS])
    f_grad = 0.5 * k * k / p[QP.AE] * dz * dz
    dvs = (f_ax - f_g + f_struct + f_grad) / p[QP.MSTAGE]
    dx[CX.XS] = x[CX.VS]
    dx[CX.VS] = dvs
    if p[PP.STRUCT] != 0.0:
        dx[CX.U] = x[CX.UD]
        dx[CX.UD] = -f_struct / p[PP.MS] - dvs
    else:
        dx[CX.U] = 0.0
        dx[CX.UD] = 0.0


class CompliantPlant(NamedTuple):
    """The compliant plant as an RK4 model (laws/rk4.py): its parameters and held voltages."""

    p: np.ndarray
    vd: float
    vq: float


@njit(cache=True, inline="always")
def _compliant_rates(model: CompliantPlant, x: np.ndarray, dx: np.ndarray) -> None:
    compliant_derivative(model.p, x, model.vd, model.vq, dx)


declare(CompliantPlant, _compliant_rates)


@njit(cache=True)
def compliant_rk4(p: np.ndarray, x: np.ndarray, vd: float, vq: float, h: float,
                  work: np.ndarray) -> None:
    """One classical RK4 step of the compliant plant in place (``work`` is (5, 8))."""
    rk4(CompliantPlant(p, vd, vq), x, h, work, x)


@njit(cache=True)
def _adc(value: float, lsb: float, full_scale: float) -> float:
    if value > full_scale:
        value = full_scale
    elif value < -full_scale:
        value = -full_scale
    return math.floor(value / lsb + 0.5) * lsb


@njit(cache=True)
def measured_currents(p: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    """The drive's (id, iq) from its two phase-current sensors: offsets, noise and the ADC,
    through the inverse and forward Park/Clarke transforms at the electrical angle (so an
    offset becomes a dq ripple at the electrical frequency, as on a real drive)."""
    th_e = p[PP.POLES] * x[CX.THETA]
    c, s = math.cos(th_e), math.sin(th_e)
    c2, s2 = math.cos(th_e - TWO_PI_3), math.sin(th_e - TWO_PI_3)
    ia = x[CX.ID] * c - x[CX.IQ] * s
    ib = x[CX.ID] * c2 - x[CX.IQ] * s2
    sigma = p[QP.INOISE]
    ia = _adc(ia + p[QP.OFF_A] + sigma * np.random.standard_normal(), p[QP.ILSB], p[QP.IRANGE])
    ib = _adc(ib + p[QP.OFF_B] + sigma * np.random.standard_normal(), p[QP.ILSB], p[QP.IRANGE])
    i_alpha = ia
    i_beta = (ia + 2.0 * ib) / math.sqrt(3.0)
    return i_alpha * c + i_beta * s, -i_alpha * s + i_beta * c


@njit(cache=True)
def compliant_drive_substep(p: np.ndarray, x: np.ndarray, iq_ref: float, integ: np.ndarray,
                            v_pending: np.ndarray, h: float,
                            work: np.ndarray) -> tuple[float, float]:
    """One sample of the real drive, then RK4 over h; returns the voltages applied.

    The PI loop acts on the measured currents with nameplate decoupling; with a PWM delay the
    voltage it computes now is applied during the next sample (``v_pending`` carries it).
    """
    id_m, iq_m = measured_currents(p, x)
    cl = CurrentLoop(p[PP.KPD], p[PP.KID], p[PP.KPQ], p[PP.KIQ], p[QP.LD_NAME], p[QP.LQ_NAME],
                     p[PP.POLES], p[QP.FLUX_NAME], p[PP.VMAX])  # nameplate decoupling
    vd, vq = pi_current_step(iq_ref, id_m, iq_m, x[CX.W], integ, cl, h)
    if p[QP.PWM_DELAY] != 0.0:
        vd_apply, vq_apply = v_pending[0], v_pending[1]
        v_pending[0], v_pending[1] = vd, vq
        vd, vq = vd_apply, vq_apply
    compliant_rk4(p, x, vd, vq, h, work)
    return vd, vq


@njit(cache=True)
def winding_temperature_step(p: np.ndarray, x: np.ndarray, temp_c: float, dt: float) -> float:
    """Advance the winding temperature over dt and set the live R and lambda from it."""
    r = p[PP.R]
    loss = 1.5 * r * (x[CX.ID] ** 2 + x[CX.IQ] ** 2)
    temp_c += dt * (loss - (temp_c - p[QP.TAMB]) / p[QP.RTH]) / p[QP.CTH]
    set_temperature(p, temp_c)
    return temp_c


@njit(cache=True)
def set_temperature(p: np.ndarray, temp_c: float) -> None:
    d = temp_c - p[QP.TREF]
    p[PP.R] = p[QP.R20] * (1.0 + p[QP.ALPHA_CU] * d)
    p[PP.FLUX] = p[QP.FLUX20] * (1.0 + p[QP.ALPHA_FLUX] * d)


@njit(cache=True)
def mount_substep(p: np.ndarray, m: np.ndarray, i: int, a_stage: float) -> float:
    """The accelerometer's mount over one sub-step (exact, input held): returns the absolute
    acceleration the sensing element sees. ``m[i:i + 2]`` = [r, r'] the element's motion on
    the mount (an offset rather than a slice: a view per sub-step costs reference counting)."""
    r = p[QP.M00] * m[i] + p[QP.M01] * m[i + 1] + p[QP.MG0] * a_stage
    rd = p[QP.M10] * m[i] + p[QP.M11] * m[i + 1] + p[QP.MG1] * a_stage
    m[i], m[i + 1] = r, rd
    return p[QP.MC0] * r + p[QP.MC1] * rd


def compliant_energy_j(p: np.ndarray, x: np.ndarray) -> float:
    """Kinetic + elastic energy (+ the cogging potential) of the mechanics."""
    e = 0.5 * p[PP.J] * x[CX.W] ** 2 + 0.5 * p[QP.MSTAGE] * x[CX.VS] ** 2
    _, _, k, dz = axial_force(p, x)
    e += 0.5 * k * dz * dz
    if p[QP.COG_N] > 0:
        e -= p[QP.COG_AMP] / p[QP.COG_N] * math.cos(p[QP.COG_N] * x[CX.THETA])
    if p[PP.STRUCT] != 0.0:
        v_abs = x[CX.VS] + x[CX.UD]
        e += 0.5 * p[PP.MS] * v_abs**2 + 0.5 * p[PP.KS] * x[CX.U] ** 2
    return float(e)


def axial_mode_hz(p: np.ndarray, x_stage_m: float = 0.0) -> float:
    """The first axial mode of the two-mass drivetrain (no structure, no gap)."""
    k = 1.0 / (p[QP.FIXC] + (p[QP.SPAN] + x_stage_m) / p[QP.AE])
    l = p[PP.L] * (1.0 + p[QP.LEADSLOPE])
    return math.sqrt(k * (1.0 / p[QP.MSTAGE] + l * l / p[PP.J])) / (2.0 * math.pi)


def _expm(m: np.ndarray) -> np.ndarray:
    """exp(m) of a small, balanced matrix by scaling and squaring: the Taylor series of
    m / 2^s, whose norm is at most 1/2, to 24 terms (the remainder is below 1e-30), squared s
    times."""
    norm = float(np.abs(m).sum(axis=1).max())
    s = max(0, math.ceil(math.log2(2.0 * norm))) if norm > 0.0 else 0
    a = m / 2.0**s
    term = np.eye(m.shape[0])
    e = term.copy()
    for k in range(1, 25):
        term = term @ a / k
        e += term
    for _ in range(s):
        e = e @ e
    return e


def mount_coefficients(frequency_hz: float, damping_ratio: float, h: float) -> np.ndarray:
    """[Phi (2x2, row-major), Gamma (2), C (2)] of the mount r'' + 2 z w r' + w^2 r = -a,
    discretised exactly for an input held over h; the element sees C [r, r'].

    Phi and Gamma are exp([[A, B], [0, 0]] h) (A the oscillator's matrix, B = [0, -1]),
    taken in the oscillator's own time w t and units ([r, r' / w], input a / w^2), where
    every entry is of order w h: SciPy's ``expm`` (a quarter of a second's import, for one
    3x3) gives the same to rounding."""
    w = 2.0 * math.pi * frequency_hz
    z = damping_ratio
    e = _expm(w * h * np.array([[0.0, 1.0, 0.0], [-1.0, -2.0 * z, -1.0], [0.0, 0.0, 0.0]]))
    return np.array([e[0, 0], e[0, 1] / w, e[1, 0] * w, e[1, 1], e[0, 2] / (w * w),
                     e[1, 2] / w, -w * w, -2.0 * z * w])


def pack_compliant(cfg, structure: bool, control_dt_s: float = 1e-3) -> np.ndarray:
    """The realistic twin's parameter array from a TwinConfig (duck-typed): the rigid twin's
    slots first (the drive's gains from the nameplate), then the compliant plant's."""
    table = cfg.table
    base = table.pack(structure, control_dt_s)
    p = np.zeros(N_COMPLIANT_P)
    p[:N_PLANT_P] = base
    m, me, dt_, de = cfg.motor, cfg.motor_effects, cfg.drivetrain, cfg.drive_effects
    l = table.screw_m_per_rad
    p[PP.J] = m.rotor_inertia_kg_m2 + dt_.coupling_inertia_kg_m2 + dt_.screw_inertia_kg_m2
    p[QP.MSTAGE] = table.stage.moving_mass_kg
    p[QP.FIXC] = dt_.fixed_compliance_m_per_n
    p[QP.SPAN] = dt_.screw_span_m
    p[QP.AE] = dt_.screw_ae_n
    k0 = dt_.stiffness_n_m(0.0)
    m_motor = p[PP.J] / (l * l)
    m_red = m_motor * p[QP.MSTAGE] / (m_motor + p[QP.MSTAGE])
    p[QP.CAX] = 2.0 * dt_.damping_ratio * math.sqrt(k0 * m_red)
    p[QP.HALFGAP] = 0.5 * dt_.lost_motion_m
    p[QP.LEADSLOPE] = dt_.lead_error_slope
    p[QP.WOBBLE] = dt_.lead_wobble_m
    g, sf = cfg.guide_friction, cfg.screw_friction
    p[QP.G_FC], p[QP.G_FS], p[QP.G_VS], p[QP.G_VISC], p[QP.G_VEPS] = (
        g.coulomb, g.static, g.stribeck_velocity, g.viscous, g.regularisation_velocity)
    p[QP.S_FC], p[QP.S_FS], p[QP.S_VS], p[QP.S_VISC], p[QP.S_VEPS] = (
        sf.coulomb, sf.static, sf.stribeck_velocity, sf.viscous, sf.regularisation_velocity)
    kt_nameplate = m.torque_constant_n_m_per_a
    p[QP.COG_AMP] = me.cogging_pct_rated / 100.0 * kt_nameplate * me.rated_current_a
    p[QP.COG_N] = me.cogging_periods_per_rev
    p[QP.RIP] = me.ripple_pct / 100.0
    p[QP.RIP_N] = me.ripple_harmonic
    p[QP.ETA_LOSS] = 1.0 / table.screw.efficiency - 1.0
    p[QP.R20] = m.resistance_ohm * (1.0 + me.resistance_deviation)
    p[QP.FLUX20] = m.flux_wb * (1.0 + me.kt_deviation)
    p[QP.ALPHA_CU] = me.copper_coefficient_per_k
    p[QP.ALPHA_FLUX] = me.magnet_coefficient_per_k
    p[QP.TREF] = me.nameplate_temperature_c
    p[QP.TAMB] = me.ambient_temperature_c
    p[QP.RTH] = me.thermal_resistance_k_per_w
    p[QP.CTH] = me.thermal_capacity_j_per_k
    p[QP.TSTART] = me.start_temperature_c
    p[QP.LD_NAME], p[QP.LQ_NAME], p[QP.FLUX_NAME] = m.ld_h, m.lq_h, m.flux_wb
    p[QP.OFF_A], p[QP.OFF_B] = de.current_offset_a_a, de.current_offset_b_a
    p[QP.INOISE], p[QP.ILSB], p[QP.IRANGE] = (de.current_noise_a, de.current_lsb_a,
                                           de.current_range_a)
    p[QP.PWM_DELAY] = float(de.pwm_delay_samples)
    acc = cfg.accelerometer
    h = control_dt_s / table.substeps(control_dt_s)
    p[QP.M00:QP.MC1 + 1] = mount_coefficients(acc.mount_frequency_hz, acc.mount_damping_ratio, h)
    p[QP.SENS] = 1.0 + acc.scale_factor_error
    p[QP.CMD_DELAY] = float(cfg.latency.total_steps)
    # the kernel's Python: called from here, the kernel would be loaded from Numba's cache
    # (about 0.02 s of every process that builds this twin) for two assignments
    set_temperature.py_func(p, me.start_temperature_c)
    _regularise_for_rk4(p, h)
    _check_step(p, h)
    return p


# RK4's real-axis stability bound is 2.78 / h; the friction maps' slope at rest is kept to this.
FRICTION_RATE_H = 1.5


def _regularise_for_rk4(p: np.ndarray, h: float) -> None:
    """Raise a friction map's regularisation velocity where its slope at rest (F_s / v_eps over
    the mass it acts on) would be too stiff for the sub-step: v_eps is a numerical smoothing, not
    a property of the guide, and a heavy-friction, light-inertia plant draw must still run."""
    p[QP.G_VEPS] = max(p[QP.G_VEPS], p[QP.G_FS] * h / (FRICTION_RATE_H * p[QP.MSTAGE]))
    p[QP.S_VEPS] = max(p[QP.S_VEPS], p[QP.S_FS] * h / (FRICTION_RATE_H * p[PP.J]))


def _check_step(p: np.ndarray, h: float) -> None:
    """The axial mode against RK4's stability bound (2.78 / h, with margin)."""
    from shaketable.errors import ConfigError

    rate = 2.0 * math.pi * axial_mode_hz(p)
    if rate * h > 2.0:
        raise ConfigError(
            f"drivetrain stiffness puts the axial mode at {rate / (2 * math.pi):.0f} Hz, too "
            f"stiff for the drive's sub-step h = {h:.3g} s (expected 2 pi f h <= 2); soften "
            "the drivetrain or raise drive.current_loop_hz")
