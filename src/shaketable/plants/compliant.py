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
from shaketable.plants.drive import pi_current_step
from shaketable.plants.drivetrain import axial_stiffness, dead_band
from shaketable.plants.friction import stribeck_force, stribeck_signed
from shaketable.plants.table import (
    N_PLANT_P,
    P_BETA,
    P_CS,
    P_FLUX,
    P_J,
    P_KID,
    P_KIQ,
    P_KPD,
    P_KPQ,
    P_KS,
    P_L,
    P_LD,
    P_LQ,
    P_MS,
    P_POLES,
    P_R,
    P_STRUCT,
    P_VMAX,
)

# State layout (the first four as the rigid twin's).
C_ID, C_IQ, C_W, C_THETA, C_XS, C_VS, C_U, C_UD = range(8)
N_COMPLIANT_X = 8

# Parameters beyond the rigid twin's (which keep their slots; P_R and P_FLUX hold the live,
# warm values, P_J the motor-side inertia, P_KT the nameplate Kt the drive divides by).
(Q_MSTAGE, Q_FIXC, Q_SPAN, Q_AE, Q_CAX, Q_HALFGAP, Q_LEADSLOPE, Q_WOBBLE,
 Q_G_FC, Q_G_FS, Q_G_VS, Q_G_VISC, Q_G_VEPS, Q_S_FC, Q_S_FS, Q_S_VS, Q_S_VISC, Q_S_VEPS,
 Q_COG_AMP, Q_COG_N, Q_RIP, Q_RIP_N, Q_ETA_LOSS,
 Q_R20, Q_FLUX20, Q_ALPHA_CU, Q_ALPHA_FLUX, Q_TREF, Q_TAMB, Q_RTH, Q_CTH, Q_TSTART,
 Q_LD_NAME, Q_LQ_NAME, Q_FLUX_NAME,
 Q_OFF_A, Q_OFF_B, Q_INOISE, Q_ILSB, Q_IRANGE, Q_PWM_DELAY,
 Q_M00, Q_M01, Q_M10, Q_M11, Q_MG0, Q_MG1, Q_MC0, Q_MC1, Q_SENS,
 Q_CMD_DELAY) = range(N_PLANT_P, N_PLANT_P + 51)
N_COMPLIANT_P = N_PLANT_P + 51

TWO_PI_3 = 2.0 * math.pi / 3.0


@njit(cache=True)
def nut_position(p: np.ndarray, theta: float) -> tuple[float, float]:
    """(x_nut, dx_nut/dtheta): the lead with its cumulative error and once-a-turn wobble."""
    l1 = p[P_L] * (1.0 + p[Q_LEADSLOPE])
    return l1 * theta + p[Q_WOBBLE] * math.sin(theta), l1 + p[Q_WOBBLE] * math.cos(theta)


@njit(cache=True)
def axial_force(p: np.ndarray, x: np.ndarray) -> tuple[float, float, float, float]:
    """(F_ax, l_eff, K, dz): the drivetrain's force on the stage and its geometry."""
    xn, leff = nut_position(p, x[C_THETA])
    k = axial_stiffness(x[C_XS], p[Q_FIXC], p[Q_SPAN], p[Q_AE])
    dz = dead_band(xn - x[C_XS], p[Q_HALFGAP])
    f = k * dz
    if dz != 0.0:
        f += p[Q_CAX] * (leff * x[C_W] - x[C_VS])
    return f, leff, k, dz


