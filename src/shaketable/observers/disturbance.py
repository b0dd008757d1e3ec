"""Disturbance observer on the measured q current and the shaft encoder: the load torque.

    tau_hat = Q(s) [Te(i_q) - beta w - J s w],    Q(s) = w_p^2 / (s + w_p)^2

the mechanical row of the estimators' model (estimators/model.py: ``J dw/dt = Te - beta w -
T_load``) solved for the load, with Te from the drive's *measured* q current (the sample's
``iq_meas_a``) through the same torque law (plants/pmsm.py, ``id = 0``) and the same nominal
Kt = 1.5 p lambda, J (eq. 11) and beta the filters take (the ``[model]`` section's array),
never the plant's. Unlike the filters' T_load state, the estimate does not pass through a
model of the currents driven by the voltages (nameplate R and lambda), so the drive's real
resistance and back-EMF do not enter it; what it does hold is every torque the rigid
nominal mechanics lacks at the motor shaft: friction, the specimen's reaction, the inertia error
and, at low frequency, the drivetrain seen through its compliance.

Discretisation. w and dw/dt are the shaft angle's central differences at t_{k-1} (the newest
instant they describe without a half-sample skew against the current, which on an earthquake's
jerk would be a spurious J jerk dt / 2 of about 0.2 N m), paired with the current measured at
t_{k-1}. Q is two exact first-order stages. A second-order Q keeps Q(s) J s w proper: with a
first-order one the 2500-ppr encoder's velocity quantum (0.63 rad/s per count per ms) would
pass as J w_p dw steps of about 0.15 N m.

Bandwidth rule (:func:`design_bandwidth_hz`). Fed forward, the observer closes an inner loop
L(s) = Q(s) e^(-s T_d) / (1 - Q(s)) = w_p^2 e^(-s T_d) / (s (s + 2 w_p)); its crossover is
a w_p, a = sqrt(sqrt(5) - 2), and its phase margin 90 deg - atan(a / 2) - a w_p T_d. The
bandwidth is the smaller of (i) the axial mode over ``mode_ratio`` (Beckhoff's AX5000 manual:
2-3x below the resonance) and (ii) the one that leaves ``phase_margin_deg`` with the loop's
delay T_d = the command's delay + one sample (the central difference) + half a sample (the
hold) + the current loop's lag 1 / (2 pi f_c). With 1 ms, 1 ms, 0.5 ms and 500 Hz that is
21 Hz against the 298 Hz axial mode's 99 Hz: the delay decides.

The estimate is clamped to +-``torque_bound_n_m`` (0: the drive's peak torque Kt_hat I_max):
no load the table can push back with is larger than what the motor can give. A channel
missing from the sample (NaN) restarts the differences; the estimate holds meanwhile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo
from shaketable.estimators.model import load_torque
from shaketable.laws.pmsm import dq_torque
from shaketable.params import require_nonnegative, require_positive, require_range
from shaketable.slots import Layout, Slot

N_MODEL = lo.P_COUPLING + 1  # the filters' model array up to its coupling entry
DOB_PARAMS = Layout("", [
    Slot("GAIN", 1, "", "each low-pass stage's gain per sample"),
    Slot("BOUND", 1, "N m", "clamp on the estimate"),
    Slot("DT", 1, "s", "sample period"),
    Slot("MODEL", N_MODEL, "", "the filters' nominal model array (estimators/layout.py)"),
])
DOB_STATE = Layout("", [
    Slot("THETA1", 1, "rad", "shaft angle at k-1"),
    Slot("THETA2", 1, "rad", "shaft angle at k-2"),
    Slot("IQ1", 1, "A", "measured q current at k-1"),
    Slot("LP1", 1, "N m", "first low-pass stage"),
    Slot("LP2", 1, "N m", "second low-pass stage: the estimate"),
    Slot("SEEN", 1, "", "samples seen since the last gap, up to 2", "count"),
])
DP, DS = DOB_PARAMS.index("DobParams"), DOB_STATE.index("DobState")
N_DOB_P, N_DOB_S = DOB_PARAMS.n, DOB_STATE.n

# |Q(j w)| = 1 / sqrt(2) at w = w_p sqrt(sqrt(2) - 1): the -3 dB bandwidth per pole frequency
BANDWIDTH_PER_POLE = math.sqrt(math.sqrt(2.0) - 1.0)
# crossover of L(s) = w_p^2 / (s (s + 2 w_p)) per w_p: a^2 (a^2 + 4) = 1
CROSSOVER_PER_POLE = math.sqrt(math.sqrt(5.0) - 2.0)


def loop_delay_s(command_delay_s: float, dt_s: float, current_loop_hz: float) -> float:
    """T_d: the command's delay, the central difference's sample, the hold's half sample and
    the current loop's lag."""
    return command_delay_s + 1.5 * dt_s + 1.0 / (2.0 * math.pi * current_loop_hz)


