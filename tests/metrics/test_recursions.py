"""The metrics' filters on NumPy and Numba against SciPy, the oracle: the Butterworth design,
the zero-phase filtering and the response-spectrum recursion equal SciPy's to the bit; Welch's
PSD agrees to a few parts in 1e15 (its sums run in another order)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from shaketable.metrics.butterworth import butter_sos
from shaketable.metrics.recursions import second_order_peaks, sos_filter
from shaketable.metrics.spectra import _sdof_filter, pseudo_acceleration_spectrum
from shaketable.metrics.welch import hann_periodic, welch_psd
from shaketable.metrics.zero_phase import sosfilt_zi, sosfiltfilt

DESIGNS = [(4, (0.1, 33.0), "bandpass", 1000.0),   # the lab's band (metrics/band.py)
           (4, 25.0, "highpass", 1000.0),          # the chattering's high-pass
           (4, 25.0, "highpass", 999.9999999),     # fs from a logged time's median step
           (4, (1.3, 33.3), "bandpass", 1000.0),
           (3, 10.0, "lowpass", 1000.0),           # an odd order: one real pole
           (5, (2.0, 40.0), "bandpass", 500.0),
           (2, 0.2, "highpass", 1000.0),
           (8, (0.5, 200.0), "bandpass", 1000.0)]


def _signal(n: int = 20_001, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.standard_normal(n)) * 0.01 + rng.standard_normal(n)


@pytest.mark.parametrize(("order", "edges", "btype", "fs"), DESIGNS)
def test_butterworth_sections_are_scipys(order: int, edges, btype: str, fs: float) -> None:
    ours = butter_sos(order, edges, btype, fs)
    theirs = signal.butter(order, edges, btype=btype, fs=fs, output="sos")
    assert ours.shape == theirs.shape
    assert np.array_equal(ours, theirs)
    assert np.array_equal(sosfilt_zi(ours), signal.sosfilt_zi(theirs))


@pytest.mark.parametrize(("edges", "btype"), [((0.0, 33.0), "bandpass"), (500.0, "highpass"),
                                               ((40.0, 30.0), "bandpass"), (25.0, "bandpass"),
                                               (25.0, "notch")])
def test_butterworth_refuses_what_it_cannot_design(edges, btype: str) -> None:
    with pytest.raises(ValueError, match="expected"):
        butter_sos(4, edges, btype, 1000.0)


def test_the_section_recursion_is_scipys_and_carries_its_state() -> None:
    sos = signal.butter(4, (0.1, 33.0), btype="bandpass", fs=1000.0, output="sos")
    x = _signal()
    zi = signal.sosfilt_zi(sos) * x[0]
    y_ref, zf_ref = signal.sosfilt(sos, x, zi=zi)
    state = zi.copy()
    y = sos_filter(sos, x, state)
    assert np.array_equal(y, y_ref)
    assert np.array_equal(state, zf_ref)


@pytest.mark.parametrize("padlen", [None, 0, 100])
@pytest.mark.parametrize(("order", "edges", "btype", "fs"), DESIGNS[:3])
def test_zero_phase_filtering_is_scipys(order: int, edges, btype: str, fs: float,
                                        padlen: int | None) -> None:
    sos = signal.butter(order, edges, btype=btype, fs=fs, output="sos")
    x = _signal()
    assert np.array_equal(sosfiltfilt(sos, x, padlen=padlen),
                          signal.sosfiltfilt(sos, x, padlen=padlen))


def test_zero_phase_filtering_shifts_nothing() -> None:
    # a symmetric pulse mid-record comes out peaking where it went in, symmetric about it
    t = np.arange(60_001) * 1e-3
    pulse = np.exp(-0.5 * ((t - 30.0) / 0.05) ** 2)
    y = sosfiltfilt(butter_sos(4, (0.1, 33.0), "bandpass", 1000.0), pulse, padlen=0)
    assert int(np.argmax(y)) == 30_000
    near = y[29_500:30_501]
    assert np.max(np.abs(near - near[::-1])) < 1e-6 * np.max(np.abs(y))


def test_zero_phase_filtering_refuses_a_signal_shorter_than_its_padding() -> None:
    sos = butter_sos(4, 25.0, "highpass", 1000.0)
    with pytest.raises(ValueError, match="longer than the padding, 15 samples"):
        sosfiltfilt(sos, np.zeros(15))


def test_the_spectrum_recursion_is_lfilters() -> None:
    x = _signal()
    periods = np.geomspace(0.05, 2.0, 60)
    filters = [_sdof_filter(float(p), 1e-3, 0.05) for p in periods]
    peaks = second_order_peaks(np.array([b for b, _ in filters]),
                               np.array([a for _, a in filters]), x)
    expected = np.array([np.max(np.abs(signal.lfilter(b, a, x))) for b, a in filters])
    assert np.array_equal(peaks, expected)


def test_the_spectrum_is_the_one_lfilter_gives() -> None:
    x = _signal(8001, seed=3)
    periods = np.geomspace(0.05, 2.0, 25)
    expected = []
    for p in periods:
        b, a = _sdof_filter(float(p), 1e-3, 0.05)
        w = 2.0 * np.pi / p
        expected.append(w * w * np.max(np.abs(signal.lfilter(b, a, x))))
    assert np.array_equal(pseudo_acceleration_spectrum(x, 1e-3, periods), np.array(expected))


def test_a_peak_of_nan_stays_nan() -> None:
    x = _signal(100)
    x[50] = np.nan
    b, a = _sdof_filter(0.5, 1e-3, 0.05)
    assert np.isnan(second_order_peaks(b[None, :], a[None, :], x)[0])


@pytest.mark.parametrize("n", [16, 999, 1000, 1001])
def test_welch_agrees_with_scipy(n: int) -> None:
    assert np.array_equal(hann_periodic(n), signal.get_window("hann", n))
    x = _signal(44_001)
    f, pxx = welch_psd(x, 1000.0, n)
    f_ref, pxx_ref = signal.welch(x, fs=1000.0, window="hann", nperseg=n, detrend=False)
    assert np.array_equal(f, f_ref)
    np.testing.assert_allclose(pxx, pxx_ref, rtol=2e-14, atol=0.0)


def test_welch_finds_a_tone_and_its_power() -> None:
    fs, n = 1000.0, 1000
    t = np.arange(20_000) / fs
    f, pxx = welch_psd(2.0 * np.sin(2 * np.pi * 50.0 * t), fs, n)
    assert f[np.argmax(pxx)] == 50.0
    # the density integrates to the tone's mean square, 2 (Parseval)
    assert np.sum(pxx) * (f[1] - f[0]) == pytest.approx(2.0, rel=1e-3)


def test_welch_refuses_a_segment_longer_than_the_signal() -> None:
    with pytest.raises(ValueError, match="at least one segment long"):
        welch_psd(np.zeros(10), 1000.0, 11)