@njit(cache=True)
def compliant_derivative(p: np.ndarray, x: np.ndarray, vd: float, vq: float,
                         dx: np.ndarray) -> None:
    """dx/dt of the compliant plant for held voltages (vd, vq)."""
    i_d, i_q, w, th = x[C_ID], x[C_IQ], x[C_W], x[C_THETA]
    dx[C_ID], dx[C_IQ] = dq_current_rates(p[P_LD], p[P_LQ], p[P_R], p[P_FLUX], p[P_POLES] * w,
                                          i_d, i_q, vd, vq)
    te = dq_torque(p[P_POLES], p[P_FLUX], p[P_LD], p[P_LQ], i_d, i_q)
    te *= 1.0 + p[Q_RIP] * math.sin(p[Q_RIP_N] * p[P_POLES] * th)
    t_cog = p[Q_COG_AMP] * math.sin(p[Q_COG_N] * th)
    f_ax, leff, k, dz = axial_force(p, x)
    t_ax = leff * f_ax
    # One sign for the efficiency loss and the screw's friction: the same regularised sgn(w).
    sgn_w = math.tanh(w / p[Q_S_VEPS])
    t_eff = p[Q_ETA_LOSS] * abs(t_ax) * sgn_w
    t_fs = stribeck_signed(w, sgn_w, p[Q_S_FC], p[Q_S_FS], p[Q_S_VS], p[Q_S_VISC])
    dx[C_W] = (te - t_cog - p[P_BETA] * w - t_ax - t_eff - t_fs) / p[P_J]
    dx[C_THETA] = w
    f_struct = 0.0
    if p[P_STRUCT] > 0.5:
        f_struct = p[P_KS] * x[C_U] + p[P_CS] * x[C_UD]
    f_g = stribeck_force(x[C_VS], p[Q_G_FC], p[Q_G_FS], p[Q_G_VS], p[Q_G_VISC], p[Q_G_VEPS])
    f_grad = 0.5 * k * k / p[Q_AE] * dz * dz
    dvs = (f_ax - f_g + f_struct + f_grad) / p[Q_MSTAGE]
    dx[C_XS] = x[C_VS]
    dx[C_VS] = dvs
    if p[P_STRUCT] > 0.5:
        dx[C_U] = x[C_UD]
        dx[C_UD] = -f_struct / p[P_MS] - dvs
    else:
        dx[C_U] = 0.0
        dx[C_UD] = 0.0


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
    th_e = p[P_POLES] * x[C_THETA]
    c, s = math.cos(th_e), math.sin(th_e)
    c2, s2 = math.cos(th_e - TWO_PI_3), math.sin(th_e - TWO_PI_3)
    ia = x[C_ID] * c - x[C_IQ] * s
    ib = x[C_ID] * c2 - x[C_IQ] * s2
    sigma = p[Q_INOISE]
    ia = _adc(ia + p[Q_OFF_A] + sigma * np.random.standard_normal(), p[Q_ILSB], p[Q_IRANGE])
    ib = _adc(ib + p[Q_OFF_B] + sigma * np.random.standard_normal(), p[Q_ILSB], p[Q_IRANGE])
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
    vd, vq = pi_current_step(iq_ref, id_m, iq_m, x[C_W], integ,
                             p[P_KPD], p[P_KID], p[P_KPQ], p[P_KIQ],
                             p[Q_LD_NAME], p[Q_LQ_NAME], p[P_POLES], p[Q_FLUX_NAME],
                             p[P_VMAX], h)
    if p[Q_PWM_DELAY] > 0.5:
        vd_apply, vq_apply = v_pending[0], v_pending[1]
        v_pending[0], v_pending[1] = vd, vq
        vd, vq = vd_apply, vq_apply
    compliant_rk4(p, x, vd, vq, h, work)
    return vd, vq


@njit(cache=True)
def winding_temperature_step(p: np.ndarray, x: np.ndarray, temp_c: float, dt: float) -> float:
    """Advance the winding temperature over dt and set the live R and lambda from it."""
    r = p[P_R]
    loss = 1.5 * r * (x[C_ID] ** 2 + x[C_IQ] ** 2)
    temp_c += dt * (loss - (temp_c - p[Q_TAMB]) / p[Q_RTH]) / p[Q_CTH]
    set_temperature(p, temp_c)
    return temp_c


@njit(cache=True)
def set_temperature(p: np.ndarray, temp_c: float) -> None:
    d = temp_c - p[Q_TREF]
    p[P_R] = p[Q_R20] * (1.0 + p[Q_ALPHA_CU] * d)
    p[P_FLUX] = p[Q_FLUX20] * (1.0 + p[Q_ALPHA_FLUX] * d)


