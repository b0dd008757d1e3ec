"""The realistic twin's effects, one group at a time (docs/model.md's per-effect table).

The compliant drivetrain (axial stiffness, lost motion, lead error, the screw's own inertia) is
the realistic twin's structure and stays in every variant; each other group can be neutralised:
its parameters set to what the ideal twin assumes. ``only(cfg, groups)`` keeps the named groups
as configured and neutralises the rest, so a run with ``only(cfg, ["friction"])`` shows what
friction alone does on top of the drivetrain.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from shaketable.errors import ConfigError
from shaketable.laws.screw import travel_per_radian_m
from shaketable.plants.friction import GuideFrictionParams, ScrewFrictionParams


def _friction(cfg: Any) -> dict[str, Any]:
    # The ideal twin's law: 15 N Coulomb and 40 N s/m at the stage, smoothed at 1 mm/s, no
    # stiction, no Stribeck dip, no screw drag.
    f = cfg.friction
    l = travel_per_radian_m(cfg.screw.lead_m)
    guide = GuideFrictionParams(coulomb=f.coulomb_n, static=f.coulomb_n, stribeck_velocity=1.0,
                                viscous=f.viscous_n_s_m, regularisation_velocity=f.smoothing_m_s)
    screw = ScrewFrictionParams(coulomb=0.0, static=0.0, stribeck_velocity=1.0, viscous=0.0,
                                regularisation_velocity=f.smoothing_m_s / l)
    return {"guide_friction": guide, "screw_friction": screw}


def _motor(cfg: Any) -> dict[str, Any]:
    me = cfg.motor_effects
    t = me.nameplate_temperature_c
    return {"motor_effects": replace(me, kt_deviation=0.0, resistance_deviation=0.0,
                                     cogging_pct_rated=0.0, ripple_pct=0.0,
                                     ambient_temperature_c=t, start_temperature_c=t,
                                     thermal_time_constant_s=1e12)}


def _drive(cfg: Any) -> dict[str, Any]:
    return {"drive_effects": replace(cfg.drive_effects, current_offset_a_a=0.0,
                                     current_offset_b_a=0.0, current_noise_a=0.0,
                                     current_adc_bits=32, pwm_delay_samples=0)}


def _delay(cfg: Any) -> dict[str, Any]:
    return {"latency": replace(cfg.latency, computation_steps=0, daq_latency_steps=0)}


def _accelerometer(cfg: Any) -> dict[str, Any]:
    # A rigid mount: a resonance far above the drive's 10 kHz with heavy damping passes the
    # stage's acceleration unchanged below 1 kHz (to 1e-4).
    return {"accelerometer": replace(cfg.accelerometer, scale_factor_error=0.0,
                                     mount_frequency_hz=1e5, mount_damping_ratio=0.7)}


def _camera(cfg: Any) -> dict[str, Any]:
    return {"camera": replace(cfg.camera, drop_probability=0.0, latency_jitter_s=0.0)}


NEUTRALISERS = {
    "friction": _friction,
    "motor": _motor,
    "drive": _drive,
    "delay": _delay,
    "accelerometer": _accelerometer,
    "camera": _camera,
}
GROUPS = tuple(NEUTRALISERS)


def only(cfg: Any, groups: list[str] | tuple[str, ...]) -> Any:
    """``cfg`` with every effect group not in ``groups`` neutralised (drivetrain always on)."""
    unknown = sorted(set(groups) - set(GROUPS))
    if unknown:
        raise ConfigError(f"effect group {unknown[0]!r} is unknown; expected some of "
                          f"{', '.join(GROUPS)}")
    changes: dict[str, Any] = {}
    for name, neutralise in NEUTRALISERS.items():
        if name not in groups:
            changes.update(neutralise(cfg))
    return replace(cfg, **changes)
