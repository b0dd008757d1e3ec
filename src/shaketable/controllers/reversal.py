"""Reversal compensation: friction feed-forward and a lost-motion pulse at velocity reversals.

Added to every controller's torque command alike, from the reference only (the commanded
velocity, as CNC drives do), off by default (all amplitudes zero):

    T_rev = T_c tanh(v_ref / v_s) + s_dir T_p exp(-(t - t_rev) / tau)

The first term is the Coulomb friction feed-forward: the friction's sign flips with the table's
direction, and a feedback loop only learns it after an error has built up (the quadrant glitch
of a circle test). The second is the pulse a drive injects when the commanded velocity changes
sign (Siemens 840D quadrant-error compensation: an amplitude and a decay time; Fanuc's backlash
acceleration), to take up the lost motion between the motor and the stage quickly; s_dir is the
new direction and t_rev the reversal's instant, detected on v_ref with a hysteresis of
+-``reversal_velocity_m_s``. Its parameters come from the configuration (``[reversal]``); a lab
would take T_c from a slow friction sweep and T_p, tau from the lost motion between its two
encoders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.params import require_nonnegative, require_positive

RP_COULOMB, RP_VSCALE, RP_PULSE, RP_DECAY, RP_VREV, RP_DT = range(6)
N_REV_P = 6
RS_DIR, RS_SINCE = range(2)
N_REV_S = 2


@dataclass(frozen=True)
class ReversalParams:
    """The ``[reversal]`` section (docs/control.md, "Reversal compensation")."""

    coulomb_n_m: float = 0.0  # T_c at the motor shaft; 0: no friction feed-forward
    velocity_scale_m_s: float = 0.001  # v_s of the smoothed sign
    pulse_n_m: float = 0.0  # T_p; 0: no reversal pulse
    pulse_time_s: float = 0.005  # tau, the pulse's decay
    reversal_velocity_m_s: float = 0.0005  # hysteresis of the reversal detection on v_ref

    def __post_init__(self) -> None:
        require_nonnegative("reversal.coulomb_n_m", self.coulomb_n_m)
        require_positive("reversal.velocity_scale_m_s", self.velocity_scale_m_s)
        require_nonnegative("reversal.pulse_n_m", self.pulse_n_m)
        require_positive("reversal.pulse_time_s", self.pulse_time_s)
        require_positive("reversal.reversal_velocity_m_s", self.reversal_velocity_m_s)

    @property
    def enabled(self) -> bool:
        return self.coulomb_n_m > 0.0 or self.pulse_n_m > 0.0

    def to_array(self, dt_s: float) -> np.ndarray:
        p = np.zeros(N_REV_P)
        p[RP_COULOMB], p[RP_VSCALE] = self.coulomb_n_m, self.velocity_scale_m_s
        p[RP_PULSE], p[RP_DECAY] = self.pulse_n_m, self.pulse_time_s
        p[RP_VREV], p[RP_DT] = self.reversal_velocity_m_s, dt_s
        return p


@njit(cache=True)
def reversal_step(p: np.ndarray, s: np.ndarray, v_ref: float) -> float:
    """The compensation torque (N m, motor shaft) for the commanded velocity at t_k."""
    dt = p[RP_DT]
    direction = 1.0 if v_ref > p[RP_VREV] else (-1.0 if v_ref < -p[RP_VREV] else 0.0)
    if direction != 0.0 and direction != s[RS_DIR]:
        # the first direction taken is not a reversal: no lost motion to take up yet
        s[RS_SINCE] = 0.0 if s[RS_DIR] != 0.0 else math.inf
        s[RS_DIR] = direction
    else:
        s[RS_SINCE] += dt
    out = p[RP_COULOMB] * math.tanh(v_ref / p[RP_VSCALE])
    if p[RP_PULSE] > 0.0 and math.isfinite(s[RS_SINCE]):
        out += s[RS_DIR] * p[RP_PULSE] * math.exp(-s[RS_SINCE] / p[RP_DECAY])
    return out
