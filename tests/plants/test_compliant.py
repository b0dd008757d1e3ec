"""The realistic twin's plant: energy balance, RK4 order, the drivetrain's mode and what the two
encoders see (compliance, lost motion, lead error), plant draws, stiffness guard."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.plants import compliant as c
from shaketable.plants.friction import stribeck_force
from shaketable.plants.table import PP
from shaketable.plants.uncertainty import TABLE2_J_RANGE_KG_M2, draw_plant
from shaketable.sim.config import load_config
from shaketable.sim.effects import only
from shaketable.sim.runner import simulate


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def _mech_only(p: np.ndarray) -> np.ndarray:
    """No electrical coupling: zero flux and huge inductances keep the currents at zero."""
    q = p.copy()
    q[PP.FLUX] = 0.0
    q[c.QP.FLUX20] = 0.0
    q[PP.LD] = q[PP.LQ] = 1e9
    return q


def _losses_w(p: np.ndarray, x: np.ndarray) -> float:
    """Power dissipated by every loss of the compliant mechanics, written independently."""
    w, vs = x[c.CX.W], x[c.CX.VS]
    f_ax, leff, _, dz = c.axial_force(p, x)
    loss = p[PP.BETA] * w * w
    loss += stribeck_force(w, p[c.QP.S_FC], p[c.QP.S_FS], p[c.QP.S_VS], p[c.QP.S_VISC],
                           p[c.QP.S_VEPS]) * w
    loss += stribeck_force(vs, p[c.QP.G_FC], p[c.QP.G_FS], p[c.QP.G_VS], p[c.QP.G_VISC],
                           p[c.QP.G_VEPS]) * vs
    loss += p[c.QP.ETA_LOSS] * abs(leff * f_ax) * np.tanh(w / p[c.QP.S_VEPS]) * w
    if dz != 0.0:
        rel = leff * w - vs
        loss += p[c.QP.CAX] * rel * rel
    if p[PP.STRUCT] > 0.5:
        loss += p[PP.CS] * x[c.CX.UD] ** 2
    return loss


@pytest.mark.parametrize("structure", [False, True])
def test_energy_balance_with_every_loss(cfg, structure):
    """dE/dt along the flow equals minus the dissipated power, at states in and out of the
    lost motion, with cogging, lead error, position-dependent stiffness and the specimen."""
    p = _mech_only(c.pack_compliant(cfg, structure))
    p[c.QP.HALFGAP] = 3e-6
    rng = np.random.default_rng(1)
    dx = np.zeros(c.N_COMPLIANT_X)
    for _ in range(50):
        x = np.zeros(c.N_COMPLIANT_X)
        x[c.CX.W] = rng.normal(0, 10.0)
        x[c.CX.THETA] = rng.uniform(-20, 20)
        xn, _ = c.nut_position(p, x[c.CX.THETA])
        x[c.CX.XS] = xn - rng.normal(0, 8e-6)
        x[c.CX.VS] = x[c.CX.W] * p[PP.L] + rng.normal(0, 0.01)
        if structure:
            x[c.CX.U], x[c.CX.UD] = rng.normal(0, 1e-3), rng.normal(0, 0.02)
        c.compliant_derivative(p, x, 0.0, 0.0, dx)
        eps = 1e-7
        de = (c.compliant_energy_j(p, x + eps * dx) - c.compliant_energy_j(p, x - eps * dx)) / (
            2 * eps)
        assert de == pytest.approx(-_losses_w(p, x), rel=1e-5, abs=1e-9)


def test_rk4_is_fourth_order_on_the_compliant_plant(cfg):
    p = _mech_only(c.pack_compliant(cfg, True))
    # The dead band's kink at contact and the efficiency loss's |F| kink at every zero crossing
    # of the axial force cost RK4 its order there; the smooth rest keeps it.
    p[c.QP.HALFGAP] = 0.0
    p[c.QP.ETA_LOSS] = 0.0
    x0 = np.zeros(c.N_COMPLIANT_X)
    x0[c.CX.W] = 20.0
    x0[c.CX.XS] = -5e-6
    x0[c.CX.VS] = 0.06

    def run(h: float, t_end: float = 0.01) -> np.ndarray:
        x = x0.copy()
        work = np.zeros((5, x.size))
        for _ in range(round(t_end / h)):
            c.compliant_rk4(p, x, 0.0, 0.0, h, work)
        return x

    ref = run(1e-6)
    errs = [np.abs(run(h) - ref)[c.CX.XS] for h in (2e-4, 1e-4, 5e-5)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.5), orders


def _white_noise_torque_run(cfg, seconds=8.0):
    """Open loop: band-limited white-noise torque through the realistic rig step."""
    from shaketable.sim.datagram import N_SAMPLE
    from shaketable.sim.twin import (
        TWIN_REALISTIC,
        TwinArrays,
        initial_state,
        rig_step,
        seed_twin_noise,
        sensor_constants,
    )

    cfg = only(cfg, ["drive"])
    p = c.pack_compliant(cfg, False)
    # Friction off: a stage stuck by friction would turn the free-free mode into the motor
    # oscillating against a clamped stage (docs/model.md); here the stiffness alone is tested.
    # Likewise without the lost motion: um-level vibration rattling in a 4 um gap lowers the
    # apparent mode (the nut spends part of each cycle out of contact).
    p[[c.QP.G_FC, c.QP.G_FS, c.QP.S_FC, c.QP.S_FS, c.QP.ETA_LOSS, c.QP.HALFGAP]] = 0.0
    n = int(seconds * 1000)
    xp, rs = initial_state(p, TWIN_REALISTIC)
    seed_twin_noise(3)
    sp = sensor_constants(1e-3, 5e-6, 2 * np.pi / 1e4, 0.09, TWIN_REALISTIC)
    acc_p = cfg.accelerometer.pack()
    rng = np.random.default_rng(0)
    torque = 0.4 * rng.standard_normal(n)
    z_acc, z_emi, z_walk = np.zeros((n, 10)), np.zeros(n + 1), np.zeros(n)
    work, dx, smp, cmd = np.zeros((5, xp.size)), np.zeros(xp.size), np.zeros(N_SAMPLE), np.zeros(4)
    tw = TwinArrays(p, xp, rs, acc_p, sp, z_acc, z_emi, z_walk, work, dx)
    a = np.zeros(n)
    cmd[2] = 1.0
    for k in range(n):
        cmd[1] = torque[k] - 2.0 * xp[c.CX.W] * 0.01 - 5.0 * xp[c.CX.THETA] * 0.01  # stay centred
        rig_step(k, cmd, tw, smp)
        c.compliant_derivative(p, xp, rs[4], rs[5], dx)
        a[k] = dx[c.CX.VS]
    return p, torque, a


def test_white_noise_shows_the_axial_mode_where_the_stiffness_puts_it(cfg):
    from scipy.signal import csd, welch

    p, torque, a = _white_noise_torque_run(cfg)
    f, pxy = csd(torque, a, fs=1000, nperseg=1024)
    _, pxx = welch(torque, fs=1000, nperseg=1024)
    h = np.abs(pxy / pxx)
    band = (f > 100) & (f < 490)
    f_peak = f[band][np.argmax(h[band])]
    assert f_peak == pytest.approx(c.axial_mode_hz(p), rel=0.1)


def _slow_motion(amplitude_m: float, f_hz: float, seconds: float):
    t = np.arange(0.0, seconds, 1e-3)
    x = amplitude_m * np.sin(2 * np.pi * f_hz * t) * np.clip(t / 0.5, 0, 1)
    v = np.gradient(x, 1e-3)
    return SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=np.gradient(v, 1e-3))


def _fine_encoders(cfg):
    # Sub-micron encoders so that what separates them is the drivetrain, not the counts.
    return replace(cfg, linear_encoder=replace(cfg.linear_encoder, resolution_m=1e-8),
                   shaft_encoder=replace(cfg.shaft_encoder, pulses_per_rev=2_000_000))


def test_encoders_disagree_by_the_lost_motion(cfg):
    gap = 20e-6
    c2 = _fine_encoders(only(cfg, []))
    c2 = replace(c2, drivetrain=replace(c2.drivetrain, lost_motion_m=gap, lead_wobble_m=0.0,
                                        lead_error_per_300mm_m=0.0))
    r = simulate(_slow_motion(0.01, 0.5, 4.0), c2, twin="realistic")
    diff = r["shaft_x_m"] - r["enc_x_m"]
    v = r["v_m_s"]
    fwd, bwd = np.median(diff[v > 0.01]), np.median(diff[v < -0.01])
    assert fwd - bwd == pytest.approx(gap, rel=0.15)


def test_encoders_disagree_by_the_lead_error(cfg):
    slope_300 = 52e-6
    c2 = _fine_encoders(only(cfg, []))
    c2 = replace(c2, drivetrain=replace(c2.drivetrain, lost_motion_m=0.0, lead_wobble_m=0.0,
                                        lead_error_per_300mm_m=slope_300))
    r = simulate(_slow_motion(0.06, 0.25, 4.0), c2, twin="realistic")
    # The lab reads the shaft with the nominal lead: the stage is ahead by e300 x / 300 mm.
    diff = r["enc_x_m"] - r["shaft_x_m"]
    slope = np.polyfit(r["shaft_x_m"], diff, 1)[0]
    assert slope == pytest.approx(slope_300 / 0.3, rel=0.05)


def test_encoders_disagree_by_the_compliance(cfg):
    c2 = _fine_encoders(only(cfg, []))
    soft = 5e6  # a soft housing makes the stretch large against everything else
    c2 = replace(c2, drivetrain=replace(c2.drivetrain, lost_motion_m=0.0, lead_wobble_m=0.0,
                                        lead_error_per_300mm_m=0.0, housing_stiffness_n_m=soft))
    r = simulate(_slow_motion(0.02, 2.0, 3.0), c2, twin="realistic")
    stretch = r["shaft_x_m"] - r["enc_x_m"]
    k = c2.drivetrain.stiffness_n_m(0.0)
    force = c2.table.stage.moving_mass_kg * r["a_m_s2"] + 40.0 * r["v_m_s"]
    late = slice(1000, None)
    compliance = np.polyfit(force[late], stretch[late], 1)[0]
    assert compliance == pytest.approx(1.0 / k, rel=0.1)


def test_plant_draws_vary_the_truth_not_the_model(cfg):
    draws = [draw_plant(cfg, s) for s in range(20)]
    js = np.array([d.table.reflected_inertia_kg_m2 for d in draws])
    assert TABLE2_J_RANGE_KG_M2[0] <= js.min() and js.max() <= TABLE2_J_RANGE_KG_M2[1]
    assert js.std() > 1e-4
    assert all(d.model == cfg.model and d.fsmc == cfg.fsmc for d in draws)
    assert draw_plant(cfg, 3) == draw_plant(cfg, 3)
    with pytest.raises(ConfigError, match="plant seed"):
        draw_plant(cfg, -1)


def test_friction_regularisation_keeps_rk4_stable(cfg):
    c2 = replace(cfg, guide_friction=replace(cfg.guide_friction, regularisation_velocity=1e-7))
    p = c.pack_compliant(c2, False)
    h = 1e-4
    assert p[c.QP.G_FS] / p[c.QP.G_VEPS] / p[c.QP.MSTAGE] * h == pytest.approx(c.FRICTION_RATE_H)
    p0 = c.pack_compliant(cfg, False)  # the defaults are left as configured
    assert p0[c.QP.G_VEPS] == cfg.guide_friction.regularisation_velocity


def test_a_too_stiff_drivetrain_is_refused(cfg):
    c2 = replace(cfg, drivetrain=replace(cfg.drivetrain, housing_stiffness_n_m=1e12,
                                         nut_stiffness_n_m=1e12, bearing_stiffness_n_m=1e12,
                                         screw_modulus_pa=1e14))
    with pytest.raises(ConfigError, match="axial mode"):
        c.pack_compliant(c2, False)


def test_inertia_in_the_plant_includes_the_screw(cfg):
    p = c.pack_compliant(cfg, False)
    d = cfg.drivetrain
    assert p[PP.J] == pytest.approx(cfg.motor.rotor_inertia_kg_m2 + d.screw_inertia_kg_m2
                                   + d.coupling_inertia_kg_m2)
    assert 200.0 < c.axial_mode_hz(p) < 400.0


# The mount's frequency, damping ratio and sub-step, up to a sub-step of half the mount's
# period (w h = 3.1; the twin's is 1.3): beyond, SciPy's expm itself loses digits.
MOUNTS = [(f, z, h) for f in (10.0, 200.0, 2000.0, 5000.0) for z in (1e-4, 0.05, 0.7, 1.0, 2.0)
          for h in (1e-5, 1e-4, 1e-3) if 2.0 * np.pi * f * h < 4.0]


@pytest.mark.parametrize(("frequency_hz", "damping_ratio", "h"), MOUNTS)
def test_the_mounts_discretisation_is_scipys_expm(frequency_hz, damping_ratio, h):
    """The held-input discretisation against SciPy's ``expm`` of the augmented matrix [[A, B],
    [0, 0]] h: equal to rounding in each coefficient's own unit (r, r' / w, a / w^2)."""
    from scipy.linalg import expm

    w = 2.0 * np.pi * frequency_hz
    aug = np.zeros((3, 3))
    aug[:2, :2] = [[0.0, 1.0], [-w * w, -2.0 * damping_ratio * w]]
    aug[1, 2] = -1.0
    e = expm(aug * h)
    oracle = [e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2], -w * w,
              -2.0 * damping_ratio * w]
    unit = np.array([1.0, 1.0 / w, w, 1.0, 1.0 / w**2, 1.0 / w, w * w, w])
    got = c.mount_coefficients(frequency_hz, damping_ratio, h)
    np.testing.assert_array_less(np.abs(got - oracle) / unit, 1e-14)
