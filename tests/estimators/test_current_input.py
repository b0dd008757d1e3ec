"""The filters' model with the drive's measured q current as input (no applied voltages),
replayed on a run of the ideal twin: its sample's measured current is the twin's q current."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.estimators.bundles import FilterArrays, Measurement
from shaketable.estimators.dispatch import estimate_step
from shaketable.estimators.factory import make_estimator_from_config
from shaketable.estimators.model import EstimatorModelParams
from shaketable.sim.config import load_config
from shaketable.sim.runner import simulate


def _sines(duration_s=3.0, ramp_s=0.5):
    t = np.arange(0.0, duration_s, 1e-3)
    env = np.clip(t / ramp_s, 0, 1)
    x = env * (0.01 * np.sin(2 * np.pi * 1.0 * t) + 0.003 * np.sin(2 * np.pi * 3.7 * t))
    v = np.gradient(x, 1e-3)
    return SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=np.gradient(v, 1e-3))


@pytest.fixture(scope="module")
def twin_run():
    cfg = load_config()
    run = simulate(_sines(), cfg, controller="pid", estimator="none", twin="ideal", seed=1)
    return cfg, run.signals


def _replay(cfg, s, name, model_input, current=None):
    """RMSE of the velocity (m/s) and of the load torque (N m) estimated by the filter fed the
    run's monitors, encoder and accelerometer; the load is the twin's, Kt iq - beta w - J dw/dt
    (friction: the ideal twin is the nominal model otherwise)."""
    cfg = replace(cfg, model=replace(cfg.model, input=model_input))
    est = make_estimator_from_config(name, cfg)
    x, P, Q, R, aux = est.x.copy(), est.P.copy(), est.Q.copy(), est.R.copy(), est.aux.copy()
    x[3] = s["x_m"][0] / cfg.model.m_per_rad
    vd, vq = s["vd_v"], s["vq_v"]
    if model_input == "current":
        vd = vq = np.full_like(vd, np.nan)  # a drive that reports no voltages
    iq = s["iq_a"] if current is None else current
    enc, acc, v_true = s["enc_x_m"], s["acc_meas_m_s2"], s["v_m_s"]
    mask, age, fb = np.array([1.0, 0.0, 1.0]), np.zeros(3), np.zeros(5)
    m = cfg.model
    load = (m.torque_constant_n_m_per_a * s["iq_a"] - m.viscous_n_m_s * v_true / m.m_per_rad
            - m.inertia_kg_m2 * s["a_m_s2"] / m.m_per_rad)
    err, err_load = np.zeros(enc.size), np.zeros(enc.size)
    for k in range(1, enc.size):
        y = np.array([enc[k], np.nan, acc[k]])
        estimate_step(est.kind, FilterArrays(est.p, x, P, Q, R, aux),
                      np.array([vd[k], vq[k], iq[k]]), Measurement(y, mask, age), fb)
        err[k] = fb[1] - v_true[k]
        err_load[k] = fb[3] - load[k]
    return float(np.sqrt(np.mean(err[500:] ** 2))), float(np.sqrt(np.mean(err_load[500:] ** 2)))


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_current_input_tracks_the_twin_as_the_voltage_model_does(twin_run, name):
    cfg, s = twin_run
    v_voltage, _ = _replay(cfg, s, name, "voltage")
    v_current, load_current = _replay(cfg, s, name, "current")
    # of the same order, not as good: the applied voltage also carries the back-EMF p lam w, a
    # measurement of the speed the current does not give (about 5x on this run)
    assert v_current < 10.0 * v_voltage
    # the input matters: told the current is zero, the filter takes the motor's torque for load
    _, load_blind = _replay(cfg, s, name, "current", current=np.zeros_like(s["iq_a"]))
    assert load_blind > 5.0 * load_current


@pytest.mark.parametrize("name", ["aekf", "aukf", "sage-husa"])
def test_adaptive_filters_refuse_the_current_input(name):
    cfg = load_config()
    cfg = replace(cfg, model=replace(cfg.model, input="current"))
    with pytest.raises(ConfigError, match="current"):
        make_estimator_from_config(name, cfg)


def test_unknown_input_is_refused():
    with pytest.raises(ConfigError, match="input"):
        EstimatorModelParams(input="torque")


@pytest.mark.parametrize("args, named", [
    (("--estimator", "aukf", "--filter-input", "current"), "aukf"),
    (("--estimator", "ekf", "--filter-input", "torque"), "torque"),
])
def test_run_refuses_a_filter_input_it_cannot_use(cli_in_process, tmp_path, args, named):
    r = cli_in_process("run", *args, "--duration", "1", "--out", str(tmp_path / "r"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and named in lines[0]
    assert not (tmp_path / "r").exists()
