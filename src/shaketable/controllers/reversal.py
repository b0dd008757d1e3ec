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
from shaketable.slots import Layout, Slot

REVERSAL_PARAMS = Layout("", [
    Slot("COULOMB", 1, "N m", "T_c, the friction feed-forward's amplitude"),
    Slot("VSCALE", 1, "m/s", "v_s of the smoothed sign"),
    Slot("PULSE", 1, "N m", "T_p, the reversal pulse's amplitude"),
    Slot("DECAY", 1, "s", "tau, the pulse's decay"),
    Slot("VREV", 1, "m/s", "hysteresis of the reversal detection on v_ref"),
    Slot("DT", 1, "s", "control period"),
])
REVERSAL_STATE = Layout("", [
    Slot("DIR", 1, "", "the commanded direction, -1, 0 (none yet) or 1"),
    Slot("SINCE", 1, "s", "time since the last reversal; inf before the first"),
])
RP, RS = REVERSAL_PARAMS.index("ReversalParamsIndex"), REVERSAL_STATE.index("ReversalState")
N_REV_P, N_REV_S = REVERSAL_PARAMS.n, REVERSAL_STATE.n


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
        p = REVERSAL_PARAMS.zeros()
        p[RP.COULOMB], p[RP.VSCALE] = self.coulomb_n_m, self.velocity_scale_m_s
        p[RP.PULSE], p[RP.DECAY] = self.pulse_n_m, self.pulse_time_s
        p[RP.VREV], p[RP.DT] = self.reversal_velocity_m_s, dt_s
        return p


@njit(cache=True)
def reversal_step(p: np.ndarray, s: np.ndarray, v_ref: float) -> float:
    """The compensation torque (N m, motor shaft) for the commanded velocity at t_k."""
    dt = p[RP.DT]
    direction = 1.0 if v_ref > p[RP.VREV] else (-1.0 if v_ref < -p[RP.VREV] else 0.0)
    if direction != 0.0 and direction != s[RS.DIR]:
        # the first direction taken is not a reversal: no lost motion to take up yet
        s[RS.SINCE] = 0.0 if s[RS.DIR] != 0.0 else math.inf
        s[RS.DIR] = direction
    else:
        s[RS.SINCE] += dt
    out = p[RP.COULOMB] * math.tanh(v_ref / p[RP.VSCALE])
    if p[RP.PULSE] > 0.0 and math.isfinite(s[RS.SINCE]):
        out += s[RS.DIR] * p[RP.PULSE] * math.exp(-s[RS.SINCE] / p[RP.DECAY])
    return out
