"""Plant uncertainty: a documented distribution of the realistic twin's uncertain parameters,
drawn per run from its own seed (``--plant-seed``; none: the nominal plant).

Only the truth changes; the algorithms' ``[model]`` and the controllers' sections stay as the
lab wrote them. Every draw is uniform between the bounds below (docs/model.md gives the
sources):

    inertia        J of rotor and moving masses scaled so that the reflected J spans Table 2's
                   [0.000577, 0.001421] kg m^2 (the paper's own uncertainty on J)
    friction       guide and screw levels (Coulomb and static) x [0.5, 1.5]: lubrication,
                   temperature and preload state
    stiffness      nut and bearing rigidity x [0.7, 1.3] (catalogue values at a stated preload)
    lost motion    [1, 10] um (a preloaded precision nut)
    lead error     [-52, +52] um per 300 mm (JIS C7)
    structure      frequency x [0.8, 1.2], damping ratio [0.01, 0.05]
    Kt, R          deviation from nameplate [-10 %, +10 %] (datasheet tolerance)
    accelerometer  scale factor [-4 %, +4 %] (ADXL203 960-1040 mV/g)
    current        sensor offsets [-50, +50] mA each
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from shaketable.errors import ConfigError

TABLE2_J_RANGE_KG_M2 = (0.000577, 0.001421)
MAX_PLANT_SEED = 2**63 - 1


def draw_plant(cfg: Any, plant_seed: int) -> Any:
    """A TwinConfig whose truth sections are one draw of the distribution above."""
    if isinstance(plant_seed, bool) or not isinstance(plant_seed, int | np.integer) or not (
            0 <= plant_seed <= MAX_PLANT_SEED):
        raise ConfigError(f"plant seed {plant_seed!r}: expected a whole number in "
                          f"[0, 2**63 - 1]; give --plant-seed 0, 1, 2, ...")
    rng = np.random.default_rng([0x504C414E54, int(plant_seed)])  # "PLANT": not the noise seed

    def u(lo: float, hi: float) -> float:
        return float(rng.uniform(lo, hi))

    table = cfg.table
    j_now = table.reflected_inertia_kg_m2
    f_j = u(*TABLE2_J_RANGE_KG_M2) / j_now
    motor = replace(cfg.motor, rotor_inertia_kg_m2=cfg.motor.rotor_inertia_kg_m2 * f_j)
    stage = replace(cfg.stage, stage_mass_kg=cfg.stage.stage_mass_kg * f_j,
                    carriage_mass_kg=cfg.stage.carriage_mass_kg * f_j)
    g, s = cfg.guide_friction, cfg.screw_friction
    f_g, f_s = u(0.5, 1.5), u(0.5, 1.5)
    guide = replace(g, coulomb=g.coulomb * f_g, static=g.static * f_g)
    screw = replace(s, coulomb=s.coulomb * f_s, static=s.static * f_s)
    d = cfg.drivetrain
    drivetrain = replace(
        d, nut_stiffness_n_m=d.nut_stiffness_n_m * u(0.7, 1.3),
        bearing_stiffness_n_m=d.bearing_stiffness_n_m * u(0.7, 1.3),
        lost_motion_m=u(1e-6, 10e-6), lead_error_per_300mm_m=u(-52e-6, 52e-6))
    structure = replace(cfg.structure, frequency_hz=cfg.structure.frequency_hz * u(0.8, 1.2),
                        damping_ratio=u(0.01, 0.05))
    motor_effects = replace(cfg.motor_effects, kt_deviation=u(-0.1, 0.1),
                            resistance_deviation=u(-0.1, 0.1))
    accelerometer = replace(cfg.accelerometer, scale_factor_error=u(-0.04, 0.04))
    drive_effects = replace(cfg.drive_effects, current_offset_a_a=u(-0.05, 0.05),
                            current_offset_b_a=u(-0.05, 0.05))
    return replace(cfg, motor=motor, stage=stage, guide_friction=guide, screw_friction=screw,
                   drivetrain=drivetrain, structure=structure, motor_effects=motor_effects,
                   accelerometer=accelerometer, drive_effects=drive_effects)
