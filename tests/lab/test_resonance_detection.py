"""identify's resonances: a peak counts when it stands out locally and out of the H1
estimate's random error (Bendat and Piersol's gain-factor error), not when noise ripples by
2 dB against a base far away."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from shaketable.lab.frf import FRF, gain_error_db, h1_estimate, resonances

FS_HZ = 1000.0
BAND = (0.5, 100.0)


def _peaking(f0_hz: float, gain_db: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """The audio-EQ cookbook's peaking biquad: a known bump (or dip) of ``gain_db`` at f0."""
    a_lin, w = 10 ** (gain_db / 40), 2 * np.pi * f0_hz / FS_HZ
    alpha = np.sin(w) / (2 * q)
    b = np.array([1 + alpha * a_lin, -2 * np.cos(w), 1 - alpha * a_lin])
    a = np.array([1 + alpha / a_lin, -2 * np.cos(w), 1 - alpha / a_lin])
    return b / a[0], a / a[0]


def _identified(seed: int, coherence: float, shapes=()) -> tuple[FRF, FRF]:
    """H1 and 1/H1 from 60 s of white drive through ``shapes`` plus response noise that
    leaves ``coherence``: identify's estimate (4096-sample Hann segments, 50 % overlap)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=60_000)
    y = x
    for f0, gain, q in shapes:
        y = signal.lfilter(*_peaking(f0, gain, q), y)
    y = y + rng.normal(scale=np.sqrt((1 - coherence) / coherence), size=x.size)
    h = h1_estimate(x, y, 1 / FS_HZ)
    return (FRF(h.f_hz, h.h, h.coherence, h.n_averages, BAND),
            FRF(h.f_hz, 1 / h.h, h.coherence, h.n_averages, BAND))


def test_gain_error_is_bendat_and_piersol():
    # coherence 0.5 and 27 averages: 13.6 %, 1.2 dB
    eps = np.sqrt(1 - 0.5) / (np.sqrt(0.5) * np.sqrt(2 * 27))
    assert gain_error_db(np.array([0.5]), 27)[0] == pytest.approx(20 * np.log10(np.e) * eps)
    assert gain_error_db(np.array([1.0]), 27)[0] == 0.0


def test_noise_alone_is_called_a_resonance_far_less_often_than_by_the_old_rule():
    new = old = 0
    for seed in range(20):
        for frf in _identified(seed, 0.9):
            new += bool(resonances(frf, BAND))
            sel = (frf.f_hz >= BAND[0]) & (frf.f_hz <= BAND[1])
            old += bool(signal.find_peaks(frf.magnitude_db[sel], prominence=2.0)[0].size)
    # the old rule (scipy's 2 dB prominence against the whole band) flags nearly every
    # noise-only estimate; the new one far fewer, but not none (docs/workflow.md says so)
    assert old >= 30 and new <= old / 2


@pytest.mark.parametrize("coherence", [0.6, 0.9])
def test_a_real_peak_is_found(coherence):
    hits = sum(any(abs(f - 30.0) <= 0.5 for f in resonances(
        _identified(seed, coherence, [(30.0, 5.0, 4.0)])[0], BAND)) for seed in range(10))
    assert hits >= 8


@pytest.mark.slow
def test_the_structure_dip_on_the_twin_is_found_and_its_noise_is_not(tmp_path):
    from shaketable.lab.identify import identify
    from shaketable.lab.twin import twin_options
    from shaketable.sim.config import load_config

    cfg = load_config(None)
    bare = identify(cfg, options=twin_options("realistic"))
    assert bare.resonances_hz == [] and bare.antiresonances_hz == []
    loaded = identify(cfg, structure=True, options=twin_options("realistic"))
    assert [round(f, 1) for f in loaded.antiresonances_hz] == [5.1]  # the 5 Hz specimen
