"""The H1 estimate on the twin against the linearised twin's analytic closed-loop response."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.lab.frf import h1_estimate, usable_band
from shaketable.lab.identify import identify
from shaketable.lab.linear_model import closed_loop_response
from shaketable.lab.twin import twin_options
from shaketable.sim.config import load_config

# Stated tolerance: where the coherence is >= 0.95 inside the usable band the measured H_aa is
# within 10 % (complex relative error, so magnitude and phase together: 0.1 rad ~ 6 deg) of the
# linearised model with Coulomb friction statistically linearised. Measured on this twin: at
# most 7-8 %, median about 2 % (docs/workflow.md).
TOL = 0.10


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.mark.parametrize("controller", ["pid", "tvc"])
def test_identified_response_matches_linearised_twin(cfg, controller):
    # The linearised model is the ideal (rigid) twin's; the realistic twin adds what it lacks.
    ident = identify(cfg, controller=controller, band_hz=(0.5, 50.0), rms_m_s2=0.5,
                     duration_s=24.0, seed=1, nperseg=2048, options=twin_options("ideal"))
    band = ident.usable_band_hz
    assert band is not None and band[0] < 2.0 and band[1] > 40.0
    f, h, coh = ident.frf_a.f_hz, ident.frf_a.h, ident.frf_a.coherence
    _, model = closed_loop_response(controller, cfg, f, velocity_rms_m_s=ident.velocity_rms_m_s)
    sel = (f >= band[0]) & (f <= band[1]) & (coh >= 0.95)
    assert np.count_nonzero(sel) > 20
    err = np.abs(h[sel] - model[sel]) / np.abs(model[sel])
    assert np.max(err) < TOL, (np.max(err), f[sel][np.argmax(err)])
    # The model is not trivially 1: it predicts the loop's deviation (TVC up to +25 % at 50 Hz,
    # PID 25 deg of phase lag) that the estimate shows, so the test can fail.
    assert np.max(np.abs(model[sel] - 1.0)) > 0.2
    # H_xx and H_aa are the same transfer function for a consistent triple (lab.iterate): the
    # magnitudes agree to 3 %; the phases differ by a fraction of a sample (<= 5 deg at 50 Hz:
    # the sampled acceleration is the plant's derivative at t_k, x a held position).
    hx = ident.frf_x.h[sel]
    assert np.max(np.abs(np.abs(hx) / np.abs(h[sel]) - 1.0)) < 0.03
    assert np.max(np.abs(np.angle(hx / h[sel], deg=True))) < 5.0


def test_h1_recovers_a_known_filter_under_output_noise():
    from scipy.signal import lfilter

    rng = np.random.default_rng(0)
    x = rng.standard_normal(200000)
    b, a = [0.2, 0.1], [1.0, -0.7]
    y = lfilter(b, a, x) + 0.3 * rng.standard_normal(x.size)  # noise on the response only
    frf = h1_estimate(x, y, 1e-3, nperseg=2048)
    z = np.exp(-2j * np.pi * frf.f_hz * 1e-3)
    true = (b[0] + b[1] * z) / (a[0] + a[1] * z)
    # random error of |H1| ~ sqrt(1 - g2) / (g sqrt(2 n_d)) = 0.025 at g2 = 0.8, 195 averages
    sel = frf.coherence > 0.8
    assert np.count_nonzero(sel) > 100
    assert np.max(np.abs(frf.h[sel] - true[sel]) / np.abs(true[sel])) < 0.12
    # coherence of white drive and white output noise: |H|^2 / (|H|^2 + sigma^2)
    expected = np.abs(true) ** 2 / (np.abs(true) ** 2 + 0.09)
    assert np.max(np.abs(frf.coherence[1:-1] - expected[1:-1])) < 0.15  # ~4 sigma, 195 avg
    band = usable_band(frf, 0.8, (0.0, 500.0))
    edge = frf.f_hz[np.flatnonzero(expected < 0.8)[0]]
    assert band is not None and band[0] < 1.0 and abs(band[1] - edge) < 30.0
