"""Consistent displacement, velocity and acceleration from an acceleration, in the frequency domain.

The table follows a reference triple (x, v, a). A drive built by changing only the acceleration
would contradict its x and v, and the controller's position loop would then undo the change. Here
the triple is always made from one spectrum: ``V = A / (j w)``, ``X = -A / w^2`` (DFT of the
signal zero-padded to twice its length so the periodic extension does not wrap the response of a
non-causal filter onto the record), nothing below ``f_min_hz`` (the integration would amplify
it without bound). The ends are then brought to rest with a quintic smoothstep window applied to
x and carried to v and a by the product rule (as motions/processing.py does), so all three stay
exact derivatives of each other and the table starts and ends at rest.
"""

from __future__ import annotations

import math

import numpy as np


def _smoothstep(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S(u) = 10u^3 - 15u^4 + 6u^5 and its derivatives dS/du, d2S/du2 (0 and 1 at the ends)."""
    u = np.clip(u, 0.0, 1.0)
    return (u**3 * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


def rest_window(n: int, dt_s: float, ramp_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """w(t), w'(t), w''(t): 0 at both ends, 1 in between, smooth ramps of ``ramp_s``."""
    t = np.arange(n) * dt_s
    t_end = (n - 1) * dt_s
    ramp_s = min(ramp_s, 0.5 * t_end)
    s1, d1, dd1 = _smoothstep(t / ramp_s)
    s2, d2, dd2 = _smoothstep((t_end - t) / ramp_s)
    w = s1 * s2
    dw = (d1 * s2 - s1 * d2) / ramp_s
    ddw = (dd1 * s2 - 2.0 * d1 * d2 + s1 * dd2) / ramp_s**2
    return w, dw, ddw


def triple_from_spectrum(spec_a: np.ndarray, n_fft: int, n: int, dt_s: float, f_min_hz: float,
                         ramp_s: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, v, a (first ``n`` samples) of the acceleration whose rfft (length n_fft) is spec_a."""
    f = np.fft.rfftfreq(n_fft, dt_s)
    spec = np.where(f >= f_min_hz, spec_a, 0.0)
    jw = 2j * math.pi * f
    safe = np.where(f > 0, jw, 1.0)
    a = np.fft.irfft(spec, n_fft)[:n]
    v = np.fft.irfft(np.where(f > 0, spec / safe, 0.0), n_fft)[:n]
    x = np.fft.irfft(np.where(f > 0, spec / safe**2, 0.0), n_fft)[:n]
    if ramp_s:
        w, dw, ddw = rest_window(n, dt_s, ramp_s)
        x, v, a = w * x, dw * x + w * v, ddw * x + 2.0 * dw * v + w * a
    return x, v, a


def consistent_triple(acc_m_s2: np.ndarray, dt_s: float, f_min_hz: float,
                      ramp_s: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, v, a made consistent from an acceleration series (content below f_min_hz dropped)."""
    a = np.asarray(acc_m_s2, dtype=float)
    n_fft = 2 * a.size
    return triple_from_spectrum(np.fft.rfft(a, n_fft), n_fft, a.size, dt_s, f_min_hz, ramp_s)
