"""Response spectra and the reproduction metrics shake-table labs use.

The 5 %-damped pseudo-acceleration spectrum PSa(T) = w^2 max |u(t)| of the SDOF oscillator
``u'' + 2 zeta w u' + w^2 u = -a(t)``, discretised exactly for an input that is linear between
samples (first-order hold), so the spectrum does not depend on an integration scheme's error.
"""

from __future__ import annotations

import math
import warnings
from functools import lru_cache

import numpy as np
from scipy.signal import BadCoefficients, cont2discrete, lfilter, ss2tf

DEFAULT_PERIODS_S = np.geomspace(0.05, 2.0, 60)


def pseudo_acceleration_spectrum(
    acc_m_s2: np.ndarray, dt_s: float, periods_s: np.ndarray = DEFAULT_PERIODS_S,
    damping: float = 0.05,
) -> np.ndarray:
    """PSa(T) in m/s^2 for each period in ``periods_s``."""
    a = np.asarray(acc_m_s2, dtype=float)
    out = np.empty(len(periods_s))
    for i, period in enumerate(periods_s):
        w = 2.0 * math.pi / period
        num, den = _sdof_filter(float(period), float(dt_s), float(damping))
        u = lfilter(num, den, a)
        out[i] = w * w * np.max(np.abs(u))
    return out


@lru_cache(maxsize=1024)
def _sdof_filter(period: float, dt_s: float, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """The oscillator's discrete transfer function; cached, since a campaign asks for the same
    periods thousands of times and the matrix exponential dominates a short run's metrics."""
    w = 2.0 * math.pi / period
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * damping * w]])
    B = np.array([[0.0], [-1.0]])
    C = np.array([[1.0, 0.0]])
    with warnings.catch_warnings():
        # The FOH numerator's leading term is small at 1 kHz; it is exact, not ill-posed.
        warnings.simplefilter("ignore", BadCoefficients)
        num, den, _ = cont2discrete(ss2tf(A, B, C, np.zeros((1, 1))), dt_s, method="foh")
    return np.ravel(num), np.asarray(den)


def spectrum_match(
    achieved_m_s2: np.ndarray, reference_m_s2: np.ndarray, dt_s: float,
    periods_s: np.ndarray = DEFAULT_PERIODS_S, band: float = 0.10, damping: float = 0.05,
) -> dict[str, object]:
    """Achieved against reference spectrum: the share of periods inside +-band, and the ratios."""
    ref = pseudo_acceleration_spectrum(reference_m_s2, dt_s, periods_s, damping)
    ach = pseudo_acceleration_spectrum(achieved_m_s2, dt_s, periods_s, damping)
    ratio = ach / np.where(ref > 0, ref, np.nan)
    inside = np.abs(ratio - 1.0) <= band
    return {
        "periods_s": periods_s.tolist(),
        "psa_reference_m_s2": ref.tolist(),
        "psa_achieved_m_s2": ach.tolist(),
        "share_within_band_pct": float(100.0 * np.mean(inside)),
        "band_pct": 100.0 * band,
        "ratio_min": float(np.nanmin(ratio)),
        "ratio_max": float(np.nanmax(ratio)),
    }


def pga_ratio(achieved_m_s2: np.ndarray, reference_m_s2: np.ndarray) -> float:
    """Achieved peak ground acceleration over the reference's."""
    ref = float(np.max(np.abs(reference_m_s2)))
    return float(np.max(np.abs(achieved_m_s2))) / ref if ref > 0 else float("nan")
