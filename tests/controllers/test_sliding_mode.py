"""SMC (sign, sat) and FSMC in closed loop with an independent test plant (ctrl_testplant)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctrl_testplant import (
    BETA_HAT,
    J_HAT,
    J_TRUE,
    L_M_PER_RAD,
    plant_params,
    quake_reference,
    simulate,
    sine_reference,
)

from shaketable.controllers.dispatch import CTRL, control_step
from shaketable.controllers.factory import make_controller
from shaketable.controllers.fsmc import FSMCParams
from shaketable.controllers.pid import PIDParams
from shaketable.controllers.sliding_mode import SMCParams
from shaketable.errors import ConfigError
from shaketable.estimators.model import EstimatorModelParams
from shaketable.metrics.chattering import hf_power_pct, window_rms

T = np.arange(20000) * 1e-3


def _run(name: str, ref: np.ndarray, pp: np.ndarray, noisy: bool, seed: int = 0,
         x0: float = 0.0, v0: float = 0.0, use_load: bool = False):
    kind, p, s0, _ = make_controller(name)
    noise = np.random.default_rng(seed).standard_normal(ref.shape[0])
    return simulate(kind, p, s0, ref, pp, noisy, noise, 100.0, 0.0098, 0.0196, use_load, x0, v0)


def _nrmse(y: np.ndarray, r: np.ndarray) -> float:
    return float(100.0 * np.sqrt(np.mean((y - r) ** 2)) / np.max(np.abs(r)))


def test_equivalent_control_and_sign_convention() -> None:
    p = SMCParams()
    ref = np.array([0.002, 0.05, 3.0])
    fb = np.array([0.001, 0.04, 1.0, 0.2, 1.0])
    l = L_M_PER_RAD
    e_x, e_v = 0.001, 0.01
    assert e_v + 50.0 * e_x > 0.01  # s = 0.06 m/s > phi: saturated
    u_eq = BETA_HAT * 0.04 / l + 0.2 + J_HAT * (3.0 + 50.0 * e_v) / l
    assert control_step(CTRL.SMC, p.to_array(), p.initial_state(), ref, fb, 1e-3) == \
        pytest.approx(u_eq + 0.88, rel=1e-12)
    fb_no_load = fb.copy()
    fb_no_load[4] = 0.0  # the estimator gives no load torque: fb[3] must be ignored
    assert control_step(CTRL.SMC_SIGN, p.to_array(), p.initial_state(), ref, fb_no_load,
                        1e-3) == pytest.approx(u_eq - 0.2 + 0.88, rel=1e-12)
    # Inside the layer: linear in s; table ahead of the reference -> negative action.
    fb2 = np.array([0.002, 0.0545, 3.0, 0.0, 0.0])
    s_state = p.initial_state()
    u = control_step(CTRL.SMC, p.to_array(), s_state, ref, fb2, 1e-3)
    assert s_state[0] == pytest.approx(-0.0045)
    u_eq2 = BETA_HAT * 0.0545 / l + J_HAT * (3.0 + 50.0 * -0.0045) / l
    assert u == pytest.approx(u_eq2 + 0.88 * -0.45, rel=1e-12)


@pytest.mark.parametrize("name", ["smc", "smc-sign", "fsmc"])
@pytest.mark.slow
def test_nominal_reaching_and_staying(name: str) -> None:
    # Exact nominal model (J = J_hat, beta = beta_hat, nothing else), exact feedback, the
    # table starts 3 mm and 40 mm/s off the reference: s(0) = -0.04 - 50 * 0.003 = -0.19 m/s.
    ref = sine_reference(3.0, 1.0, 0.08, ramp_s=0.5)
    x, _, _, _, s = _run(name, ref, plant_params(), False, x0=0.003, v0=0.04)
    k, phi = 0.88, 0.01
    s0 = abs(s[0])
    assert s0 > 10 * phi
    # Outside the layer the exact model gives ds/dt = -k l / J_hat * sgn(s) (eq. 17 with
    # eta = k l / J_hat): the layer is reached by t_r = |s0| / eta (+ 2 periods of sampling).
    eta = k * L_M_PER_RAD / J_HAT
    t_reach = s0 / eta + 2e-3
    band = phi if name != "smc-sign" else 1.5 * eta * 1e-3  # sign: one period's switching
    if name == "fsmc":
        band = FSMCParams().s_scale_m_s  # the fuzzy action's soft region
        t_reach *= 1.0 / 0.6  # FIS(s alone) saturates at 0.6 k (rule ze -> pm)
    inside = np.abs(s) <= band
    first = int(np.argmax(inside))
    assert inside.any() and first * 1e-3 <= t_reach, (first, t_reach)
    assert inside[first:].all(), "left the boundary layer after reaching it"
    # ... and then converges to the surface (sign: keeps switching across it) and tracks.
    if name != "smc-sign":
        assert np.max(np.abs(s[1500:])) < 0.3 * band
    assert np.max(np.abs(x[1500:] - ref[1500:, 0])) < 5e-5


def _robust_cases():
    for jf in (0.64, 1.57):
        for bf in (0.9, 1.1):
            yield jf, bf


@pytest.mark.parametrize(("jf", "bf"), list(_robust_cases()))
@pytest.mark.slow
def test_fsmc_robust_to_table_2_ranges(jf: float, bf: float) -> None:
    # J and beta at the corners of Table 2's relative ranges, plus what the controller's model
    # does not have: Coulomb (15 N) and viscous (40 N s/m) friction, the 11.9 kg 5 Hz SDOF
    # structure, a current-loop lag, quantised encoder, filtered velocity, accelerometer noise
    # with EMI. Bound: velocity RMSE < 2.5 % and position RMSE < 1 % of the reference peak.
    pp = plant_params(j=jf * J_HAT, beta=bf * BETA_HAT, coulomb_n=15.0, viscous_n_s_m=40.0,
                      struct_kg=11.9, current_lag_s=3e-4)
    q = quake_reference(20.0, seed=1)
    x, v, _, _, _ = _run("fsmc", q, pp, True)
    assert _nrmse(v, q[:, 1]) < 2.5
    assert _nrmse(x, q[:, 0]) < 1.0
    sine = sine_reference(4.0, 2.0, 0.1)
    _, v, _, _, _ = _run("fsmc", sine, pp, True)
    assert _nrmse(v[1000:], sine[1000:, 1]) < 2.5


def test_chattering_sign_vs_sat_vs_fsmc(capsys) -> None:
    # The true table (J from eq. 11, friction, current lag) with noisy feedback, quake-like
    # reference; chattering in the paper's 10-15 s window and above 25 Hz.
    pp = plant_params(j=J_TRUE, coulomb_n=15.0, viscous_n_s_m=40.0, current_lag_s=3e-4)
    q = quake_reference(20.0, seed=1)
    out = {}
    for name in ("smc-sign", "smc", "fsmc"):
        _, v, _, u, _ = _run(name, q, pp, True)
        out[name] = (window_rms(T, u), hf_power_pct(T, u), _nrmse(v, q[:, 1]))
    with capsys.disabled():
        for name, (r, hf, ve) in out.items():
            print(f"\n  {name:9s} rms(10-15 s) {r:.4f} N m  >25 Hz {hf:5.1f} %  v-NRMSE {ve:.2f} %")
    assert out["smc-sign"][0] > 3.0 * out["smc"][0]
    assert out["smc-sign"][0] > 3.0 * out["fsmc"][0]
    assert out["smc-sign"][1] > 80.0 > 2 * max(out["smc"][1], out["fsmc"][1])


@pytest.mark.slow
def test_fsmc_needs_its_accel_filter_with_raw_acceleration() -> None:
    # Documented design constraint: with the filter off, the acceleration-error path's loop
    # gain (k FIS'(0) / FIS(1,1) / sdot_scale) l / J exceeds 1 at 1 kHz and the command
    # oscillates at Nyquist even with exact feedback, here at Table 2's lowest J (gain 1.6).
    pp = plant_params(j=0.64 * J_HAT)
    q = sine_reference(3.0, 1.0, 0.08)
    kind, p, s0, _ = make_controller("fsmc", accel_filter_hz=0.0)
    noise = np.zeros(q.shape[0])
    u_raw = simulate(kind, p, s0, q, pp, False, noise, 100.0, 0.0, 0.0, False)[3]
    u_flt = _run("fsmc", q, pp, False)[3]
    t = T[: q.shape[0]]
    assert hf_power_pct(t, u_raw) > 50.0 > 10 * hf_power_pct(t, u_flt)


def test_factory_and_validation() -> None:
    kind, p, s0, params = make_controller("FSMC", alpha_per_s=40.0)
    assert kind == CTRL.FSMC and params.alpha_per_s == 40.0 and p[4] == 40.0
    assert s0.shape == (4,) and not s0.any()
    # From the lab's nominal model only: the plant's values have no way in.
    tv = EstimatorModelParams(lead_m=0.01, pole_pairs=8, flux_wb=0.1827)
    _, _, _, pid = make_controller("pid", tv, current_limit_a=5.0)
    assert isinstance(pid, PIDParams)
    assert pid.torque_limit_n_m == pytest.approx(1.5 * 8 * 0.1827 * 5.0)
    assert pid.lead_m == 0.01
    _, _, _, smc = make_controller("smc", tv)
    assert smc.screw_m_per_rad == pytest.approx(0.01 / (2 * math.pi))
    with pytest.raises(ConfigError, match="expected one of"):
        make_controller("lqr")
    with pytest.raises(ConfigError, match="unknown smc parameter"):
        make_controller("smc", boundary_layer=0.02)
    with pytest.raises(ConfigError):
        SMCParams(boundary_layer_m_s=0.0)
    with pytest.raises(ConfigError):
        FSMCParams(resolution=200)
    with pytest.raises(ConfigError):
        FSMCParams(sdot_scale_m_s2=float("nan"))
