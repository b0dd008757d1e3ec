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

from shaketable.metrics.recursions import second_order_peaks

DEFAULT_PERIODS_S = np.geomspace(0.05, 2.0, 60)


def pseudo_acceleration_spectrum(
    acc_m_s2: np.ndarray, dt_s: float, periods_s: np.ndarray = DEFAULT_PERIODS_S,
    damping: float = 0.05,
) -> np.ndarray:
    """PSa(T) in m/s^2 for each period in ``periods_s``."""
    a = np.ascontiguousarray(acc_m_s2, dtype=float)
    filters = [_sdof_filter(float(period), float(dt_s), float(damping)) for period in periods_s]
    # lfilter's normalisation by den[0] (1 here: exact), then all oscillators in one pass
    num = np.array([b / d[0] for b, d in filters]).reshape(len(filters), 3)
    den = np.array([d / d[0] for _, d in filters]).reshape(len(filters), 3)
    w = 2.0 * math.pi / np.asarray(periods_s, dtype=float)
    return w * w * second_order_peaks(num, den, a)


@lru_cache(maxsize=1024)
def _sdof_filter(period: float, dt_s: float, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """The oscillator's discrete transfer function from a(k) to u(k), exact for a first-order hold.

    With the state x = (u, u'), x' = A x + B a, B = (0, -1), and the input linear over a step T:
    x(k+1) = Phi x(k) + (P - Q) a(k) + Q a(k+1), where Phi = e^{AT}, P = A^-1 (Phi - I) B and
    Q = (A^-2 (Phi - I) / T - A^-1) B; hence num and den below. Phi is written in closed form for
    the under-damped oscillator (the same recurrence as Nigam and Jennings, 1969): a general
    matrix exponential per period is what made a short run's spectra cost seconds.
    """
    w = 2.0 * math.pi / period
    T = dt_s
    if not 0.0 <= damping < 1.0:
        return _sdof_filter_general(w, T, damping)
    wd = w * math.sqrt(1.0 - damping * damping)
    e = math.exp(-damping * w * T)
    c, s = math.cos(wd * T), math.sin(wd * T)
    zw = damping * w
    phi = np.array([[e * (c + zw / wd * s), e * s / wd],
                    [-e * w * w / wd * s, e * (c - zw / wd * s)]])
    a_inv = np.array([[-2.0 * zw, -1.0], [w * w, 0.0]]) / (w * w)
    b = np.array([0.0, -1.0])
    phi_minus_i = phi - np.eye(2)
    p_vec = a_inv @ phi_minus_i @ b
    q_vec = (a_inv @ a_inv @ phi_minus_i / T - a_inv) @ b
    p_vec = p_vec - q_vec
    num = np.array([q_vec[0],
                    p_vec[0] - phi[1, 1] * q_vec[0] + phi[0, 1] * q_vec[1],
                    phi[0, 1] * p_vec[1] - phi[1, 1] * p_vec[0]])
    den = np.array([1.0, -(phi[0, 0] + phi[1, 1]), phi[0, 0] * phi[1, 1] - phi[0, 1] * phi[1, 0]])
    return num, den


def _sdof_filter_general(w: float, dt_s: float, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """The same filter through SciPy's first-order-hold discretisation (any damping)."""
    from scipy.signal import BadCoefficients, cont2discrete, ss2tf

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