@njit(cache=True)
def mount_substep(p: np.ndarray, m: np.ndarray, i: int, a_stage: float) -> float:
    """The accelerometer's mount over one sub-step (exact, input held): returns the absolute
    acceleration the sensing element sees. ``m[i:i + 2]`` = [r, r'] the element's motion on
    the mount (an offset rather than a slice: a view per sub-step costs reference counting)."""
    r = p[Q_M00] * m[i] + p[Q_M01] * m[i + 1] + p[Q_MG0] * a_stage
    rd = p[Q_M10] * m[i] + p[Q_M11] * m[i + 1] + p[Q_MG1] * a_stage
    m[i], m[i + 1] = r, rd
    return p[Q_MC0] * r + p[Q_MC1] * rd


def compliant_energy_j(p: np.ndarray, x: np.ndarray) -> float:
    """Kinetic + elastic energy (+ the cogging potential) of the mechanics."""
    e = 0.5 * p[P_J] * x[C_W] ** 2 + 0.5 * p[Q_MSTAGE] * x[C_VS] ** 2
    _, _, k, dz = axial_force(p, x)
    e += 0.5 * k * dz * dz
    if p[Q_COG_N] > 0:
        e -= p[Q_COG_AMP] / p[Q_COG_N] * math.cos(p[Q_COG_N] * x[C_THETA])
    if p[P_STRUCT] > 0.5:
        v_abs = x[C_VS] + x[C_UD]
        e += 0.5 * p[P_MS] * v_abs**2 + 0.5 * p[P_KS] * x[C_U] ** 2
    return float(e)


def axial_mode_hz(p: np.ndarray, x_stage_m: float = 0.0) -> float:
    """The first axial mode of the two-mass drivetrain (no structure, no gap)."""
    k = 1.0 / (p[Q_FIXC] + (p[Q_SPAN] + x_stage_m) / p[Q_AE])
    l = p[P_L] * (1.0 + p[Q_LEADSLOPE])
    return math.sqrt(k * (1.0 / p[Q_MSTAGE] + l * l / p[P_J])) / (2.0 * math.pi)



def mount_coefficients(frequency_hz: float, damping_ratio: float, h: float) -> np.ndarray:
    """[Phi (2x2, row-major), Gamma (2), C (2)] of the mount r'' + 2 z w r' + w^2 r = -a,
    discretised exactly for an input held over h; the element sees C [r, r']."""
    from scipy.linalg import expm

    w = 2.0 * math.pi * frequency_hz
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * damping_ratio * w]])
    aug = np.zeros((3, 3))
    aug[:2, :2] = a
    aug[1, 2] = -1.0
    e = expm(aug * h)
    return np.array([e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2],
                     -w * w, -2.0 * damping_ratio * w])


