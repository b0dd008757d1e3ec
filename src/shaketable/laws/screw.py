"""The ball screw's kinematics and the inertia it reflects onto the motor shaft.

    l = h / (2 pi)                 table travel per shaft radian, h the lead   (x = l theta)
    J = j + M l^2 / xi             (eq. 11), M the rigidly moving mass (eq. 8), xi the efficiency
"""

from __future__ import annotations

import math

__all__ = ["reflected_inertia_kg_m2", "travel_per_radian_m"]


def travel_per_radian_m(lead_m: float) -> float:
    """l = h / (2 pi): the table's travel per radian of the screw (m/rad)."""
    return lead_m / (2.0 * math.pi)


def reflected_inertia_kg_m2(rotor_inertia_kg_m2: float, moving_mass_kg: float,
                            m_per_rad: float, efficiency: float) -> float:
    """J = j + M l^2 / xi (eq. 11): the inertia on the motor shaft (kg m^2)."""
    return rotor_inertia_kg_m2 + moving_mass_kg * m_per_rad * m_per_rad / efficiency
