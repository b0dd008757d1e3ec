"""Acceleration judged as shake-table labs judge it: in a frequency band, spectra in tolerance.

A table's acceleration at reversals carries drivetrain rattle at 100-500 Hz that says nothing of
how well the table reproduces a ground motion; labs filter it out before they judge a test. Table
specifications are stated over such a band (UCSD's LHPOST: 0-33 Hz), ICC-ES AC156 judges
1.3-33.3 Hz, and the US NRC's Standard Review Plan 3.7.1 accepts a response spectrum whose
ordinates lie within -10 % / +30 % of the target's. The default band here, 0.1-33 Hz, spans the
records' content after processing (docs/evaluation.md, "The lab's band").

Both signals are band-passed by the same Butterworth filter, ``scipy.signal.butter(4, band,
"bandpass")`` (fourth order at each edge), applied forward and backward (``sosfiltfilt``), so the
filter shifts neither signal in time and cannot flatter or penalise a lag; both are computed on
NumPy as SciPy computes them (metrics/butterworth.py, metrics/zero_phase.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from shaketable.errors import ConfigError
from shaketable.metrics.butterworth import butter_sos
from shaketable.metrics.spectra import pseudo_acceleration_spectrum
from shaketable.metrics.tracking import rmse
from shaketable.metrics.zero_phase import sosfiltfilt

DEFAULT_BAND_HZ: tuple[float, float] = (0.1, 33.0)
BUTTERWORTH_ORDER = 4
# SRP 3.7.1's acceptance of a spectrum: no ordinate more than 10 % below or 30 % above the target.
SPECTRUM_TOLERANCE: tuple[float, float] = (0.9, 1.3)
SPECTRUM_DAMPING = 0.05
N_SPECTRUM_ORDINATES = 80  # log-spaced frequencies across the band
MIN_SAMPLES = 64  # shorter than this, a signal has no band-passed figure (a run stopped at once)


def check_band(band_hz: tuple[float, float], dt_s: float, name: str = "band_hz"
               ) -> tuple[float, float]:
    """The band as a pair of floats with 0 < low < high < Nyquist, or ConfigError naming it.

    Parameters
    ----------
    band_hz : (float, float)
        Low and high edge in Hz.
    dt_s : float
        Sample period of the signals the band will filter, s.
    name : str
        What to call the setting in the message (a config key or an option).
    """
    # an option is named as typed (--band 0.1,33), a configuration key as in its file
    eq = " " if name.startswith("--") else " = "
    try:
        lo, hi = (float(v) for v in band_hz)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}{eq}{band_hz!r}: expected two frequencies in Hz, low and high, "
                         "e.g. 0.1,33") from None
    nyquist = 0.5 / dt_s
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi < nyquist):
        raise ConfigError(f"{name}{eq}{lo:g},{hi:g}: expected 0 < low < high < {nyquist:g} Hz "
                         "(the Nyquist frequency of the 1 kHz log), e.g. 0.1,33")
    return lo, hi


@dataclass(frozen=True)
class EvaluationParams:
    """How a run's acceleration is judged besides the paper's raw figures (``[evaluation]``)."""

    band_hz: tuple[float, float] = DEFAULT_BAND_HZ  # the lab's band, Hz

    def __post_init__(self) -> None:
        # the log is at 1 kHz; a band must lie below its Nyquist frequency
        object.__setattr__(self, "band_hz", check_band(self.band_hz, 1e-3,
                                                       "evaluation.band_hz"))


def _sos(band_hz: tuple[float, float], dt_s: float) -> np.ndarray:
    return butter_sos(BUTTERWORTH_ORDER, band_hz, "bandpass", 1.0 / dt_s)


def bandpass(signal: np.ndarray, dt_s: float, band_hz: tuple[float, float] = DEFAULT_BAND_HZ
             ) -> np.ndarray:
    """``signal`` band-passed zero-phase; NaN everywhere when it is too short to be filtered.

    Parameters
    ----------
    signal : ndarray
        Samples at period ``dt_s``.
    dt_s : float
        Sample period, s.
    band_hz : (float, float)
        Pass band, Hz.

    Returns
    -------
    ndarray
        The filtered signal, same length.
    """
    x = np.asarray(signal, dtype=float)
    sos = _sos(check_band(band_hz, dt_s), dt_s)
    if x.size < MIN_SAMPLES or not np.all(np.isfinite(x)):
        return np.full(x.shape, np.nan)
    # No extension: each pass starts in the filter's steady state for the value it starts
    # from. SciPy's default odd extension (2 x[0] - x[n]) and a constant one both invent a
    # step at an end that is not at rest, whose response rings through the 0.1 Hz edge for
    # tens of seconds (a 200 Hz tone then leaves 17-24 % of its RMS in the band, not 0.06 %).
    return sosfiltfilt(sos, x, padlen=0)


def band_spectrum_periods(band_hz: tuple[float, float]) -> np.ndarray:
    """Periods (s) of the spectrum ordinates judged within the band, log-spaced in frequency."""
    lo, hi = band_hz
    return 1.0 / np.geomspace(hi, lo, N_SPECTRUM_ORDINATES)


def band_metrics(achieved_m_s2: np.ndarray, reference_m_s2: np.ndarray, dt_s: float,
                 band_hz: tuple[float, float] = DEFAULT_BAND_HZ) -> dict[str, Any]:
    """The acceleration's tracking in the lab's band.

    Parameters
    ----------
    achieved_m_s2, reference_m_s2 : ndarray
        Achieved and reference table acceleration, m/s^2, same length, period ``dt_s``.
    dt_s : float
        Sample period, s.
    band_hz : (float, float)
        Pass band, Hz.

    Returns
    -------
    dict
        ``band_hz``; ``rmse_acceleration_band_m_s2`` and ``nrmse_acceleration_band_pct`` (RMSE of
        the band-passed signals, and as a percentage of the band-passed reference's peak);
        ``pga_ratio_band`` (achieved over reference peak, both band-passed);
        ``spectrum_within_tolerance_pct`` (share of the 5 %-damped PSa ordinates across the
        band whose ratio to the reference's lies in [0.9, 1.3], both band-passed). NaN where a
        signal is too short or not finite (a run stopped at once).
    """
    band = check_band(band_hz, dt_s)
    ach = bandpass(achieved_m_s2, dt_s, band)
    ref = bandpass(reference_m_s2, dt_s, band)
    out: dict[str, Any] = {"band_hz": [band[0], band[1]],
                           "rmse_acceleration_band_m_s2": float("nan"),
                           "nrmse_acceleration_band_pct": float("nan"),
                           "pga_ratio_band": float("nan"),
                           "spectrum_within_tolerance_pct": float("nan")}
    if ach.size == 0 or not np.isfinite(ach).all() or not np.isfinite(ref).all():
        return out
    peak = float(np.max(np.abs(ref)))
    e = rmse(ach, ref)
    out["rmse_acceleration_band_m_s2"] = e
    if peak > 0.0:
        out["nrmse_acceleration_band_pct"] = 100.0 * e / peak
        out["pga_ratio_band"] = float(np.max(np.abs(ach))) / peak
    periods = band_spectrum_periods(band)
    psa_ref = pseudo_acceleration_spectrum(ref, dt_s, periods, SPECTRUM_DAMPING)
    psa_ach = pseudo_acceleration_spectrum(ach, dt_s, periods, SPECTRUM_DAMPING)
    defined = psa_ref > 0.0
    if defined.any():
        ratio = psa_ach[defined] / psa_ref[defined]
        lo, hi = SPECTRUM_TOLERANCE
        out["spectrum_within_tolerance_pct"] = float(
            100.0 * np.mean((ratio >= lo) & (ratio <= hi)))
    return out
