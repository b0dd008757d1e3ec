"""The ball-screw shaking table: motor, screw, stage, friction, optional test structure.

Mechanics on the motor shaft (paper eqs. 2-11, with the load terms the paper leaves out):

    J dw/dt = Te - beta w - (l / xi) (F_friction - F_structure),   dtheta/dt = w
    J = j + M l^2 / xi     (eq. 11),  M = m + m1 + payload (eq. 8),  x = l theta,  l = h / (2 pi)

``F_structure = k u + c u'`` is the specimen's base shear (structure.py). The plant state is
``[id, iq, w, theta, u, u']``; the same array shape is used with the structure off (u stays 0).
Integration is classical RK4 over sub-steps of the drive's period with the voltage held.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from shaketable.laws.pmsm import dq_current_rates, dq_torque
from shaketable.laws.rk4 import declare, rk4
from shaketable.laws.screw import reflected_inertia_kg_m2, travel_per_radian_m
from shaketable.params import require_nonnegative, require_positive, require_range
from shaketable.plants.drive import DriveParams, pi_current_step
from shaketable.plants.friction import FrictionParams, coulomb_viscous_force, friction_map
from shaketable.plants.pmsm import MotorParams
from shaketable.plants.structure import StructureParams
from shaketable.units import G


@dataclass(frozen=True)
class ScrewParams:
    lead_m: float = 0.020
    efficiency: float = 0.9

    def __post_init__(self) -> None:
        require_positive("screw.lead_m", self.lead_m)
        require_range("screw.efficiency", self.efficiency, 1e-3, 1.0)


@dataclass(frozen=True)
class StageParams:
    stage_mass_kg: float = 16.75
    carriage_mass_kg: float = 10.0
    payload_kg: float = 0.0

    def __post_init__(self) -> None:
        require_positive("stage.stage_mass_kg", self.stage_mass_kg)
        require_nonnegative("stage.carriage_mass_kg", self.carriage_mass_kg)
        require_nonnegative("stage.payload_kg", self.payload_kg)

    @property
    def moving_mass_kg(self) -> float:
        return self.stage_mass_kg + self.carriage_mass_kg + self.payload_kg


@dataclass(frozen=True)
class LimitsParams:
    stroke_m: float = 0.090
    max_velocity_m_s: float = 0.100
    max_acceleration_m_s2: float = 2.0 * G

    def __post_init__(self) -> None:
        require_positive("limits.stroke_m", self.stroke_m)
        require_positive("limits.max_velocity_m_s", self.max_velocity_m_s)
        require_positive("limits.max_acceleration_m_s2", self.max_acceleration_m_s2)


# Indices into the packed plant parameter array used by the kernels.
(P_LD, P_LQ, P_R, P_POLES, P_FLUX, P_J, P_BETA, P_L, P_XI, P_FC, P_CV, P_VS, P_MS, P_KS, P_CS,
 P_STRUCT, P_VMAX, P_IMAX, P_KPD, P_KID, P_KPQ, P_KIQ, P_NSUB, P_KT) = range(24)
N_PLANT_P = 24
# Plant state layout.
X_ID, X_IQ, X_W, X_THETA, X_U, X_UD = range(6)
N_PLANT_X = 6


@dataclass(frozen=True)
class TableParams:
    """Everything the twin's mechanics and drive need (the TOML sections of data/table.toml)."""

    motor: MotorParams = field(default_factory=MotorParams)
    screw: ScrewParams = field(default_factory=ScrewParams)
    stage: StageParams = field(default_factory=StageParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    drive: DriveParams = field(default_factory=DriveParams)
    structure: StructureParams = field(default_factory=StructureParams)
    limits: LimitsParams = field(default_factory=LimitsParams)

    @property
    def screw_m_per_rad(self) -> float:
        """l = h / (2 pi): table travel per shaft radian."""
        return travel_per_radian_m(self.screw.lead_m)

    @property
    def reflected_inertia_kg_m2(self) -> float:
        """J = j + M l^2 / xi (eq. 11) with M the rigidly moving mass (eq. 8)."""
        return reflected_inertia_kg_m2(self.motor.rotor_inertia_kg_m2,
                                       self.stage.moving_mass_kg, self.screw_m_per_rad,
                                       self.screw.efficiency)

    @property
    def torque_limit_n_m(self) -> float:
        return self.motor.torque_constant_n_m_per_a * self.drive.current_limit_a

    def substeps(self, control_dt_s: float) -> int:
        n = round(self.drive.current_loop_hz * control_dt_s)
        if n < 1 or abs(n - self.drive.current_loop_hz * control_dt_s) > 1e-9:
            from shaketable.errors import ConfigError

            raise ConfigError(
                f"drive.current_loop_hz = {self.drive.current_loop_hz}: expected a whole "
                f"multiple of the {1 / control_dt_s:g} Hz control rate; fix the value"
            )
        return n

    def pack(self, structure: bool, control_dt_s: float = 1e-3) -> np.ndarray:
        """The packed parameter array the kernels use."""
        m, d, f, s = self.motor, self.drive, self.friction, self.structure
        wc = 2.0 * np.pi * d.current_bandwidth_hz
        p = np.zeros(N_PLANT_P)
        p[P_LD], p[P_LQ], p[P_R] = m.ld_h, m.lq_h, m.resistance_ohm
        p[P_POLES], p[P_FLUX] = m.pole_pairs, m.flux_wb
        p[P_J], p[P_BETA] = self.reflected_inertia_kg_m2, m.viscous_n_m_s
        p[P_L], p[P_XI] = self.screw_m_per_rad, self.screw.efficiency
        p[P_FC], p[P_CV], p[P_VS] = f.coulomb_n, f.viscous_n_s_m, f.smoothing_m_s
        p[P_MS], p[P_KS], p[P_CS] = s.mass_kg, s.stiffness_n_m, s.damping_n_s_m
        p[P_STRUCT] = 1.0 if structure else 0.0
        p[P_VMAX], p[P_IMAX] = d.voltage_limit_v, d.current_limit_a
        p[P_KPD], p[P_KID] = m.ld_h * wc, m.resistance_ohm * wc
        p[P_KPQ], p[P_KIQ] = m.lq_h * wc, m.resistance_ohm * wc
        p[P_NSUB] = self.substeps(control_dt_s)
        p[P_KT] = m.torque_constant_n_m_per_a
        return p

    def required_current_a(self, acc_m_s2: np.ndarray, vel_m_s: np.ndarray,
                           structure: bool = False) -> np.ndarray:
        """Quasi-static inverse model: q-axis current a reference needs (rigid structure).

        Used to scale a record to the drive's current; the structure is counted as rigid mass,
        which is exact below its frequency and an underestimate near resonance.
        """
        l, xi = self.screw_m_per_rad, self.screw.efficiency
        mass = self.structure.mass_kg if structure else 0.0
        j = reflected_inertia_kg_m2(self.reflected_inertia_kg_m2, mass, l, xi)
        fr = self.friction
        w = vel_m_s / l
        f_fric = friction_map(vel_m_s, np.tanh(vel_m_s / fr.smoothing_m_s), fr.coulomb_n,
                              fr.coulomb_n, 1.0, fr.viscous_n_s_m)
        torque = j * acc_m_s2 / l + self.motor.viscous_n_m_s * w + f_fric * l / xi
        return np.abs(torque) / self.motor.torque_constant_n_m_per_a


@njit(cache=True)
def electromagnetic_torque(p: np.ndarray, i_d: float, i_q: float) -> float:
    """Te = 1.5 p (lam iq + (Ld - Lq) id iq)   (eq. 1)."""
    return dq_torque(p[P_POLES], p[P_FLUX], p[P_LD], p[P_LQ], i_d, i_q)


@njit(cache=True)
def derivative(p: np.ndarray, x: np.ndarray, vd: float, vq: float, dx: np.ndarray) -> None:
    """dx/dt of the plant state for held voltages (vd, vq)."""
    i_d, i_q, w = x[X_ID], x[X_IQ], x[X_W]
    dx[X_ID], dx[X_IQ] = dq_current_rates(p[P_LD], p[P_LQ], p[P_R], p[P_FLUX], p[P_POLES] * w,
                                          i_d, i_q, vd, vq)
    l = p[P_L]
    v = l * w
    f_fric = coulomb_viscous_force(v, p[P_FC], p[P_CV], p[P_VS])
    f_struct = 0.0
    if p[P_STRUCT] > 0.5:
        f_struct = p[P_KS] * x[X_U] + p[P_CS] * x[X_UD]
    t_load = (f_fric - f_struct) * l / p[P_XI]
    te = electromagnetic_torque(p, i_d, i_q)
    dw = (te - p[P_BETA] * w - t_load) / p[P_J]
    dx[X_W] = dw
    dx[X_THETA] = w
    if p[P_STRUCT] > 0.5:
        dx[X_U] = x[X_UD]
        dx[X_UD] = -f_struct / p[P_MS] - l * dw
    else:
        dx[X_U] = 0.0
        dx[X_UD] = 0.0


class RigidPlant(NamedTuple):
    """The rigid plant as an RK4 model (laws/rk4.py): its parameters and the held voltages."""

    p: np.ndarray
    vd: float
    vq: float


@njit(cache=True, inline="always")
def _rigid_rates(model: RigidPlant, x: np.ndarray, dx: np.ndarray) -> None:
    derivative(model.p, x, model.vd, model.vq, dx)


declare(RigidPlant, _rigid_rates)


@njit(cache=True)
def rk4_step(p: np.ndarray, x: np.ndarray, vd: float, vq: float, h: float,
             work: np.ndarray) -> None:
    """Advance ``x`` in place by one classical RK4 step of length h. ``work`` is (5, 6)."""
    rk4(RigidPlant(p, vd, vq), x, h, work, x)


@njit(cache=True)
def current_reference(p: np.ndarray, torque_cmd: float) -> float:
    """iq* = T*/Kt, limited to the drive's peak current (id* = 0)."""
    iq_ref = torque_cmd / p[P_KT]
    imax = p[P_IMAX]
    if iq_ref > imax:
        return imax
    if iq_ref < -imax:
        return -imax
    return iq_ref


@njit(cache=True)
def drive_substep(p: np.ndarray, x: np.ndarray, iq_ref: float, integ: np.ndarray, h: float,
                  work: np.ndarray) -> tuple[float, float]:
    """One sample of the drive's PI current loop, then RK4 over h with the voltage held."""
    vd, vq = pi_current_step(iq_ref, x[X_ID], x[X_IQ], x[X_W], integ,
                             p[P_KPD], p[P_KID], p[P_KPQ], p[P_KIQ],
                             p[P_LD], p[P_LQ], p[P_POLES], p[P_FLUX], p[P_VMAX], h)
    rk4_step(p, x, vd, vq, h, work)
    return vd, vq


@njit(cache=True)
def drive_and_integrate(p: np.ndarray, x: np.ndarray, torque_cmd: float, integ: np.ndarray,
                        dt: float, work: np.ndarray, vavg: np.ndarray) -> float:
    """One control period of drive and plant (all sub-steps); returns the limited iq*.

    ``vavg`` receives the average applied (vd, vq) over the period.
    """
    iq_ref = current_reference(p, torque_cmd)
    nsub = int(p[P_NSUB])
    h = dt / nsub
    vavg[0] = 0.0
    vavg[1] = 0.0
    for _ in range(nsub):
        vd, vq = drive_substep(p, x, iq_ref, integ, h, work)
        vavg[0] += vd / nsub
        vavg[1] += vq / nsub
    return iq_ref


@njit(cache=True)
def table_acceleration(p: np.ndarray, x: np.ndarray, vd: float, vq: float,
                       dx: np.ndarray) -> float:
    """The table's acceleration l dw/dt at state x under voltages (vd, vq)."""
    derivative(p, x, vd, vq, dx)
    return p[P_L] * dx[X_W]


def mechanical_energy_j(p: np.ndarray, x: np.ndarray) -> float:
    """Kinetic + elastic energy of shaft, stage and structure (exact balance when xi = 1)."""
    l = p[P_L]
    e = 0.5 * p[P_J] * x[X_W] ** 2
    if p[P_STRUCT] > 0.5:
        v_abs = l * x[X_W] + x[X_UD]
        e += 0.5 * p[P_MS] * v_abs**2 + 0.5 * p[P_KS] * x[X_U] ** 2
    return float(e)
