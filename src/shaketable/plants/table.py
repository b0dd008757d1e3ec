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

from shaketable.laws.pmsm import DqMotor, dq_current_rates, dq_torque
from shaketable.laws.rk4 import declare, rk4
from shaketable.laws.screw import reflected_inertia_kg_m2, travel_per_radian_m
from shaketable.params import require_nonnegative, require_positive, require_range
from shaketable.plants.drive import CurrentLoop, DriveParams, pi_current_step
from shaketable.plants.friction import FrictionParams, coulomb_viscous_force, friction_map
from shaketable.plants.pmsm import MotorParams
from shaketable.plants.structure import StructureParams
from shaketable.slots import Layout, Slot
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


PLANT_PARAMS = Layout("P_", [
    Slot("P_LD", 1, "H", "d-axis inductance"),
    Slot("P_LQ", 1, "H", "q-axis inductance"),
    Slot("P_R", 1, "ohm", "winding resistance (the realistic twin's live, warm value)"),
    Slot("P_POLES", 1, "", "pole pairs", "count"),
    Slot("P_FLUX", 1, "Wb", "magnet flux linkage (the realistic twin's live value)"),
    Slot("P_J", 1, "kg m^2", "inertia on the shaft: eq. 11's J (realistic: the motor side's)"),
    Slot("P_BETA", 1, "N m s", "bearing viscous damping"),
    Slot("P_L", 1, "m/rad", "screw lead / (2 pi)"),
    Slot("P_XI", 1, "", "screw efficiency"),
    Slot("P_FC", 1, "N", "Coulomb friction at the stage"),
    Slot("P_CV", 1, "N s/m", "viscous friction at the stage"),
    Slot("P_VS", 1, "m/s", "the Coulomb term's tanh smoothing velocity"),
    Slot("P_MS", 1, "kg", "test structure's mass"),
    Slot("P_KS", 1, "N/m", "test structure's stiffness"),
    Slot("P_CS", 1, "N s/m", "test structure's damping"),
    Slot("P_STRUCT", 1, "", "the test structure is mounted", "flag"),
    Slot("P_VMAX", 1, "V", "the drive's voltage limit (bus / sqrt 3)"),
    Slot("P_IMAX", 1, "A", "the drive's current limit"),
    Slot("P_KPD", 1, "V/A", "d-axis PI proportional gain"),
    Slot("P_KID", 1, "V/(A s)", "d-axis PI integral gain"),
    Slot("P_KPQ", 1, "V/A", "q-axis PI proportional gain"),
    Slot("P_KIQ", 1, "V/(A s)", "q-axis PI integral gain"),
    Slot("P_NSUB", 1, "", "the drive's sub-steps per control period", "count"),
    Slot("P_KT", 1, "N m/A", "nameplate torque constant the drive divides T* by"),
])
PP = PLANT_PARAMS.index("PlantParams")
N_PLANT_P = PLANT_PARAMS.end
PLANT_STATE = Layout("X_", [
    Slot("X_ID", 1, "A", "d-axis current"),
    Slot("X_IQ", 1, "A", "q-axis current"),
    Slot("X_W", 1, "rad/s", "shaft speed"),
    Slot("X_THETA", 1, "rad", "shaft angle"),
    Slot("X_U", 1, "m", "test structure's drift relative to the table"),
    Slot("X_UD", 1, "m/s", "its rate"),
])
PX = PLANT_STATE.index("PlantState")
N_PLANT_X = PLANT_STATE.end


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
        p[PP.LD], p[PP.LQ], p[PP.R] = m.ld_h, m.lq_h, m.resistance_ohm
        p[PP.POLES], p[PP.FLUX] = m.pole_pairs, m.flux_wb
        p[PP.J], p[PP.BETA] = self.reflected_inertia_kg_m2, m.viscous_n_m_s
        p[PP.L], p[PP.XI] = self.screw_m_per_rad, self.screw.efficiency
        p[PP.FC], p[PP.CV], p[PP.VS] = f.coulomb_n, f.viscous_n_s_m, f.smoothing_m_s
        p[PP.MS], p[PP.KS], p[PP.CS] = s.mass_kg, s.stiffness_n_m, s.damping_n_s_m
        p[PP.STRUCT] = 1.0 if structure else 0.0
        p[PP.VMAX], p[PP.IMAX] = d.voltage_limit_v, d.current_limit_a
        p[PP.KPD], p[PP.KID] = m.ld_h * wc, m.resistance_ohm * wc
        p[PP.KPQ], p[PP.KIQ] = m.lq_h * wc, m.resistance_ohm * wc
        p[PP.NSUB] = self.substeps(control_dt_s)
        p[PP.KT] = m.torque_constant_n_m_per_a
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
    return dq_torque(p[PP.POLES], p[PP.FLUX], p[PP.LD], p[PP.LQ], i_d, i_q)


