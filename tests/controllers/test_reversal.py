"""Reversal compensation: the friction feed-forward's sign, the pulse at a reversal of the
commanded velocity (not at the first start), its decay, and the configuration's checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shaketable.controllers.reversal import N_REV_S, ReversalParams, reversal_step
from shaketable.errors import ConfigError

DT = 1e-3


def _run(params: ReversalParams, v_ref: np.ndarray) -> np.ndarray:
    p, s = params.to_array(DT), np.zeros(N_REV_S)
    return np.array([reversal_step(p, s, v) for v in v_ref])


def test_friction_feedforward_follows_the_commanded_direction():
    v = np.array([0.0, 0.01, 0.05, -0.05, -0.0001])
    out = _run(ReversalParams(coulomb_n_m=0.09), v)
    np.testing.assert_allclose(out, 0.09 * np.tanh(v / 0.001))


def test_pulse_at_each_reversal_and_not_at_the_start():
    t = np.arange(0.0, 2.0, DT)
    v = 0.02 * np.sin(2 * np.pi * 1.0 * t)  # starts forward, reverses at 0.5 s and 1.0 s
    out = _run(ReversalParams(pulse_n_m=0.2, pulse_time_s=0.005), v)
    assert np.all(np.abs(out[:400]) < 1e-12)  # the first direction taken: no pulse
    k = int(np.argmax(np.abs(out) > 0.0))
    assert 0.49 < t[k] < 0.51 and out[k] == pytest.approx(-0.2)  # now backward
    assert out[k + 5] == pytest.approx(-0.2 * math.exp(-5 * DT / 0.005))
    k2 = k + 400 + int(np.argmax(out[k + 400:] > 0.1))
    assert 0.99 < t[k2] < 1.01 and out[k2] == pytest.approx(0.2)


def test_off_by_default_and_bad_values():
    assert not ReversalParams().enabled
    with pytest.raises(ConfigError, match=r"reversal\.pulse_time_s"):
        ReversalParams(pulse_time_s=0.0)
    with pytest.raises(ConfigError, match=r"reversal\.coulomb_n_m"):
        ReversalParams(coulomb_n_m=-1.0)


@pytest.mark.parametrize("controller", ["pid", "tvc"])
def test_friction_feedforward_in_the_loop_cuts_the_reversal_error(controller):
    # On the ideal twin the friction is its [friction] Coulomb force at the table, 15 N, i.e.
    # 15 N l / xi at the shaft: fed forward at that value the error at reversals shrinks.
    import dataclasses
    from types import SimpleNamespace

    from shaketable.sim.config import load_config
    from shaketable.sim.runner import simulate

    cfg = load_config()
    tb = cfg.table
    t_c = cfg.friction.coulomb_n * tb.screw_m_per_rad / tb.screw.efficiency
    t = np.arange(0.0, 4.0, DT)
    x = 0.005 * np.sin(2 * np.pi * 0.5 * t) * np.clip(t / 0.5, 0.0, 1.0)
    v = np.gradient(x, DT)
    ref = SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=np.gradient(v, DT))
    with_ff = dataclasses.replace(cfg, reversal=ReversalParams(coulomb_n_m=t_c))
    errs = []
    for c in (cfg, with_ff):
        r = simulate(ref, c, controller=controller, twin="ideal", seed=2)
        errs.append(float(np.sqrt(np.mean((r["x_m"] - r["x_ref_m"])[1000:] ** 2))))
    assert errs[1] < 0.7 * errs[0], errs
