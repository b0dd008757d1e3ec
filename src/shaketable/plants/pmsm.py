"""The permanent-magnet synchronous motor's parameters: its nameplate (Table 3) and what the
real motor has beyond it. The dq equations and the torque are laws/pmsm.py's."""

from __future__ import annotations

from dataclasses import dataclass

from shaketable.laws.pmsm import torque_constant_n_m_per_a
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
        return torque_constant_n_m_per_a(self.pole_pairs, self.flux_wb)


@dataclass(frozen=True)
class MotorEffectsParams:
    """What the real motor has beyond its nameplate (the realistic twin, docs/model.md).

    Kt and R deviate from the nameplate (datasheet tolerances about +-10 %; the defaults are a
    typical unit at half of it), and drift with winding temperature: copper +0.393 %/K,
    NdFeB magnets' remanence -0.12 %/K, from a first-order thermal model of the winding.
    Cogging is periodic in the shaft angle (36 slots with 16 poles: 144 periods a turn); the
    torque ripple is the 6th electrical harmonic. Both in per cent of the rated torque / torque.
    """

    kt_deviation: float = -0.05
    resistance_deviation: float = 0.05
    rated_current_a: float = 3.5  # continuous; the drive's 10 A is about 3x peak
    cogging_pct_rated: float = 1.0
    cogging_periods_per_rev: int = 144
    ripple_pct: float = 2.0
    ripple_harmonic: int = 6
    nameplate_temperature_c: float = 20.0
    ambient_temperature_c: float = 25.0
    start_temperature_c: float = 25.0
    copper_coefficient_per_k: float = 0.00393
    magnet_coefficient_per_k: float = -0.0012
    thermal_resistance_k_per_w: float = 0.6
    thermal_time_constant_s: float = 1800.0

    def __post_init__(self) -> None:
        from shaketable.params import require_nonnegative, require_range

        require_range("motor_effects.kt_deviation", self.kt_deviation, -0.5, 0.5)
        require_range("motor_effects.resistance_deviation", self.resistance_deviation, -0.5, 0.5)
        require_positive("motor_effects.rated_current_a", self.rated_current_a)
        require_nonnegative("motor_effects.cogging_pct_rated", self.cogging_pct_rated)
        require_positive("motor_effects.cogging_periods_per_rev", self.cogging_periods_per_rev)
        require_nonnegative("motor_effects.ripple_pct", self.ripple_pct)
        require_positive("motor_effects.ripple_harmonic", self.ripple_harmonic)
        require_positive("motor_effects.thermal_resistance_k_per_w",
                         self.thermal_resistance_k_per_w)
        require_positive("motor_effects.thermal_time_constant_s", self.thermal_time_constant_s)

    @property
    def thermal_capacity_j_per_k(self) -> float:
        return self.thermal_time_constant_s / self.thermal_resistance_k_per_w
