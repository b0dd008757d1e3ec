"""The lab's band: acceleration judged after a zero-phase band-pass, spectra in tolerance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.metrics.band import band_metrics, bandpass, check_band
from shaketable.metrics.tracking import nrmse_pct

DT = 1e-3


def _t(seconds: float) -> np.ndarray:
    return np.arange(round(seconds / DT)) * DT


def _motion(t: np.ndarray) -> np.ndarray:
    """In-band tones faded in and out over a tenth of the record each, as a processed record
    starts and ends at rest: their spectrum stays inside the band."""
    from scipy.signal.windows import tukey

    return tukey(t.size, 0.2) * (2.0 * np.sin(2 * np.pi * 1.0 * t)
                                 + 1.0 * np.sin(2 * np.pi * 4.0 * t)
                                 + 0.5 * np.sin(2 * np.pi * 12.0 * t))


def test_error_wholly_above_the_band_vanishes_in_it():
    t = _t(40.0)
    ref = _motion(t)
    rattle = 1.5 * np.sin(2 * np.pi * 200.0 * t)  # drivetrain rattle, far above 33 Hz
    m = band_metrics(ref + rattle, ref, DT)
    assert nrmse_pct(ref + rattle, ref) > 25.0  # the raw figure is dominated by it
    assert m["nrmse_acceleration_band_pct"] < 0.05
    assert m["pga_ratio_band"] == pytest.approx(1.0, abs=1e-3)
    assert m["spectrum_within_tolerance_pct"] == 100.0


def test_error_inside_the_band_is_measured_whole():
    from scipy.signal.windows import tukey

    t = _t(40.0)
    ref = _motion(t)
    # mid-band (the Butterworth's gain is 1 there), faded in and out over 4 s so that its own
    # spectrum stays in the band too: the band-passed error is the error itself
    err = 0.2 * np.sin(2 * np.pi * 6.0 * t) * tukey(t.size, 0.2)
    m = band_metrics(ref + err, ref, DT)
    expected = math.sqrt(np.mean(err ** 2))
    assert m["rmse_acceleration_band_m_s2"] == pytest.approx(expected, rel=1e-3)
    assert m["nrmse_acceleration_band_pct"] == pytest.approx(
        100 * expected / np.max(np.abs(ref)), rel=2e-3)


def test_spectrum_tolerance_is_the_minus_10_plus_30_percent_window():
    t = _t(30.0)
    ref = _motion(t)
    assert band_metrics(1.25 * ref, ref, DT)["spectrum_within_tolerance_pct"] == 100.0
    assert band_metrics(0.92 * ref, ref, DT)["spectrum_within_tolerance_pct"] == 100.0
    assert band_metrics(0.85 * ref, ref, DT)["spectrum_within_tolerance_pct"] == 0.0
    assert band_metrics(1.35 * ref, ref, DT)["spectrum_within_tolerance_pct"] == 0.0


def test_bandpass_is_zero_phase_and_matches_the_butterworth_gain():
    t = _t(60.0)
    f = 40.0  # above the band's top edge: a fourth-order edge applied twice
    y = bandpass(np.sin(2 * np.pi * f * t), DT)
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    x = np.sin(2 * np.pi * f * t[mid])
    gain = np.dot(y[mid], x) / np.dot(x, x)  # in phase: no quadrature part
    quad = np.dot(y[mid], np.cos(2 * np.pi * f * t[mid])) / np.dot(x, x)
    # |H| of a Butterworth band-pass, each edge order 4, squared by the forward-backward pass
    from scipy.signal import butter, sosfreqz

    _, h = sosfreqz(butter(4, (0.1, 33.0), "bandpass", fs=1000, output="sos"), [f], fs=1000)
    assert gain == pytest.approx(abs(h[0]) ** 2, rel=1e-3)
    assert abs(quad) < 1e-3 * gain


def test_a_run_too_short_to_filter_gives_nan_not_a_number_that_lies():
    m = band_metrics(np.ones(10), np.ones(10), DT)
    assert math.isnan(m["nrmse_acceleration_band_pct"])
    assert math.isnan(m["spectrum_within_tolerance_pct"])


@pytest.mark.parametrize("band", [(33.0, 0.1), (0.0, 33.0), (0.1, 600.0), ("a", 3), (1.0,)])
def test_bad_band_is_a_config_error_naming_it(band):
    with pytest.raises(ConfigError, match=r"evaluation\.band_hz"):
        check_band(band, DT, "evaluation.band_hz")