@njit(cache=True, inline="always")
def plant_motor(p: np.ndarray) -> DqMotor:
    """The twin's motor, as the plant's parameters hold it."""
    return DqMotor(p[PP.LD], p[PP.LQ], p[PP.R], p[PP.FLUX], p[PP.POLES])


@njit(cache=True)
def derivative(p: np.ndarray, x: np.ndarray, vd: float, vq: float, dx: np.ndarray) -> None:
    """dx/dt of the plant state for held voltages (vd, vq)."""
    i_d, i_q, w = x[PX.ID], x[PX.IQ], x[PX.W]
    dx[PX.ID], dx[PX.IQ] = dq_current_rates(plant_motor(p), w, i_d, i_q, vd, vq)
    l = p[PP.L]
    v = l * w
    f_fric = coulomb_viscous_force(v, p[PP.FC], p[PP.CV], p[PP.VS])
    f_struct = 0.0
    if p[PP.STRUCT] != 0.0:
        f_struct = p[PP.KS] * x[PX.U] + p[PP.CS] * x[PX.UD]
    t_load = (f_fric - f_struct) * l / p[PP.XI]
    te = electromagnetic_torque(p, i_d, i_q)
    dw = (te - p[PP.BETA] * w - t_load) / p[PP.J]
    dx[PX.W] = dw
    dx[PX.THETA] = w
    if p[PP.STRUCT] != 0.0:
        dx[PX.U] = x[PX.UD]
        dx[PX.UD] = -f_struct / p[PP.MS] - l * dw
    else:
        dx[PX.U] = 0.0
        dx[PX.UD] = 0.0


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
    iq_ref = torque_cmd / p[PP.KT]
    imax = p[PP.IMAX]
    if iq_ref > imax:
        return imax
    if iq_ref < -imax:
        return -imax
    return iq_ref


@njit(cache=True)
def drive_substep(p: np.ndarray, x: np.ndarray, iq_ref: float, integ: np.ndarray, h: float,
                  work: np.ndarray) -> tuple[float, float]:
    """One sample of the drive's PI current loop, then RK4 over h with the voltage held."""
    cl = CurrentLoop(p[PP.KPD], p[PP.KID], p[PP.KPQ], p[PP.KIQ], p[PP.LD], p[PP.LQ],
                     p[PP.POLES], p[PP.FLUX], p[PP.VMAX])
    vd, vq = pi_current_step(iq_ref, x[PX.ID], x[PX.IQ], x[PX.W], integ, cl, h)
    rk4_step(p, x, vd, vq, h, work)
    return vd, vq


@njit(cache=True)
def drive_and_integrate(p: np.ndarray, x: np.ndarray, torque_cmd: float, integ: np.ndarray,
                        dt: float, work: np.ndarray, vavg: np.ndarray) -> float:
    """One control period of drive and plant (all sub-steps); returns the limited iq*.

    ``vavg`` receives the average applied (vd, vq) over the period.
    """
    iq_ref = current_reference(p, torque_cmd)
    nsub = int(p[PP.NSUB])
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
    return p[PP.L] * dx[PX.W]


def mechanical_energy_j(p: np.ndarray, x: np.ndarray) -> float:
    """Kinetic + elastic energy of shaft, stage and structure (exact balance when xi = 1)."""
    l = p[PP.L]
    e = 0.5 * p[PP.J] * x[PX.W] ** 2
    if p[PP.STRUCT] != 0.0:
        v_abs = l * x[PX.W] + x[PX.UD]
        e += 0.5 * p[PP.MS] * v_abs**2 + 0.5 * p[PP.KS] * x[PX.U] ** 2
    return float(e)
