"""Permanent-magnet synchronous motor in the rotor dq frame (paper eq. 1, signs corrected).

    Ld did/dt = vd - R id + p w Lq iq
    Lq diq/dt = vq - R iq - p w (Ld id + lam)
    Te        = 1.5 p (lam iq + (Ld - Lq) id iq)

The paper's eq. (1) has sign slips (and Ld where Lq belongs in the back-EMF term); this is the
standard amplitude-invariant form (DESIGN.md section 3). 1.5 p lam is the torque constant Kt.
"""

from __future__ import annotations

from dataclasses import dataclass

from shaketable.params import require_positive


@dataclass(frozen=True)
class MotorParams:
    ld_h: float = 0.00525
    lq_h: float = 0.00525
    resistance_ohm: float = 0.9585
    pole_pairs: int = 8
    flux_wb: float = 0.1827
    rotor_inertia_kg_m2: float = 8.05512e-4
    viscous_n_m_s: float = 3.035e-4

    def __post_init__(self) -> None:
        require_positive("motor.ld_h", self.ld_h)
        require_positive("motor.lq_h", self.lq_h)
        require_positive("motor.resistance_ohm", self.resistance_ohm)
        require_positive("motor.pole_pairs", self.pole_pairs)
        require_positive("motor.flux_wb", self.flux_wb)
        require_positive("motor.rotor_inertia_kg_m2", self.rotor_inertia_kg_m2)
        if self.viscous_n_m_s < 0:
            require_positive("motor.viscous_n_m_s", self.viscous_n_m_s)

    @property
    def torque_constant_n_m_per_a(self) -> float:
        """Kt = 1.5 p lam (N m/A), valid for id = 0 or Ld = Lq."""
        return 1.5 * self.pole_pairs * self.flux_wb
