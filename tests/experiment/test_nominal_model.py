"""The algorithms are built from the nominal model and their own sections, never the truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from shaketable.sim.config import load_config
from shaketable.sim.runner import CONTROLLERS, ESTIMATORS, build_controller, build_estimator


def _wrong_plant(cfg):
    """Every plant truth the algorithms could be tempted to read, deliberately wrong."""
    return replace(
        cfg,
        motor=replace(cfg.motor, flux_wb=0.4, resistance_ohm=3.0, ld_h=0.02, lq_h=0.03,
                      rotor_inertia_kg_m2=4e-3, viscous_n_m_s=0.01, pole_pairs=4),
        screw=replace(cfg.screw, lead_m=0.005, efficiency=0.5),
        stage=replace(cfg.stage, stage_mass_kg=80.0, payload_kg=30.0),
        friction=replace(cfg.friction, coulomb_n=90.0),
        motor_effects=replace(cfg.motor_effects, kt_deviation=0.3),
        drivetrain=replace(cfg.drivetrain, nut_stiffness_n_m=1e7),
    )


@pytest.mark.parametrize("name", [e for e in ESTIMATORS if e != "none"])
def test_estimators_never_see_the_plant(name):
    cfg = load_config()
    right, _ = build_estimator(name, cfg)
    wrong, _ = build_estimator(name, _wrong_plant(cfg))
    for a, b in zip(right.arrays, wrong.arrays, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_controllers_never_see_the_plant(name, tmp_path):
    f = tmp_path / "wrong.toml"
    f.write_text("[motor]\nflux_wb = 0.4\nrotor_inertia_kg_m2 = 4e-3\n[screw]\nlead_m = 0.005\n"
                 "[stage]\nstage_mass_kg = 80.0\n")
    right = build_controller(name, load_config())
    wrong = build_controller(name, load_config(f))
    for a, b in zip(right.arrays, wrong.arrays, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_model_section_is_what_they_read(tmp_path):
    f = tmp_path / "model.toml"
    f.write_text("[model]\nrotor_inertia_kg_m2 = 9e-4\nlead_m = 0.01\n")
    cfg = load_config(f)
    est, _ = build_estimator("ukf", cfg)
    default, _ = build_estimator("ukf", load_config())
    assert not np.array_equal(est.arrays[0], default.arrays[0])
    assert cfg.pid.lead_m == cfg.fsmc.lead_m == 0.01
