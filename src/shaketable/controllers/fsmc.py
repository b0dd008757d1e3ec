"""Fuzzy sliding-mode controller (paper Section II-A, Table 1): the paper's supervisory law.

Reading of Table 1 (docs/control.md). Table 1's output is signed (nb ... pb), so it cannot
be a boundary-layer thickness (which is positive). We read it as the normalised switching
action itself::

    T* = u_eq + k * FIS(s / s_scale, s_dot / sdot_scale) / FIS(1, 1)

with u_eq the same equivalent control as the SMC (eq. 15 for the n = 2 surface, shaft N m),
and the sign convention of :mod:`shaketable.controllers.sliding_mode` (errors are reference
minus measurement, so the paper's ``- k sat(S / phi)`` with S = x - x_des is ``+ k ...`` here).

The FIS's two inputs, "velocity error" and "acceleration error", are the sliding variable
``s = e_v + alpha e_x`` (m/s) and its derivative ``s_dot = e_a + alpha e_v`` (m/s^2): with the
position term the surface is still on the velocity error, and s, s_dot reduce to the velocity
and acceleration errors when alpha = 0. Using s (not the bare velocity error) is what keeps the
table from drifting: the fuzzy action drives the n = 2 surface to zero.

Why this is "a boundary layer whose width varies with the errors": Table 1 is monotone in both
inputs and the crisp output saturates only when both errors are large and of the same sign.
With s alone the output rises steeply near s = 0 and levels off at 0.6 k for |s| >= s_scale / 2
(rule ze -> pm); the acceleration error then decides whether the action grows to k (the state
is still moving away from the surface: same signs) or falls to 0 (it is already coming back:
opposite signs, Table 1's anti-diagonal is ze). So the action is strong when the state moves
away from the surface and soft when it is returning, which is what removes the sign-like
overshoot-and-reverse cycle of a fixed layer. Division by ``FIS(1, 1)`` (= 0.8333, the centroid
of the pb end triangle) makes k the switching authority at saturation, as in the SMC.

s_dot uses the fed-back acceleration fb[FB.A] (accelerometer or estimator), which is noisy; a
first-order low-pass of time constant ``1 / (2 pi accel_filter_hz)`` on s_dot (0 = off) keeps
the accelerometer's noise and EMI out of the command. The FIS is evaluated by the compiled
kernel :func:`shaketable.controllers.fuzzy.fis_eval` at every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.controllers.fuzzy import DEFAULT_RESOLUTION, fis_eval, validate_resolution
from shaketable.controllers.sliding_mode import equivalent_control, sliding_variable
from shaketable.feedback import FB, RF
from shaketable.laws.screw import travel_per_radian_m
from shaketable.params import require_nonnegative, require_positive
from shaketable.slots import Layout, Slot

FSMC_PARAMS = Layout("", [
    Slot("K", 1, "N m", "switching gain k at full fuzzy output"),
    Slot("S_SCALE", 1, "m/s", "normalisation of s (input 1)"),
    Slot("SD_SCALE", 1, "m/s^2", "normalisation of s_dot (input 2)"),
    Slot("F_HZ", 1, "Hz", "low-pass corner on s_dot; 0: off"),
    Slot("ALPHA", 1, "1/s", "position weight in s = e_v + alpha e_x"),
    Slot("J_HAT", 1, "kg m^2", "nominal inertia on the motor shaft"),
    Slot("B_HAT", 1, "N m s", "nominal viscous damping"),
    Slot("L", 1, "m/rad", "screw lead / (2 pi)"),
    Slot("RESOLUTION", 1, "", "points of the FIS's output universe", "count"),
    Slot("INV_PEAK", 1, "", "1 / FIS(1, 1): k is the switching authority at saturation"),
])
FSMC_STATE = Layout("", [
    Slot("S", 1, "m/s", "last sliding variable (diagnostic)"),
    Slot("U_SW", 1, "N m", "last switching torque (diagnostic)"),
    Slot("SD_FILT", 1, "m/s^2", "filtered s_dot"),
    Slot("STARTED", 1, "", "the filter is initialised", "flag"),
])
FP, FS = FSMC_PARAMS.index("FsmcParams"), FSMC_STATE.index("FsmcState")


@dataclass(frozen=True)
class FSMCParams:
    """Fuzzy sliding-mode controller: Table 1's FIS as the switching action."""

    switching_gain_n_m: float = 0.88  # k (Table 2), shaft torque at full fuzzy output
    s_scale_m_s: float = 0.0175  # s normalisation (input 1 = s / s_scale), docs/control.md
    sdot_scale_m_s2: float = 5.4  # s_dot normalisation (input 2), docs/control.md
    accel_filter_hz: float = 50.0  # low-pass on s_dot; 0 disables
    alpha_per_s: float = 50.0  # position weight in s = e_v + alpha e_x
    inertia_kg_m2: float = 9.0596e-4  # J_hat (Table 2)
    viscous_n_m_s: float = 3.035e-4  # beta_hat (Table 3 units)
    lead_m: float = 0.020
    resolution: int = DEFAULT_RESOLUTION  # output-universe samples (skfuzzy-compatible)

    def __post_init__(self) -> None:
        require_nonnegative("fsmc.switching_gain_n_m", self.switching_gain_n_m)
        require_positive("fsmc.s_scale_m_s", self.s_scale_m_s)
        require_positive("fsmc.sdot_scale_m_s2", self.sdot_scale_m_s2)
        require_nonnegative("fsmc.accel_filter_hz", self.accel_filter_hz)
        require_nonnegative("fsmc.alpha_per_s", self.alpha_per_s)
        require_positive("fsmc.inertia_kg_m2", self.inertia_kg_m2)
        require_nonnegative("fsmc.viscous_n_m_s", self.viscous_n_m_s)
        require_positive("fsmc.lead_m", self.lead_m)
        validate_resolution("fsmc.resolution", self.resolution)

    @property
    def screw_m_per_rad(self) -> float:
        return travel_per_radian_m(self.lead_m)

    def to_array(self) -> np.ndarray:
        peak = float(fis_eval(1.0, 1.0, self.resolution))
        p = FSMC_PARAMS.zeros()
        p[FP.K], p[FP.S_SCALE] = self.switching_gain_n_m, self.s_scale_m_s
        p[FP.SD_SCALE], p[FP.F_HZ] = self.sdot_scale_m_s2, self.accel_filter_hz
        p[FP.ALPHA] = self.alpha_per_s
        p[FP.J_HAT], p[FP.B_HAT] = self.inertia_kg_m2, self.viscous_n_m_s
        p[FP.L] = self.screw_m_per_rad
        p[FP.RESOLUTION] = float(self.resolution)
        p[FP.INV_PEAK] = 1.0 / peak
        return p

    @staticmethod
    def initial_state() -> np.ndarray:
        return FSMC_STATE.zeros()


