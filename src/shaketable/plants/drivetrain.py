"""The compliant drivetrain of the realistic twin: screw, nut, bearings and housing in series,
lost motion of the nut, lead error of the screw.

Axial stiffness by the catalogue procedure (THK / NSK technical sections; docs/model.md):

    1 / K = 1 / K_screw + 1 / K_nut + 1 / K_bearing + 1 / K_housing,   K_screw = A E / L

with A the screw's root section (17.5 mm root of a 20 mm screw), E = 206 GPa and L the span
from the fixed support bearing to the nut, which changes with the table's position
(L = span_m + x): the axial mode shifts as the table moves. The nut's rigidity is the
catalogue's value at its preload, taken at 80 % as the catalogues advise. The nut's position
follows the screw angle through the lead and its error, ``x_nut = l (1 + e_cum) theta +
e_wobble sin(theta)`` (the cumulative error of a JIS class over 300 mm and a once-per-turn
fluctuation); the stage is driven through the stiffness with a dead band of the lost motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from shaketable.params import require_nonnegative, require_positive, require_range

STEEL_DENSITY_KG_M3 = 7850.0


@dataclass(frozen=True)
class DrivetrainParams:
    screw_root_diameter_m: float = 0.0175  # 20 mm nominal, 17.5 mm root (docs/model.md)
    screw_modulus_pa: float = 206e9  # steel
    screw_span_m: float = 0.30  # fixed bearing to nut with the table at x = 0
    screw_length_m: float = 0.60  # whole shaft (its rotating inertia)
    nut_stiffness_n_m: float = 0.8 * 400e6  # catalogue 400 N/um at 10 % Ca preload, x 0.8
    bearing_stiffness_n_m: float = 500e6  # pair of angular-contact support bearings
    housing_stiffness_n_m: float = 1000e6  # nut bracket and bearing housing
    damping_ratio: float = 0.03  # of the first axial mode (2-5 % for ball-screw drives)
    lost_motion_m: float = 4e-6  # total axial clearance: a few um, preloaded precision nut
    lead_error_per_300mm_m: float = 26e-6  # half of JIS C7's e300 = +-52 um (a typical unit)
    lead_wobble_m: float = 4e-6  # once-per-turn lead fluctuation (v2pi)
    coupling_inertia_kg_m2: float = 1.5e-5  # bellows coupling, motor to screw

    def __post_init__(self) -> None:
        for name in ("screw_root_diameter_m", "screw_modulus_pa", "screw_span_m",
                     "screw_length_m", "nut_stiffness_n_m", "bearing_stiffness_n_m",
                     "housing_stiffness_n_m"):
            require_positive(f"drivetrain.{name}", getattr(self, name))
        require_range("drivetrain.damping_ratio", self.damping_ratio, 0.0, 1.0)
        require_nonnegative("drivetrain.lost_motion_m", self.lost_motion_m)
        require_nonnegative("drivetrain.coupling_inertia_kg_m2", self.coupling_inertia_kg_m2)
        require_range("drivetrain.lead_error_per_300mm_m", self.lead_error_per_300mm_m,
                      -1e-3, 1e-3)
        require_range("drivetrain.lead_wobble_m", self.lead_wobble_m, -1e-4, 1e-4)

    @property
    def screw_ae_n(self) -> float:
        """A E of the screw's root section."""
        return math.pi * self.screw_root_diameter_m**2 / 4.0 * self.screw_modulus_pa

    @property
    def fixed_compliance_m_per_n(self) -> float:
        """Compliance of nut, bearings and housing (the part that does not move with x)."""
        return (1.0 / self.nut_stiffness_n_m + 1.0 / self.bearing_stiffness_n_m
                + 1.0 / self.housing_stiffness_n_m)

    def stiffness_n_m(self, x_m: float = 0.0) -> float:
        """Total axial stiffness with the table at x."""
        return 1.0 / (self.fixed_compliance_m_per_n + (self.screw_span_m + x_m) / self.screw_ae_n)

    @property
    def screw_inertia_kg_m2(self) -> float:
        """The screw shaft's own rotating inertia (solid cylinder at the root diameter)."""
        d = self.screw_root_diameter_m
        return math.pi * STEEL_DENSITY_KG_M3 * self.screw_length_m * d**4 / 32.0

    @property
    def lead_error_slope(self) -> float:
        """Cumulative lead error per unit travel."""
        return self.lead_error_per_300mm_m / 0.300


@njit(cache=True)
def axial_stiffness(x_stage: float, fixed_compliance: float, span: float, ae: float) -> float:
    """K(x) of :meth:`DrivetrainParams.stiffness_n_m`; its slope dK/dx is -K^2 / AE."""
    return 1.0 / (fixed_compliance + (span + x_stage) / ae)


@njit(cache=True)
def dead_band(delta: float, half_gap: float) -> float:
    """The spring's stretch outside the lost motion (zero inside the clearance)."""
    if delta > half_gap:
        return delta - half_gap
    if delta < -half_gap:
        return delta + half_gap
    return 0.0
