"""Response spectra against a direct integration; metrics' definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import lfilter

from shaketable.metrics import spectra
from shaketable.metrics.spectra import pga_ratio, pseudo_acceleration_spectrum, spectrum_match
from shaketable.metrics.tracking import nrmse_pct, rmse


def _record(dt=1e-3, dur=8.0, seed=0):
    t = np.arange(0, dur, dt)
    rng = np.random.default_rng(seed)
    a = np.zeros_like(t)
    for f, amp, ph in zip(rng.uniform(0.5, 8, 12), rng.uniform(0.2, 1, 12),
                          rng.uniform(0, 6.28, 12), strict=True):
        a += amp * np.sin(2 * np.pi * f * t + ph)
    return t, a * np.sin(np.pi * t / dur) ** 2


@pytest.mark.slow
def test_psa_matches_a_direct_integration():
    # 4 s: the integrator's cost grows with the length, the agreement does not (measured
    # within 2e-6; a damping 4 % off or a period 0.5 % off misses 2e-3).
    t, a = _record(dur=4.0)
    for period in (0.1, 0.5, 1.5):
        w, z = 2 * math.pi / period, 0.05

        def rhs(tt, y, w=w, z=z):
            return [y[1], -np.interp(tt, t, a) - 2 * z * w * y[1] - w * w * y[0]]

        sol = solve_ivp(rhs, (0, t[-1]), [0, 0], t_eval=t, rtol=1e-9, atol=1e-12, max_step=5e-4)
        direct = w * w * np.max(np.abs(sol.y[0]))
        ours = pseudo_acceleration_spectrum(a, 1e-3, np.array([period]))[0]
        assert ours == pytest.approx(direct, rel=2e-3)


@pytest.mark.parametrize("dt_s", [1e-3, 5e-3, 0.02])
@pytest.mark.parametrize("damping", [0.0, 0.02, 0.05, 0.2, 0.7])
def test_closed_form_oscillator_equals_scipys_first_order_hold(dt_s, damping):
    """The closed-form filter against SciPy's cont2discrete(method='foh') as the oracle."""
    _, a = _record(dt=dt_s, dur=20.0)
    for period in (0.01, 0.05, 0.3, 1.0, 4.0):
        ours = lfilter(*spectra._sdof_filter(period, dt_s, damping), a)
        oracle = lfilter(*spectra._sdof_filter_general(2 * math.pi / period, dt_s, damping), a)
        assert np.max(np.abs(ours - oracle)) <= 1e-7 * np.max(np.abs(oracle))


def test_overdamped_oscillator_takes_the_general_path():
    _, a = _record()
    psa = pseudo_acceleration_spectrum(a, 1e-3, np.array([0.5]), damping=1.5)[0]
    assert np.isfinite(psa) and psa > 0


def test_psa_tends_to_pga_at_short_periods():
    _, a = _record()
    psa = pseudo_acceleration_spectrum(a, 1e-3, np.array([0.01]))[0]
    assert psa == pytest.approx(np.max(np.abs(a)), rel=0.03)


def test_spectrum_match_and_pga_ratio():
    _, a = _record()
    same = spectrum_match(a, a, 1e-3)
    assert same["share_within_band_pct"] == 100.0
    louder = spectrum_match(1.2 * a, a, 1e-3)
    assert louder["share_within_band_pct"] == 0.0
    assert louder["ratio_min"] == pytest.approx(1.2)
    assert pga_ratio(0.9 * a, a) == pytest.approx(0.9)


def test_paper_rmse_formula():
    x = np.array([1.0, 2.0, 3.0])
    assert rmse(x + 0.5, x) == pytest.approx(0.5)
    assert nrmse_pct(x + 0.3, x) == pytest.approx(10.0)
