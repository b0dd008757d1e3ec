"""Three-variable control (TVC): the classical shake-table controller, on a torque-driven table.

Commercial seismic controllers (MTS 469D, Moog, Servotest) close displacement, velocity and
acceleration feedback loops and feed the same three reference variables forward; on a hydraulic
table the blend sets the oil-column resonance's damping, on this electric table it sets the
closed loop's stiffness, damping and effective mass. Written as a table force F (N), the
command on the motor shaft is T* = l F (T = J w', a = l w' so T = (J / l^2) a l) with

    F = M_hat a_ref + c_hat v_ref                             (nominal inverse model, feedforward)
      + k_x (x_ref - x) + k_v (v_ref - v) + k_a (a_ref - a_f) (the three feedback loops)
      + k_i integral(x_ref - x) dt                            (optional, off by default)

M_hat = J_hat / l^2 (the controller's nominal inertia referred to the table), c_hat =
beta_hat / l^2, a_f the fed-back acceleration through a first-order low-pass. The reference side
(x_ref, v_ref, a_ref through k_x, k_v + c_hat, M_hat + k_a) is TVC's feedforward; with
``feedforward = false`` only k_x x_ref + k_v v_ref + k_a a_ref remains.

Gains (docs/control.md, "Three-variable control"): on the rigid table M a = F the closed loop
is (M + k_a) s^2 + (c + k_v) s + k_x = reference terms, so acceleration feedback adds k_a to the
effective mass and divides the effect of an inertia error (M - M_hat) by (M + k_a). Pole
placement on the nominal model: k_a = r_a M_hat, M_t = M_hat + k_a, k_x = M_t w^2,
k_v = 2 zeta M_t w - c_hat, w = 2 pi f_bw. The acceleration loop alone has gain k_a / M through
the sensor's and the filter's lags; r_a = 0.5 keeps it below 1 (small-gain stable) down to
Table 2's smallest inertia, 0.64 J_hat (0.5 / 0.64 = 0.78). M_hat comes from the nominal model or
from an identification (``shaketable identify`` fits J to the measured response and writes a
``[tvc]`` section with it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.feedback import FB, RF
from shaketable.laws.screw import travel_per_radian_m
from shaketable.params import require_nonnegative, require_positive, require_range
from shaketable.slots import Layout, Slot

TVC_PARAMS = Layout("", [
    Slot("KX", 1, "N/m", "position gain k_x"),
    Slot("KV", 1, "N s/m", "velocity gain k_v"),
    Slot("KA", 1, "kg", "acceleration gain k_a"),
    Slot("KI", 1, "N/(m s)", "integral gain k_i; 0: classical TVC"),
    Slot("MHAT", 1, "kg", "nominal inertia referred to the table, J_hat / l^2"),
    Slot("CHAT", 1, "N s/m", "nominal damping referred to the table, beta_hat / l^2"),
    Slot("L", 1, "m/rad", "screw lead / (2 pi)"),
    Slot("FF", 1, "", "the nominal model's feedforward is added", "flag"),
    Slot("AF_ALPHA", 1, "", "gain of the fed-back acceleration's first-order filter (1: none)"),
    Slot("ILIM", 1, "m s", "integrator clamp (anti-windup)"),
])
TVC_STATE = Layout("", [
    Slot("A_FILT", 1, "m/s^2", "filtered acceleration"),
    Slot("INTEG", 1, "m s", "position-error integral"),
])
TP, TS = TVC_PARAMS.index("TvcParams"), TVC_STATE.index("TvcState")
N_TVC_P = TVC_PARAMS.n


@dataclass(frozen=True)
class TVCParams:
    """Three-variable control tuned by pole placement on the nominal (or identified) inertia."""

    bandwidth_hz: float = 5.0  # closed-loop natural frequency, the PID's bandwidth (fair baseline)
    damping_ratio: float = 1.0  # critically damped position dynamics
    accel_feedback_ratio: float = 0.5  # k_a / M_hat (small-gain stable to 0.64 J_hat)
    accel_filter_hz: float = 100.0  # low-pass on the fed-back acceleration (0 = none)
    integral_per_s: float = 0.0  # k_i = M_t w^2 * integral_per_s; 0: classical TVC
    feedforward: bool = True
    inertia_kg_m2: float = 9.0596e-4  # J_hat (Table 2), or identified
    viscous_n_m_s: float = 3.035e-4  # beta_hat (Table 3 units)
    lead_m: float = 0.020
    torque_limit_n_m: float = 21.9  # integrator clamp: Kt * drive current limit

    def __post_init__(self) -> None:
        require_positive("tvc.bandwidth_hz", self.bandwidth_hz)
        require_range("tvc.damping_ratio", self.damping_ratio, 0.1, 5.0)
        require_range("tvc.accel_feedback_ratio", self.accel_feedback_ratio, 0.0, 0.9)
        require_nonnegative("tvc.accel_filter_hz", self.accel_filter_hz)
        require_nonnegative("tvc.integral_per_s", self.integral_per_s)
        require_positive("tvc.inertia_kg_m2", self.inertia_kg_m2)
        require_nonnegative("tvc.viscous_n_m_s", self.viscous_n_m_s)
        require_positive("tvc.lead_m", self.lead_m)
        require_positive("tvc.torque_limit_n_m", self.torque_limit_n_m)

    @property
    def screw_m_per_rad(self) -> float:
        return travel_per_radian_m(self.lead_m)

    @property
    def nominal_mass_kg(self) -> float:
        """M_hat = J_hat / l^2: the nominal inertia referred to the table."""
        return self.inertia_kg_m2 / self.screw_m_per_rad**2

    def gains(self) -> tuple[float, float, float, float]:
        """(k_x N/m, k_v N s/m, k_a kg, k_i N/(m s)) by pole placement on M_t = M_hat + k_a."""
        l = self.screw_m_per_rad
        m_hat = self.nominal_mass_kg
        c_hat = self.viscous_n_m_s / l**2
        w = 2.0 * math.pi * self.bandwidth_hz
        k_a = self.accel_feedback_ratio * m_hat
        m_t = m_hat + k_a
        k_x = m_t * w * w
        k_v = max(2.0 * self.damping_ratio * m_t * w - c_hat, 0.0)
        return k_x, k_v, k_a, k_x * self.integral_per_s

    def accel_filter_alpha(self, dt_s: float = 1e-3) -> float:
        """The discrete first-order filter's gain (1 = no filter)."""
        if self.accel_filter_hz <= 0.0:
            return 1.0
        return 1.0 - math.exp(-2.0 * math.pi * self.accel_filter_hz * dt_s)

    def to_array(self, dt_s: float = 1e-3) -> np.ndarray:
        k_x, k_v, k_a, k_i = self.gains()
        l = self.screw_m_per_rad
        p = TVC_PARAMS.zeros()
        p[TP.KX], p[TP.KV], p[TP.KA], p[TP.KI] = k_x, k_v, k_a, k_i
        p[TP.MHAT], p[TP.CHAT], p[TP.L] = self.nominal_mass_kg, self.viscous_n_m_s / l**2, l
        p[TP.FF] = 1.0 if self.feedforward else 0.0
        p[TP.AF_ALPHA] = self.accel_filter_alpha(dt_s)
        # The integral term alone never asks for more than the drive's torque (anti-windup).
        p[TP.ILIM] = self.torque_limit_n_m / l / k_i if k_i > 0.0 else 0.0
        return p

    @staticmethod
    def initial_state() -> np.ndarray:
        return TVC_STATE.zeros()


@njit(cache=True)
def tvc_step(p: np.ndarray, s: np.ndarray, ref: np.ndarray, fb: np.ndarray, dt: float) -> float:
    """One 1 ms step of three-variable control: torque command on the motor shaft (N m)."""
    e_x = ref[RF.X] - fb[FB.X]
    e_v = ref[RF.V] - fb[FB.V]
    s[TS.A_FILT] += p[TP.AF_ALPHA] * (fb[FB.A] - s[TS.A_FILT])
    e_a = ref[RF.A] - s[TS.A_FILT]
    force = p[TP.KX] * e_x + p[TP.KV] * e_v + p[TP.KA] * e_a
    if p[TP.FF] != 0.0:
        force += p[TP.MHAT] * ref[RF.A] + p[TP.CHAT] * ref[RF.V]
    if p[TP.KI] > 0.0:
        integ = s[TS.INTEG] + e_x * dt
        lim = p[TP.ILIM]
        if integ > lim:
            integ = lim
        elif integ < -lim:
            integ = -lim
        s[TS.INTEG] = integ
        force += p[TP.KI] * integ
    return p[TP.L] * force
