"""The gains a tuner may change, with their bounds: one declaration per controller.

Every other field of a controller's params (J_hat, beta_hat, the lead, the torque clamp, the
feedforward switch) is the lab's nominal model or a structural choice, not a gain, and stays
as configured. The bounds are wide enough to hold the packaged defaults well inside and are set
from the controllers' own physics, never from a result:

- bandwidths span 1-30 Hz: below 1 Hz the table cannot follow a record's strong motion; the
  axial mode of the realistic drivetrain and one sample of delay at 1 kHz leave no phase margin
  well before 30 Hz (docs/model.md);
- switching gains span 0.05-5 N m, against the drive's 21.9 N m (Kt x 10 A);
- boundary layers and s normalisations span 1-100 mm/s, the stage's velocity range;
- TVC's acceleration feedback stays below 0.6 J_hat, inside the 0.64 small-gain limit
  (controllers/tvc.py).

A gain that spans decades is searched on a log scale. An observer's parameter (for instance a
disturbance observer's bandwidth) is declared the same way in :data:`OBSERVER_PARAMETERS`,
keyed by the observer's name, and joins a controller's list through :func:`free_parameters`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shaketable.errors import ConfigError


@dataclass(frozen=True)
class FreeParameter:
    """One tunable field: ``[section] name`` of the configuration, within [low, high]."""

    section: str  # the configuration's section, e.g. "fsmc"
    name: str  # the field of that section's params, e.g. "switching_gain_n_m"
    low: float
    high: float
    log: bool = False  # searched as log10(value): the gain spans decades

    def __post_init__(self) -> None:
        if not self.low < self.high or (self.log and self.low <= 0):
            raise ConfigError(f"free parameter {self.key}: bounds [{self.low:g}, "
                              f"{self.high:g}] must rise (and be positive on a log scale)")

    @property
    def key(self) -> str:
        return f"{self.section}.{self.name}"

    def to_unit(self, value: float) -> float:
        """The optimiser's coordinate of ``value`` (log10 on a log scale)."""
        return math.log10(value) if self.log else float(value)

    def from_unit(self, u: float) -> float:
        return 10.0**u if self.log else float(u)

    @property
    def unit_bounds(self) -> tuple[float, float]:
        return self.to_unit(self.low), self.to_unit(self.high)

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


_BANDWIDTH_HZ = (1.0, 30.0)
_SWITCHING_N_M = (0.05, 5.0)
_VELOCITY_M_S = (1e-3, 0.1)
_ALPHA_PER_S = (5.0, 300.0)  # s = e_v + alpha e_x: its corner 0.8-48 Hz
_FILTER_HZ = (10.0, 300.0)

CONTROLLER_PARAMETERS: dict[str, tuple[FreeParameter, ...]] = {
    # pole placement leaves the PID one free gain: its triple pole's bandwidth
    "pid": (FreeParameter("pid", "bandwidth_hz", *_BANDWIDTH_HZ, log=True),),
    "smc": (
        FreeParameter("smc", "switching_gain_n_m", *_SWITCHING_N_M, log=True),
        FreeParameter("smc", "boundary_layer_m_s", *_VELOCITY_M_S, log=True),
        FreeParameter("smc", "alpha_per_s", *_ALPHA_PER_S, log=True),
    ),
    "fsmc": (
        FreeParameter("fsmc", "switching_gain_n_m", *_SWITCHING_N_M, log=True),
        FreeParameter("fsmc", "s_scale_m_s", *_VELOCITY_M_S, log=True),
        FreeParameter("fsmc", "sdot_scale_m_s2", 0.5, 50.0, log=True),
        FreeParameter("fsmc", "accel_filter_hz", *_FILTER_HZ, log=True),
        FreeParameter("fsmc", "alpha_per_s", *_ALPHA_PER_S, log=True),
    ),
    "tvc": (
        FreeParameter("tvc", "bandwidth_hz", *_BANDWIDTH_HZ, log=True),
        FreeParameter("tvc", "damping_ratio", 0.4, 2.0),
        FreeParameter("tvc", "accel_feedback_ratio", 0.0, 0.6),
        FreeParameter("tvc", "accel_filter_hz", *_FILTER_HZ, log=True),
        FreeParameter("tvc", "integral_per_s", 0.0, 2.0),
    ),
}

# Observers whose parameters are tuned with the controller they feed, e.g. a disturbance
# observer's bandwidth: "dob": (FreeParameter("dob", "bandwidth_hz", 5.0, 100.0, log=True),)
OBSERVER_PARAMETERS: dict[str, tuple[FreeParameter, ...]] = {}


def free_parameters(controller: str, observer: str | None = None
                    ) -> tuple[FreeParameter, ...]:
    """The tunable parameters of ``controller``, plus those of ``observer`` when given."""
    if controller not in CONTROLLER_PARAMETERS:
        raise ConfigError(f"controller {controller!r} has no declared free parameters; "
                          f"expected one of {', '.join(CONTROLLER_PARAMETERS)}")
    out = CONTROLLER_PARAMETERS[controller]
    if observer is not None:
        if observer not in OBSERVER_PARAMETERS:
            known = ", ".join(OBSERVER_PARAMETERS) or "none declared yet"
            raise ConfigError(f"observer {observer!r} has no declared free parameters; "
                              f"expected one of: {known}")
        out = out + OBSERVER_PARAMETERS[observer]
    return out
