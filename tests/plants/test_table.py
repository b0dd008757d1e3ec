"""The twin's physics: RK4 order, energy balance, torque constant, back-EMF, drive limits."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shaketable.plants.drive import DriveParams
from shaketable.plants.friction import FrictionParams
from shaketable.plants.pmsm import MotorParams
from shaketable.plants.table import (
    PP,
    PX,
    ScrewParams,
    TableParams,
    derivative,
    drive_and_integrate,
    mechanical_energy_j,
    rk4_step,
)


def _integrate(p, x0, vd, vq, t_end, h):
    x = x0.copy()
    work = np.zeros((5, x.size))
    for _ in range(round(t_end / h)):
        rk4_step(p, x, vd, vq, h, work)
    return x


def test_rk4_is_fourth_order_on_the_plant():
    p = TableParams().pack(structure=True)
    x0 = np.array([0.3, 1.5, 2.0, 0.0, 1e-4, 0.0])
    exact = _integrate(p, x0, 5.0, 40.0, 0.02, 1e-6)
    errs = [np.max(np.abs(_integrate(p, x0, 5.0, 40.0, 0.02, h) - exact) / (np.abs(exact) + 1e-3))
            for h in (4e-4, 2e-4, 1e-4)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.6 < o < 4.4 for o in orders), (errs, orders)


def _lossless_table() -> TableParams:
    return TableParams(
        motor=dataclasses.replace(MotorParams(), viscous_n_m_s=0.0, resistance_ohm=1e-9),
        screw=ScrewParams(efficiency=1.0),
        friction=FrictionParams(coulomb_n=0.0, viscous_n_s_m=0.0),
        structure=dataclasses.replace(TableParams().structure, damping_ratio=0.0),
    )


def test_energy_is_conserved_with_damping_off():
    table = _lossless_table()
    p = table.pack(structure=True)
    m = table.motor
    x = np.array([0.0, 0.5, 3.0, 0.0, 2e-3, 0.0])

    def energy(x):
        electric = 1.5 * 0.5 * (m.ld_h * x[0] ** 2 + m.lq_h * x[1] ** 2)
        return mechanical_energy_j(p, x) + electric

    e0 = energy(x)
    x1 = _integrate(p, x, 0.0, 0.0, 0.5, 2e-5)
    assert abs(energy(x1) - e0) / e0 < 1e-6
    # and the energy really moved between shaft, structure and windings
    assert abs(mechanical_energy_j(p, x1) - mechanical_energy_j(p, x)) > 1e-3 * e0


def test_energy_balance_with_viscous_damping_and_input_power():
    """With R and beta on, E(t) - E(0) = input - resistive - viscous losses."""
    table = dataclasses.replace(_lossless_table(), motor=dataclasses.replace(
        MotorParams(), viscous_n_m_s=3e-3))
    p = table.pack(structure=False)
    m = table.motor
    x = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    vd, vq, h = 2.0, 20.0, 1e-5
    work = np.zeros((5, 6))
    e_in = e_loss = 0.0

    def energy(x):
        return mechanical_energy_j(p, x) + 0.75 * (m.ld_h * x[0] ** 2 + m.lq_h * x[1] ** 2)

    e0 = energy(x)
    for _ in range(20000):
        xa = x.copy()
        rk4_step(p, x, vd, vq, h, work)
        xm = 0.5 * (xa + x)  # midpoint rule on the powers
        e_in += 1.5 * (vd * xm[0] + vq * xm[1]) * h
        e_loss += (1.5 * m.resistance_ohm * (xm[0] ** 2 + xm[1] ** 2)
                   + m.viscous_n_m_s * xm[2] ** 2) * h
    assert energy(x) - e0 == pytest.approx(e_in - e_loss, rel=1e-4)


def test_torque_constant_at_standstill():
    table = TableParams()
    p = table.pack(structure=False)
    dx = np.zeros(6)
    current = 2.0
    derivative(p, np.array([0.0, current, 0.0, 0.0, 0.0, 0.0]), 0.0, current * 0.9585, dx)
    kt = 1.5 * 8 * 0.1827
    assert table.motor.torque_constant_n_m_per_a == pytest.approx(kt)
    assert dx[PX.W] * p[PP.J] == pytest.approx(kt * current, rel=1e-12)
    assert dx[PX.IQ] == pytest.approx(0.0, abs=1e-12)


def test_back_emf_at_steady_speed():
    p = TableParams().pack(structure=False)
    dx = np.zeros(6)
    w = 30.0
    derivative(p, np.array([0.0, 0.0, w, 0.0, 0.0, 0.0]), 0.0, 8 * w * 0.1827, dx)
    assert dx[PX.IQ] == pytest.approx(0.0, abs=1e-9)  # vq = p w lam exactly balances the EMF


def test_drive_tracks_torque_and_limits_current():
    table = TableParams()
    p = table.pack(structure=False)
    x = np.zeros(6)
    integ, work, vavg = np.zeros(2), np.zeros((5, 6)), np.zeros(2)
    kt = table.motor.torque_constant_n_m_per_a
    for _ in range(20):
        iq_ref = drive_and_integrate(p, x, kt, integ, 1e-3, work, vavg)
    assert iq_ref == pytest.approx(1.0, rel=1e-12)
    assert x[PX.IQ] == pytest.approx(1.0, rel=0.01)
    iq_ref = drive_and_integrate(p, x, 1e3, integ, 1e-3, work, vavg)
    assert iq_ref == pytest.approx(table.drive.current_limit_a)
    assert math.hypot(*vavg) <= table.drive.voltage_limit_v + 1e-9


def test_voltage_limit_caps_speed():
    """On a low bus the back-EMF bounds the speed: p w lam <= V_bus / sqrt(3)."""
    table = dataclasses.replace(TableParams(), drive=DriveParams(bus_voltage_v=40.0),
                                friction=FrictionParams(coulomb_n=0.0, viscous_n_s_m=0.0))
    p = table.pack(structure=False)
    x = np.zeros(6)
    integ, work, vavg = np.zeros(2), np.zeros((5, 6)), np.zeros(2)
    for _ in range(400):
        drive_and_integrate(p, x, 5.0, integ, 1e-3, work, vavg)
    w_max = table.drive.voltage_limit_v / (8 * 0.1827)
    assert x[PX.W] <= w_max * 1.001
    assert x[PX.W] > 0.8 * w_max


def test_structure_pushes_back_on_the_table():
    p_rigid = TableParams().pack(structure=False)
    p_flex = TableParams().pack(structure=True)
    x = np.array([0.0, 0.0, 0.0, 0.0, 1e-3, 0.0])  # specimen displaced relative to the table
    d_rigid, d_flex = np.zeros(6), np.zeros(6)
    derivative(p_rigid, x, 0.0, 0.0, d_rigid)
    derivative(p_flex, x, 0.0, 0.0, d_flex)
    assert d_rigid[PX.W] == 0.0
    assert d_flex[PX.W] > 0.0  # the spring pulls the table toward the specimen
    assert d_flex[PX.U] == 0.0 and x[PX.THETA] == 0.0
