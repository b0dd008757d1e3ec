"""The disturbance observer: its response to a torque step on a rigid plant (scipy.signal as the
oracle), its bandwidth rule, its clamp, dropouts and its configuration's error paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal as sg

from shaketable.errors import ConfigError
from shaketable.estimators.model import EstimatorModelParams
from shaketable.observers.disturbance import (
    BANDWIDTH_PER_POLE,
    CROSSOVER_PER_POLE,
    DisturbanceObserverParams,
    design_bandwidth_hz,
    dob_step,
    initial_state,
    loop_delay_s,
)
from shaketable.observers.load_feedback import LoadFeedbackParams, load_feedback_kind

DT = 1e-3
MODEL = EstimatorModelParams()


def _rigid_run(p: np.ndarray, tau_n_m: np.ndarray, iq_a: float,
               dropout: tuple[int, int] | None = None) -> np.ndarray:
    """The observer's estimate on the nominal rigid plant J w' = Kt iq - beta w - tau, the
    torque held over each period and integrated exactly enough (100 sub-steps)."""
    j, b, kt = MODEL.inertia_kg_m2, MODEL.viscous_n_m_s, MODEL.torque_constant_n_m_per_a
    s = initial_state()
    w = theta = 0.0
    out = np.empty(tau_n_m.size)
    h = DT / 100
    for k, tau in enumerate(tau_n_m):
        th = theta
        if dropout is not None and dropout[0] <= k < dropout[1]:
            th = math.nan
        out[k] = dob_step(p, s, iq_a, th)
        for _ in range(100):
            a = (kt * iq_a - b * w - tau) / j
            theta += w * h + 0.5 * a * h * h
            w += a * h
    return out


def _q_step(f_bw_hz: float, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    wp = 2 * math.pi * f_bw_hz / BANDWIDTH_PER_POLE
    _, y, _ = sg.lsim(sg.lti([wp * wp], [1.0, 2 * wp, wp * wp]), u, t)
    return y


def test_torque_step_follows_q_with_the_designed_bandwidth() -> None:
    obs = DisturbanceObserverParams()
    f_bw = obs.bandwidth(DT, 500.0)
    p = obs.to_array(MODEL, DT, 10.0, 500.0)
    n, k0, step = 500, 100, 0.5
    t = np.arange(n) * DT
    tau = np.where(np.arange(n) >= k0, step, 0.0)
    est = _rigid_run(p, tau, iq_a=1.5)
    # The estimate describes t_{k-1} (central differences): compare with Q's response one
    # sample earlier.
    ref = _q_step(f_bw, t, tau)
    err = np.abs(est[1:] - ref[:-1]).max()
    assert err < 0.04 * step
    assert est[-1] == pytest.approx(step, rel=1e-3)
    # The test can tell bandwidths apart: Q at 1.3x or 1/1.3x is far off.
    for other in (1.3 * f_bw, f_bw / 1.3):
        assert np.abs(est[1:] - _q_step(other, t, tau)[:-1]).max() > 2 * err


def test_the_delay_rule_leaves_the_designed_phase_margin() -> None:
    delay = loop_delay_s(1e-3, DT, 500.0)
    f = design_bandwidth_hz(298.0, 3.0, delay, 60.0)
    assert 10.0 < f < 50.0  # tens of Hz, below 298 / 3
    wp = 2 * math.pi * f / BANDWIDTH_PER_POLE
    # L(s) = wp^2 e^{-s T} / (s (s + 2 wp)): |L| = 1 at the crossover, and the margin is 60 deg
    num, den = [wp * wp], [1.0, 2 * wp, 0.0]
    w_c = CROSSOVER_PER_POLE * wp
    _, h = sg.freqs(num, den, worN=[w_c])
    assert abs(h[0]) == pytest.approx(1.0, rel=1e-9)
    margin = 180.0 + math.degrees(np.angle(h[0])) - math.degrees(w_c * delay)
    assert margin == pytest.approx(60.0, abs=1e-6)
    # Without delay the axial mode decides.
    assert design_bandwidth_hz(298.0, 3.0, 1e-6, 60.0) == pytest.approx(298.0 / 3.0)


def test_estimate_is_clamped_and_holds_through_a_dropout() -> None:
    p = DisturbanceObserverParams(torque_bound_n_m=0.2).to_array(MODEL, DT, 10.0, 500.0)
    n = 400
    est = _rigid_run(p, np.full(n, 0.5), iq_a=1.0)
    assert est.max() == pytest.approx(0.2)
    p = DisturbanceObserverParams().to_array(MODEL, DT, 10.0, 500.0)
    est = _rigid_run(p, np.full(n, 0.3), iq_a=1.0, dropout=(300, 305))
    assert np.all(est[300:305] == est[299])  # held, no spike from a stale difference
    assert np.abs(est[305:] - 0.3).max() < 1e-3


def test_the_clamp_defaults_to_the_drives_peak_torque() -> None:
    p = DisturbanceObserverParams().to_array(MODEL, DT, 10.0, 500.0)
    assert p[1] == pytest.approx(MODEL.torque_constant_n_m_per_a * 10.0)


@pytest.mark.parametrize("field, value", [("bandwidth_hz", -1.0), ("mode_ratio", 0.5),
                                          ("phase_margin_deg", 80.0), ("axial_mode_hz", 0.0)])
def test_bad_observer_settings_are_config_errors(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field):
        DisturbanceObserverParams(**{field: value})


def test_load_feedback_names() -> None:
    assert [load_feedback_kind(n) for n in ("none", "filter", "dob")] == [0, 1, 2]
    with pytest.raises(ConfigError, match="'dobb' is unknown; expected one of none, filter, dob"):
        load_feedback_kind("dobb")
    with pytest.raises(ConfigError, match=r"load_feedback\.source"):
        LoadFeedbackParams(source="observer")
