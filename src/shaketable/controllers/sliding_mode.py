"""Sliding-mode supervisory controller (paper Section II-A, eqs. 12-20): the SMC baselines.

Sign convention. Errors are reference minus measurement, in table coordinates::

    e_x = x_ref - x   (m),   e_v = v_ref - v   (m/s),   e_a = a_ref - a   (m/s^2)

and the sliding variable is eq. (12) with n = 2 on the position error, i.e. the velocity error
plus a position term that keeps the table from drifting::

    s = e_v + alpha e_x                        (m/s, table velocity)

The paper writes the tracking error the other way round (x~ = x - x_des) and subtracts the
switching action (eqs. 19-20: ``u = u_eq - k sgn(S)``); with S = -s both are the same law::

    T* = u_eq + k sgn(s)          (eq. 19, CTRL.SMC_SIGN)
    T* = u_eq + k sat(s / phi)    (eq. 20, CTRL.SMC)

Equivalent control (eq. 15), in shaft coordinates (the output is the shaft torque, N m). With
table position x = l theta (l = lead / 2 pi) and the nominal model ``J_hat w' = T - beta_hat w
- T_load``, setting ds/dt = e_a + alpha e_v = 0 gives::

    u_eq = beta_hat w + T_load_hat + J_hat (a_ref + alpha e_v) / l,     w = v / l

which is eq. (15) with w_des' = (a_ref + alpha e_v) / l (the n = 2 surface adds alpha e_v to the
desired acceleration). T_load_hat = fb[FB.T_LOAD] is used only when the loop provides it
(fb[FB.HAS_LOAD] set: the run's load feedback, observers/load_feedback.py); otherwise it is 0
and the switching term has to absorb the load.

Units of s and the meaning of phi. s is a table velocity in m/s, so Table 2's phi = 0.01 is a
boundary layer of 10 mm/s (10 % of the table's 0.1 m/s). Inside the layer the law is a
proportional velocity loop of gain k / phi = 88 N m per m/s at the shaft, i.e. a closed-loop
bandwidth (k / (phi l)) / (J / l^2) of about 250 rad/s (40 Hz) with the true J = 1.1e-3 kg m^2:
fast, and stable at the 1 ms period (k l dt / (phi J) = 0.25 << 2). Read in shaft rad/s, the
same phi would be 32 um/s at the table, and the "boundary layer" loop would have
k dt / (phi J) = 80: unstable at 1 kHz, i.e. sign switching under any encoder noise. Hence m/s.

k = 0.88 N m (Table 2) against the disturbances the model does not have (docs/control.md has
the budget): Coulomb friction about 0.05 N m, viscous guide friction up to 0.015 N m, the
11.9 kg 5 Hz structure 0.042 N m per m/s^2 of its absolute acceleration, the inertia error
(J - J_hat) a / l: 0.07 N m per m/s^2 of table acceleration with the true J, up to 0.16 N m per
m/s^2 at the ends of Table 2's range. For earthquake references scaled to the table (peak
accelerations of a few m/s^2) k = 0.88 N m dominates the sum, and it is kept as the default;
at the 2 g envelope with J at Table 2's bounds it does not (3 N m would be needed), and the
guarantee degrades to the boundary-layer loop's linear disturbance rejection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.feedback import FB, RF
from shaketable.laws.screw import travel_per_radian_m
from shaketable.params import require_nonnegative, require_positive
from shaketable.slots import Layout, Slot

SMC_PARAMS = Layout("", [
    Slot("K", 1, "N m", "switching gain k"),
    Slot("PHI", 1, "m/s", "boundary layer phi (unused by the sign law)"),
    Slot("ALPHA", 1, "1/s", "position weight in s = e_v + alpha e_x"),
    Slot("J_HAT", 1, "kg m^2", "nominal inertia on the motor shaft"),
    Slot("B_HAT", 1, "N m s", "nominal viscous damping"),
    Slot("L", 1, "m/rad", "screw lead / (2 pi)"),
])
SMC_STATE = Layout("", [
    Slot("S", 1, "m/s", "last sliding variable (diagnostic)"),
    Slot("U_SW", 1, "N m", "last switching torque (diagnostic)"),
])
SP, SS = SMC_PARAMS.index("SmcParams"), SMC_STATE.index("SmcState")


@dataclass(frozen=True)
class SMCParams:
    """Sliding-mode controller on the table velocity with a position term (eqs. 12-20)."""

    switching_gain_n_m: float = 0.88  # k (Table 2), shaft torque
    boundary_layer_m_s: float = 0.01  # phi (Table 2), read as table velocity
    alpha_per_s: float = 50.0  # position weight in s = e_v + alpha e_x (docs/control.md)
    inertia_kg_m2: float = 9.0596e-4  # J_hat (Table 2)
    viscous_n_m_s: float = 3.035e-4  # beta_hat (Table 3 units; docs/control.md)
    lead_m: float = 0.020

    def __post_init__(self) -> None:
        require_nonnegative("smc.switching_gain_n_m", self.switching_gain_n_m)
        require_positive("smc.boundary_layer_m_s", self.boundary_layer_m_s)
        require_nonnegative("smc.alpha_per_s", self.alpha_per_s)
        require_positive("smc.inertia_kg_m2", self.inertia_kg_m2)
        require_nonnegative("smc.viscous_n_m_s", self.viscous_n_m_s)
        require_positive("smc.lead_m", self.lead_m)

    @property
    def screw_m_per_rad(self) -> float:
        return travel_per_radian_m(self.lead_m)

    def to_array(self) -> np.ndarray:
        p = SMC_PARAMS.zeros()
        p[SP.K], p[SP.PHI] = self.switching_gain_n_m, self.boundary_layer_m_s
        p[SP.ALPHA] = self.alpha_per_s
        p[SP.J_HAT], p[SP.B_HAT] = self.inertia_kg_m2, self.viscous_n_m_s
        p[SP.L] = self.screw_m_per_rad
        return p

    @staticmethod
    def initial_state() -> np.ndarray:
        return SMC_STATE.zeros()


@njit(cache=True)
def equivalent_control(
    j_hat: float, b_hat: float, l: float, alpha: float, ref: np.ndarray, fb: np.ndarray,
) -> float:
    """Eq. (15) for the n = 2 surface, shaft torque (N m); see the module docstring."""
    w = fb[FB.V] / l
    t_load = fb[FB.T_LOAD] if fb[FB.HAS_LOAD] != 0.0 else 0.0
    return b_hat * w + t_load + j_hat * (ref[RF.A] + alpha * (ref[RF.V] - fb[FB.V])) / l


@njit(cache=True)
def sliding_variable(alpha: float, ref: np.ndarray, fb: np.ndarray) -> float:
    """Eq. (12), n = 2: s = e_v + alpha e_x (m/s), errors reference minus measurement."""
    return (ref[RF.V] - fb[FB.V]) + alpha * (ref[RF.X] - fb[FB.X])


@njit(cache=True)
def smc_step(p: np.ndarray, s: np.ndarray, ref: np.ndarray, fb: np.ndarray, dt: float) -> float:
    """Eq. (20): T* = u_eq + k sat(s / phi), shaft torque (N m)."""
    k, phi, alpha = p[SP.K], p[SP.PHI], p[SP.ALPHA]
    sv = sliding_variable(alpha, ref, fb)
    r = sv / phi
    if r > 1.0:
        r = 1.0
    elif r < -1.0:
        r = -1.0
    u_sw = k * r
    s[SS.S] = sv
    s[SS.U_SW] = u_sw
    return equivalent_control(p[SP.J_HAT], p[SP.B_HAT], p[SP.L], alpha, ref, fb) + u_sw


@njit(cache=True)
def smc_sign_step(
    p: np.ndarray, s: np.ndarray, ref: np.ndarray, fb: np.ndarray, dt: float
) -> float:
    """Eq. (19): T* = u_eq + k sgn(s), shaft torque (N m); phi is unused."""
    k, alpha = p[SP.K], p[SP.ALPHA]
    sv = sliding_variable(alpha, ref, fb)
    u_sw = k if sv > 0.0 else (-k if sv < 0.0 else 0.0)
    s[SS.S] = sv
    s[SS.U_SW] = u_sw
    return equivalent_control(p[SP.J_HAT], p[SP.B_HAT], p[SP.L], alpha, ref, fb) + u_sw