@njit(cache=True)
def fsmc_step(p: np.ndarray, s: np.ndarray, ref: np.ndarray, fb: np.ndarray, dt: float) -> float:
    """One step: T* = u_eq + k FIS(s / s_scale, s_dot / sdot_scale) / FIS(1, 1), shaft N m."""
    k, s_scale, sd_scale = p[FP.K], p[FP.S_SCALE], p[FP.SD_SCALE]
    f_hz, alpha = p[FP.F_HZ], p[FP.ALPHA]
    sv = sliding_variable(alpha, ref, fb)
    sd = (ref[RF.A] - fb[FB.A]) + alpha * (ref[RF.V] - fb[FB.V])  # d/dt of eq. (12), n = 2
    if f_hz > 0.0:
        if s[FS.STARTED] == 0.0:
            s[FS.SD_FILT] = sd
            s[FS.STARTED] = 1.0
        else:
            # Exact discretisation of the first-order low-pass over one period.
            g = 1.0 - math.exp(-2.0 * math.pi * f_hz * dt)
            s[FS.SD_FILT] += g * (sd - s[FS.SD_FILT])
        sd = s[FS.SD_FILT]
    u_sw = k * fis_eval(sv / s_scale, sd / sd_scale, int(p[FP.RESOLUTION])) * p[FP.INV_PEAK]
    s[FS.S] = sv
    s[FS.U_SW] = u_sw
    return equivalent_control(p[FP.J_HAT], p[FP.B_HAT], p[FP.L], alpha, ref, fb) + u_sw
