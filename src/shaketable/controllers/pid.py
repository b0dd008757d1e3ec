"""PID position controller with the nominal model's feedforward: the first, honest baseline.

Tuning procedure (documented in docs/control.md): the nominal rigid plant from shaft torque to
table position is ``x(s)/T(s) = l / (J s^2 + beta s)``. Pole placement puts the three closed-loop
poles of the PID loop at ``-omega`` (a critically damped triple pole):
``J s^3 + (beta + l Kd) s^2 + l Kp s + l Ki = J (s + omega)^3``. ``omega = 2 pi f_bw``; the
default bandwidth comes from a sweep on records outside the comparison (tools/tune_pid.py,
docs/control.md). The derivative acts on the fed-back velocity (no
derivative kick), the integrator is clamped (anti-windup) to the drive's torque.

With ``feedforward`` on, the same nominal inverse model that the sliding-mode controller's
equivalent control uses (``beta_hat w_des + J_hat w_des'``) is added, so the comparison with the
FSMC is on equal information; with it off the controller is the plain PID of the paper's Table 4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.feedback import FB, RF
from shaketable.laws.screw import travel_per_radian_m
from shaketable.params import require_positive
from shaketable.slots import Layout, Slot

PID_PARAMS = Layout("", [
    Slot("KP", 1, "N m/m", "proportional gain on the position error"),
    Slot("KI", 1, "N m/(m s)", "integral gain"),
    Slot("KD", 1, "N m s/m", "derivative gain, on the fed-back velocity"),
    Slot("J_HAT", 1, "kg m^2", "nominal inertia on the motor shaft"),
    Slot("B_HAT", 1, "N m s", "nominal viscous damping"),
    Slot("L", 1, "m/rad", "screw lead / (2 pi)"),
    Slot("FF", 1, "", "the nominal inverse model's feedforward is added", "flag"),
    Slot("TORQUE_LIMIT", 1, "N m", "integrator clamp: Kt * drive current limit"),
])
PID_STATE = Layout("", [Slot("INTEG", 1, "m s", "position-error integral")])
PP, PS = PID_PARAMS.index("PidParams"), PID_STATE.index("PidState")


@dataclass(frozen=True)
class PIDParams:
    """A PID position loop tuned by pole placement on the nominal model."""

    bandwidth_hz: float = 5.0  # tools/tune_pid.py, docs/control.md
    feedforward: bool = True
    inertia_kg_m2: float = 9.0596e-4  # J_hat (Table 2)
    viscous_n_m_s: float = 3.035e-4  # beta_hat (Table 3 units, see docs/model.md)
    lead_m: float = 0.020
    torque_limit_n_m: float = 21.9  # integrator clamp: Kt * drive current limit

    def __post_init__(self) -> None:
        require_positive("pid.bandwidth_hz", self.bandwidth_hz)
        require_positive("pid.inertia_kg_m2", self.inertia_kg_m2)
        require_positive("pid.lead_m", self.lead_m)
        require_positive("pid.torque_limit_n_m", self.torque_limit_n_m)

    @property
    def screw_m_per_rad(self) -> float:
        return travel_per_radian_m(self.lead_m)

    def gains(self) -> tuple[float, float, float]:
        """(Kp N m/m, Ki N m/(m s), Kd N m s/m) from the triple pole at -2 pi f_bw."""
        w = 2.0 * math.pi * self.bandwidth_hz
        j, b, l = self.inertia_kg_m2, self.viscous_n_m_s, self.screw_m_per_rad
        kd = max(3.0 * j * w - b, 0.0) / l
        kp = 3.0 * j * w * w / l
        ki = j * w**3 / l
        return kp, ki, kd

    def to_array(self) -> np.ndarray:
        p = PID_PARAMS.zeros()
        p[PP.KP], p[PP.KI], p[PP.KD] = self.gains()
        p[PP.J_HAT], p[PP.B_HAT] = self.inertia_kg_m2, self.viscous_n_m_s
        p[PP.L] = self.screw_m_per_rad
        p[PP.FF] = 1.0 if self.feedforward else 0.0
        p[PP.TORQUE_LIMIT] = self.torque_limit_n_m
        return p

    @staticmethod
    def initial_state() -> np.ndarray:
        return PID_STATE.zeros()


@njit(cache=True)
def pid_step(p: np.ndarray, s: np.ndarray, ref: np.ndarray, fb: np.ndarray, dt: float) -> float:
    """One 1 ms step: torque command on the motor shaft (N m)."""
    kp, ki, kd = p[PP.KP], p[PP.KI], p[PP.KD]
    j_hat, b_hat, l = p[PP.J_HAT], p[PP.B_HAT], p[PP.L]
    e_x = ref[RF.X] - fb[FB.X]
    e_v = ref[RF.V] - fb[FB.V]
    t_ff = 0.0
    if p[PP.FF] != 0.0:
        t_ff = (b_hat * ref[RF.V] + j_hat * ref[RF.A]) / l
    integ = s[PS.INTEG] + e_x * dt
    # Anti-windup: the integral term alone never asks for more than the drive's torque.
    lim = p[PP.TORQUE_LIMIT] / ki if ki > 0.0 else 0.0
    if integ > lim:
        integ = lim
    elif integ < -lim:
        integ = -lim
    s[PS.INTEG] = integ
    return t_ff + kp * e_x + ki * integ + kd * e_v
