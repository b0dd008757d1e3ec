"""The disturbance observer in the compiled loop: on the ideal twin (the nominal model's
mechanics, the structure mounted) it estimates the twin's true load torque through Q; the
choice reaches the controllers that have a load-feedforward term and no other."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.signal as sg

from shaketable.errors import ConfigError
from shaketable.observers.disturbance import BANDWIDTH_PER_POLE
from shaketable.sim.config import load_config
from shaketable.sim.runner import CONTROL_DT_S, simulate


def _sine(amplitude_m=0.02, f_hz=2.0, duration_s=3.0, ramp_s=0.5):
    t = np.arange(0.0, duration_s, CONTROL_DT_S)
    w = 2 * np.pi * f_hz
    env = np.clip(t / ramp_s, 0, 1)
    x = amplitude_m * env * np.sin(w * t)
    v = np.gradient(x, CONTROL_DT_S)
    return SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=np.gradient(v, CONTROL_DT_S))


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def test_dob_estimates_the_ideal_twins_load_through_q(cfg):
    r = simulate(_sine(), cfg, controller="fsmc", estimator="none", structure=True,
                 twin="ideal", load_feedback="dob")
    assert r.meta["safety_stop"] is None and r.meta["load_feedback"] == "dob"
    tb = cfg.table
    l, xi = tb.screw_m_per_rad, tb.screw.efficiency
    f, ms = cfg.friction, cfg.structure.mass_kg
    v = r["v_m_s"]
    # The twin's load at the shaft (plants/table.py): friction, and the structure's reaction
    # m_s a_abs (its spring and damper force), through the screw's efficiency.
    f_fric = f.coulomb_n * np.tanh(v / f.smoothing_m_s) + f.viscous_n_s_m * v
    load = (f_fric + ms * r["struct_a_abs_m_s2"]) * l / xi
    f_bw = cfg.disturbance_observer.bandwidth(CONTROL_DT_S, cfg.drive.current_bandwidth_hz)
    t = np.arange(load.size) * CONTROL_DT_S
    est = r["tload_hat_n_m"]

    def error_rms(f_hz: float) -> float:
        wp = 2 * math.pi * f_hz / BANDWIDTH_PER_POLE
        _, q_load, _ = sg.lsim(sg.lti([wp * wp], [1.0, 2 * wp, wp * wp]), load, t)
        # the estimate describes t_{k-1}; after the first second (the ramp and Q's start)
        return float(np.sqrt(np.mean((est[1001:] - q_load[1000:-1]) ** 2)))

    load_rms = np.sqrt(np.mean(load[1000:] ** 2))
    # The current is sampled at t_{k-1} while the drive's loop moves it within the period,
    # and the Coulomb friction turns within a few steps at reversals: a few per cent remain.
    assert error_rms(f_bw) < 0.08 * load_rms
    assert min(error_rms(2 * f_bw), error_rms(f_bw / 2)) > 1.5 * error_rms(f_bw)
    # the structure's reaction is most of the load, not the friction alone
    struct_rms = np.sqrt(np.mean((ms * r["struct_a_abs_m_s2"][1000:] * l / xi) ** 2))
    assert struct_rms > 0.5 * load_rms


@pytest.mark.parametrize("controller", ["pid", "tvc"])
def test_pid_and_tvc_have_no_load_feedforward(cfg, controller):
    ref = _sine(duration_s=1.0)
    a = simulate(ref, cfg, controller=controller, load_feedback="none", seed=3)
    b = simulate(ref, cfg, controller=controller, load_feedback="dob", seed=3)
    np.testing.assert_array_equal(a["torque_cmd_n_m"], b["torque_cmd_n_m"])


def test_fsmc_takes_the_observers_estimate(cfg):
    ref = _sine(duration_s=1.0)
    a = simulate(ref, cfg, controller="fsmc", load_feedback="none", seed=3)
    b = simulate(ref, cfg, controller="fsmc", load_feedback="dob", seed=3)
    assert not np.array_equal(a["torque_cmd_n_m"], b["torque_cmd_n_m"])
    # without an estimator "filter" has no T_load state to feed: the same run as "none"
    c = simulate(ref, cfg, controller="fsmc", load_feedback="filter", seed=3)
    np.testing.assert_array_equal(a["torque_cmd_n_m"], c["torque_cmd_n_m"])


def test_bad_load_feedback_is_a_config_error(cfg):
    with pytest.raises(ConfigError, match="'observer' is unknown"):
        simulate(_sine(duration_s=0.1), cfg, load_feedback="observer")
