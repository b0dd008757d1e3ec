"""The closed loop: determinism, limit switches, partial results, tracking on a sine."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shaketable.metrics.tracking import rmse
from shaketable.sim.config import load_config
from shaketable.sim.runner import simulate


def _sine(amplitude_m=0.01, f_hz=1.0, duration_s=3.0, ramp_s=0.5):
    t = np.arange(0.0, duration_s, 1e-3)
    w = 2 * np.pi * f_hz
    env = np.clip(t / ramp_s, 0, 1)
    x = amplitude_m * env * np.sin(w * t)
    v = np.gradient(x, 1e-3)
    a = np.gradient(v, 1e-3)
    return SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=a)


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def test_same_seed_same_run(cfg):
    ref = _sine(duration_s=1.0)
    a = simulate(ref, cfg, seed=7)
    b = simulate(ref, cfg, seed=7)
    c = simulate(ref, cfg, seed=8)
    for name in ("x_m", "acc_meas_m_s2", "cam_x_m", "torque_cmd_n_m"):
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["acc_meas_m_s2"], c["acc_meas_m_s2"])


def test_pid_tracks_a_sine(cfg):
    r = simulate(_sine(), cfg)
    assert r.meta["safety_stop"] is None and not r.meta["partial"]
    assert rmse(r["x_m"], r["x_ref_m"]) < 0.02 * 0.01  # < 2 % of the amplitude
    cams = np.isfinite(r["cam_x_m"])
    assert 80 <= cams.sum() <= 92  # 30 frames/s over 3 s, the first ones still in flight


def test_limit_switch_stops_the_table_and_keeps_the_record(cfg):
    t = np.arange(0.0, 4.0, 1e-3)
    x = 0.12 * np.clip(t / 3.0, 0, 1)  # a ramp to 120 mm, beyond the 90 mm switches
    ref = SimpleNamespace(x_m=x, v_m_s=np.gradient(x, 1e-3), a_m_s2=np.zeros_like(x))
    r = simulate(ref, cfg)
    assert r.meta["safety_stop"] is not None and "limit switch" in r.meta["safety_stop"]
    assert r.meta["partial"]
    assert r.steps < t.size
    assert len(r["x_m"]) == r.steps and np.all(np.isfinite(r["x_m"]))
    assert abs(r["x_m"][-1]) > 0.085
    assert np.max(np.abs(r["x_m"])) < 0.0905


def test_structure_changes_the_run(cfg):
    ref = _sine(amplitude_m=0.005, f_hz=5.0, duration_s=2.0)
    bare = simulate(ref, cfg)
    flex = simulate(ref, cfg, structure=True)
    assert np.max(np.abs(flex["struct_u_m"])) > 1e-4  # the specimen resonates
    assert np.max(np.abs(bare["struct_u_m"])) == 0.0
    assert np.max(np.abs(flex["iq_a"])) > 1.2 * np.max(np.abs(bare["iq_a"]))


def test_rendered_camera_in_the_loop(cfg):
    """--camera rendered: frames rendered from the twin and measured by image processing."""
    ref = _sine(amplitude_m=0.02, f_hz=0.5, duration_s=2.0)
    # The ideal twin's camera has the exact latency this test compares at.
    r = simulate(ref, cfg, estimator="ukf", camera="rendered", seed=2, twin="ideal")
    assert r.meta["camera"] == "rendered"
    cam = r["cam_x_m"]
    k = np.flatnonzero(np.isfinite(cam))
    assert 50 <= k.size <= 60
    # Each sample describes the exposure ~58 ms before its delivery: compare with the truth there.
    lag = round((cfg.camera.latency_s + cfg.camera.exposure_s / 2) / 1e-3)
    err = cam[k] - r["x_m"][k - lag]
    assert np.sqrt(np.mean(err**2)) < 2e-4
    assert r.meta["true_R"][1] < (cfg.camera.noise_m) ** 2  # the rendered camera's own variance


def test_interrupt_keeps_what_was_recorded(cfg, tmp_path):
    """Ctrl-C between chunks ends the run cleanly; the folder says it is partial."""
    import json

    import h5py

    from shaketable.output.files import write_run

    def interrupt(k, n):
        if k > 500:
            raise KeyboardInterrupt

    r = simulate(_sine(duration_s=3.0), cfg, progress=interrupt)
    assert r.meta["interrupted"] and r.meta["partial"]
    assert 500 < r.steps < 3000
    assert np.all(np.isfinite(r["x_m"])) and len(r["t_s"]) == r.steps
    write_run(r, tmp_path, {"partial": r.meta["partial"], "steps": r.steps}, {}, plot=False)
    assert json.loads((tmp_path / "metrics.json").read_text())["partial"] is True
    with h5py.File(tmp_path / "signals.h5") as h5:
        assert bool(h5.attrs["partial"]) and h5["x_m"].shape == (r.steps,)


def test_controller_sections_of_the_configuration(tmp_path):
    from shaketable.sim.config import load_config
    from shaketable.sim.runner import build_controller

    f = tmp_path / "c.toml"
    f.write_text("[model]\nlead_m = 0.01\n[smc]\nboundary_layer_m_s = 0.002\n")
    cfg = load_config(f)
    assert cfg.smc.boundary_layer_m_s == 0.002
    assert cfg.smc.lead_m == cfg.fsmc.lead_m == cfg.pid.lead_m == 0.01  # follows the model's lead
    default = build_controller("smc", load_config()).arrays[0]
    assert not np.array_equal(build_controller("smc", cfg).arrays[0], default)
    f.write_text("[fsmc]\nswitching_gain = 1.0\n")
    with pytest.raises(Exception, match="switching_gain"):
        load_config(f)