def design_bandwidth_hz(axial_mode_hz: float, mode_ratio: float, delay_s: float,
                        phase_margin_deg: float) -> float:
    """Q's -3 dB bandwidth by the rule of the module docstring (Hz)."""
    a = CROSSOVER_PER_POLE
    margin_rad = math.pi / 2.0 - math.atan(a / 2.0) - math.radians(phase_margin_deg)
    if margin_rad <= 0.0:
        return 0.0
    pole_delay = margin_rad / (a * delay_s)
    f_delay = BANDWIDTH_PER_POLE * pole_delay / (2.0 * math.pi)
    return min(axial_mode_hz / mode_ratio, f_delay)


@dataclass(frozen=True)
class DisturbanceObserverParams:
    """The ``[disturbance_observer]`` section (docs/control.md, "Disturbance observer")."""

    bandwidth_hz: float = 0.0  # Q's -3 dB bandwidth; 0: by the rule
    axial_mode_hz: float = 298.0  # nominal first axial mode, lowest over the stroke (docs/model.md)
    mode_ratio: float = 3.0  # Q this many times below the axial mode (Beckhoff AX5000: 2-3x)
    command_delay_s: float = 1e-3  # the command of t_k applies from t_k+1
    phase_margin_deg: float = 60.0  # of the observer's inner loop, with the loop's delay
    torque_bound_n_m: float = 0.0  # clamp on the estimate; 0: the drive's peak Kt_hat I_max

    def __post_init__(self) -> None:
        require_nonnegative("disturbance_observer.bandwidth_hz", self.bandwidth_hz)
        require_positive("disturbance_observer.axial_mode_hz", self.axial_mode_hz)
        require_range("disturbance_observer.mode_ratio", self.mode_ratio, 1.0, 100.0)
        require_nonnegative("disturbance_observer.command_delay_s", self.command_delay_s)
        require_range("disturbance_observer.phase_margin_deg", self.phase_margin_deg, 0.0, 75.0)
        require_nonnegative("disturbance_observer.torque_bound_n_m", self.torque_bound_n_m)

    def bandwidth(self, dt_s: float, current_loop_hz: float) -> float:
        """The bandwidth used: the configured one, or the rule's."""
        if self.bandwidth_hz > 0.0:
            return self.bandwidth_hz
        delay = loop_delay_s(self.command_delay_s, dt_s, current_loop_hz)
        return design_bandwidth_hz(self.axial_mode_hz, self.mode_ratio, delay,
                                   self.phase_margin_deg)

    def to_array(self, model: Any, dt_s: float, current_limit_a: float,
                 current_loop_hz: float) -> np.ndarray:
        """The kernel's parameters from the nominal ``model`` (an
        :class:`~shaketable.estimators.model.EstimatorModelParams`) and the drive's settings."""
        f_bw = self.bandwidth(dt_s, current_loop_hz)
        if f_bw <= 0.0:
            from shaketable.errors import ConfigError

            raise ConfigError(
                f"disturbance_observer.phase_margin_deg = {self.phase_margin_deg:g} leaves no "
                "bandwidth; give a margin below 76 deg or set bandwidth_hz")
        p = DOB_PARAMS.zeros()
        w_pole = 2.0 * math.pi * f_bw / BANDWIDTH_PER_POLE
        p[DP.GAIN] = 1.0 - math.exp(-w_pole * dt_s)
        bound = self.torque_bound_n_m
        if bound <= 0.0:
            bound = model.torque_constant_n_m_per_a * current_limit_a
        p[DP.BOUND] = bound
        p[DP.DT] = dt_s
        p[DP.MODEL:] = model.to_array()[:N_MODEL]
        return p


def initial_state() -> np.ndarray:
    """A fresh observer: no history, the estimate zero."""
    return DOB_STATE.zeros()


@njit(cache=True)
def dob_step(p: np.ndarray, s: np.ndarray, iq_meas_a: float, theta_rad: float) -> float:
    """The load-torque estimate (N m, motor shaft) after the sample at t_k, clamped."""
    if math.isnan(iq_meas_a) or math.isnan(theta_rad):
        s[DS.SEEN] = 0.0
    else:
        if s[DS.SEEN] >= 2.0:
            dt = p[DP.DT]
            mp = p[DP.MODEL:]
            w = (theta_rad - s[DS.THETA2]) / (2.0 * dt)
            dw = (theta_rad - 2.0 * s[DS.THETA1] + s[DS.THETA2]) / (dt * dt)
            te = dq_torque(mp[lo.P_POLES], mp[lo.P_FLUX_WB], mp[lo.P_LD_H], mp[lo.P_LQ_H],
                           0.0, s[DS.IQ1])
            raw = load_torque(mp, te, w, dw)
            g = p[DP.GAIN]
            s[DS.LP1] += g * (raw - s[DS.LP1])
            s[DS.LP2] += g * (s[DS.LP1] - s[DS.LP2])
        s[DS.THETA2] = s[DS.THETA1]
        s[DS.THETA1] = theta_rad
        s[DS.IQ1] = iq_meas_a
        s[DS.SEEN] = min(s[DS.SEEN] + 1.0, 2.0)
    bound = p[DP.BOUND]
    return min(max(s[DS.LP2], -bound), bound)