def pack_compliant(cfg, structure: bool, control_dt_s: float = 1e-3) -> np.ndarray:
    """The realistic twin's parameter array from a TwinConfig (duck-typed): the rigid twin's
    slots first (the drive's gains from the nameplate), then the compliant plant's."""
    table = cfg.table
    base = table.pack(structure, control_dt_s)
    p = np.zeros(N_COMPLIANT_P)
    p[:N_PLANT_P] = base
    m, me, dt_, de = cfg.motor, cfg.motor_effects, cfg.drivetrain, cfg.drive_effects
    l = table.screw_m_per_rad
    p[P_J] = m.rotor_inertia_kg_m2 + dt_.coupling_inertia_kg_m2 + dt_.screw_inertia_kg_m2
    p[Q_MSTAGE] = table.stage.moving_mass_kg
    p[Q_FIXC] = dt_.fixed_compliance_m_per_n
    p[Q_SPAN] = dt_.screw_span_m
    p[Q_AE] = dt_.screw_ae_n
    k0 = dt_.stiffness_n_m(0.0)
    m_motor = p[P_J] / (l * l)
    m_red = m_motor * p[Q_MSTAGE] / (m_motor + p[Q_MSTAGE])
    p[Q_CAX] = 2.0 * dt_.damping_ratio * math.sqrt(k0 * m_red)
    p[Q_HALFGAP] = 0.5 * dt_.lost_motion_m
    p[Q_LEADSLOPE] = dt_.lead_error_slope
    p[Q_WOBBLE] = dt_.lead_wobble_m
    g, sf = cfg.guide_friction, cfg.screw_friction
    p[Q_G_FC], p[Q_G_FS], p[Q_G_VS], p[Q_G_VISC], p[Q_G_VEPS] = (
        g.coulomb, g.static, g.stribeck_velocity, g.viscous, g.regularisation_velocity)
    p[Q_S_FC], p[Q_S_FS], p[Q_S_VS], p[Q_S_VISC], p[Q_S_VEPS] = (
        sf.coulomb, sf.static, sf.stribeck_velocity, sf.viscous, sf.regularisation_velocity)
    kt_nameplate = m.torque_constant_n_m_per_a
    p[Q_COG_AMP] = me.cogging_pct_rated / 100.0 * kt_nameplate * me.rated_current_a
    p[Q_COG_N] = me.cogging_periods_per_rev
    p[Q_RIP] = me.ripple_pct / 100.0
    p[Q_RIP_N] = me.ripple_harmonic
    p[Q_ETA_LOSS] = 1.0 / table.screw.efficiency - 1.0
    p[Q_R20] = m.resistance_ohm * (1.0 + me.resistance_deviation)
    p[Q_FLUX20] = m.flux_wb * (1.0 + me.kt_deviation)
    p[Q_ALPHA_CU] = me.copper_coefficient_per_k
    p[Q_ALPHA_FLUX] = me.magnet_coefficient_per_k
    p[Q_TREF] = me.nameplate_temperature_c
    p[Q_TAMB] = me.ambient_temperature_c
    p[Q_RTH] = me.thermal_resistance_k_per_w
    p[Q_CTH] = me.thermal_capacity_j_per_k
    p[Q_TSTART] = me.start_temperature_c
    p[Q_LD_NAME], p[Q_LQ_NAME], p[Q_FLUX_NAME] = m.ld_h, m.lq_h, m.flux_wb
    p[Q_OFF_A], p[Q_OFF_B] = de.current_offset_a_a, de.current_offset_b_a
    p[Q_INOISE], p[Q_ILSB], p[Q_IRANGE] = (de.current_noise_a, de.current_lsb_a,
                                           de.current_range_a)
    p[Q_PWM_DELAY] = float(de.pwm_delay_samples)
    acc = cfg.accelerometer
    h = control_dt_s / table.substeps(control_dt_s)
    p[Q_M00:Q_MC1 + 1] = mount_coefficients(acc.mount_frequency_hz, acc.mount_damping_ratio, h)
    p[Q_SENS] = 1.0 + acc.scale_factor_error
    p[Q_CMD_DELAY] = float(cfg.latency.total_steps)
    set_temperature(p, me.start_temperature_c)
    _regularise_for_rk4(p, h)
    _check_step(p, h)
    return p


# RK4's real-axis stability bound is 2.78 / h; the friction maps' slope at rest is kept to this.
FRICTION_RATE_H = 1.5


def _regularise_for_rk4(p: np.ndarray, h: float) -> None:
    """Raise a friction map's regularisation velocity where its slope at rest (F_s / v_eps over
    the mass it acts on) would be too stiff for the sub-step: v_eps is a numerical smoothing, not
    a property of the guide, and a heavy-friction, light-inertia plant draw must still run."""
    p[Q_G_VEPS] = max(p[Q_G_VEPS], p[Q_G_FS] * h / (FRICTION_RATE_H * p[Q_MSTAGE]))
    p[Q_S_VEPS] = max(p[Q_S_VEPS], p[Q_S_FS] * h / (FRICTION_RATE_H * p[P_J]))


def _check_step(p: np.ndarray, h: float) -> None:
    """The axial mode against RK4's stability bound (2.78 / h, with margin)."""
    from shaketable.errors import ConfigError

    rate = 2.0 * math.pi * axial_mode_hz(p)
    if rate * h > 2.0:
        raise ConfigError(
            f"drivetrain stiffness puts the axial mode at {rate / (2 * math.pi):.0f} Hz, too "
            f"stiff for the drive's sub-step h = {h:.3g} s (expected 2 pi f h <= 2); soften "
            "the drivetrain or raise drive.current_loop_hz")
